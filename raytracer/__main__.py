"""``python -m raytracer``: see :mod:`raytracer.cli`."""

import sys

from raytracer.cli.main import main

sys.exit(main())

"""``python -m raytracer``: see :mod:`raytracer.cli.main`."""

import sys

from raytracer.cli.main import main

sys.exit(main())

"""``python -m raytracer``: see :mod:`raytracer.cli`."""

import sys

from raytracer.cli import main

sys.exit(main())

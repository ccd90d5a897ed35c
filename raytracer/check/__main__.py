"""``python -m raytracer.check SCENE IMAGE``: see :mod:`raytracer.check.cli`."""

import sys

from raytracer.check.cli import main

sys.exit(main())

"""``python -m raytracer.study``: see :mod:`raytracer.study.cli`."""

import sys

from raytracer.study.cli import main

sys.exit(main())

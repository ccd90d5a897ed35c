"""``python -m raytracer.explain``: see :mod:`raytracer.explain.cli`."""

import sys

from raytracer.explain.cli import main

sys.exit(main())

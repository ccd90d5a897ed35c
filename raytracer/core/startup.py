"""Imported first by the package: see :func:`raytracer.core.interrupts.quiet_start`.

``python -m raytracer`` spends its first quarter second importing NumPy through
the package; a Ctrl-C then must end the process with one line, not a traceback.
"""

from raytracer.core.interrupts import quiet_start

quiet_start()

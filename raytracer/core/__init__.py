"""The lowest stage: what every other stage uses.

Errors and warnings, range limits, the render settings, ray and hit records,
vector maths, sampling, counters, and the quiet handling of interrupts. Nothing
here imports another package of ``raytracer``.
"""

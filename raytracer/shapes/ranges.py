"""The supported range of the section-9 kinds' own numbers, checked where they are read.

Every length a definition gives (a radius, a width, a height, a torus's radii, a
side of a quadric's box) is at least :data:`~raytracer.core.limits.MIN_SIZE`, as a
sphere's semi-axes are (docs/robustness.md, "The supported range"): below it the
kernels' squares and inverses leave the floating-point range. A superquadric's
exponents are at least :data:`MIN_EXPONENT`, where its powers ``2/e`` and ``2/n``
are still far from overflow and the shape is already a box to within a millionth
of its size. Each check raises a :class:`~raytracer.core.errors.SceneError` at the
number's ``file:line:col``.

:func:`thinnest` gives the smallest object-space extent of a definition (each
kind's definition says it), which the flattener multiplies by the smallest
stretch of an instance's transform to check the placed primitive against the
same bound.

Examples
--------
>>> from raytracer.core.errors import Location
>>> check_length(1e-300, "a lens's radius", Location("s.scd", 3, 14))
Traceback (most recent call last):
...
raytracer.core.errors.SceneError: s.scd:3:14: a lens's radius 1e-300 is smaller than the \
supported 1e-50 (docs/robustness.md)
"""

from __future__ import annotations

from typing import Any

from raytracer.core.errors import Location, SceneError
from raytracer.core.limits import MIN_SIZE

__all__ = ["MIN_EXPONENT", "check_length", "thinnest"]

# The smallest superquadric exponent: its power 2/e is then 2e6 (2/e overflows
# only below ~1e-308), and the surface differs from the box it tends to by less
# than 1e-6 of the box's size (x^(2/e) = 1/2 at x = 1 - 3.5e-7).
MIN_EXPONENT = 1e-6


def check_length(value: float, what: str, where: Location | None) -> None:
    """Raise a located error where a length is below :data:`~raytracer.core.limits.MIN_SIZE`.

    Parameters
    ----------
    value : float
        A positive length (the callers refuse zero and negative ones first, with
        their own words).
    what : str
        How the message names it, e.g. ``"a lens's radius"``.
    where : Location or None
    """
    if not value >= MIN_SIZE:
        raise SceneError(
            f"{what} {value:g} is smaller than the supported {MIN_SIZE:g} (docs/robustness.md)",
            where,
        )


def thinnest(definition: Any) -> float | None:
    """The smallest object-space extent of a primitive's definition (None: not known).

    A kind's definition says it with a ``thinnest()`` method (a sphere: its radius;
    a cylinder: the smaller of radius and height; ...); meshes and plug-in kinds
    without one: None (their size is their vertices').
    """
    method = getattr(definition, "thinnest", None)
    return None if method is None else float(method())

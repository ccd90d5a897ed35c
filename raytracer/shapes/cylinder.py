"""The ``Cylinder`` kind: a solid cylinder about a segment, capped or open.

``(Cylinder name (radius r) (top x y z) (bottom x y z) (material m) (open k))``
(docs/contract.md section 9; defaults r = 1, bottom (0, 0, 0), top (0, 1, 0),
closed): the points at distance r from the segment, between the planes through
its ends perpendicular to it, and the two end discs unless ``k = 1``. The
definition's frame is folded into each instance's map (:mod:`.axial`), so the
kernel sees the canonical cylinder ``x^2 + y^2 <= 1``, ``0 <= z <= 1``.

The side (:class:`CylinderProfile`): with the object-space ray ``o + t d``, the
quadratic ``a t^2 + 2 b t + c`` has ``a = d_x^2 + d_y^2``, ``b = o_x d_x + o_y d_y``,
``c = o_x^2 + o_y^2 - 1``, and its discriminant is taken in Lagrange's form
``b^2 - a c = a - (o_x d_y - o_y d_x)^2``: the 2-D cross product is the line's
distance from the axis times ``|d_xy|``, computed without subtracting anything
large, so a small or far cylinder is not lost to cancellation (the
Hearn-Baker argument of :mod:`.ellipsoids`); roots by Press et al.'s formula
(:func:`.axial_kernel.press_roots`). A ray parallel to the axis (``a = 0``) is inside
the side everywhere or nowhere, by ``c <= 0``.

Error bound: the roots carry a relative error of a few ulps (far from
tangency); the hit point is re-projected onto the side (``(x, y) / rho``) or a
cap (``z`` exact), and its band is :func:`.axial_kernel.surface`'s. Arrays are
component-major ``(3, N)``, in the world's dtype.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location
from raytracer.shapes import axial
from raytracer.shapes.affine import register
from raytracer.shapes.axial_kernel import press_roots

__all__ = ["CYLINDER", "Cylinder", "CylinderProfile", "CylinderSet"]


@dataclass(frozen=True)
class Cylinder:
    """``(Cylinder name (radius r) (top x y z) (bottom x y z) (material m) (open k))``.

    Attributes
    ----------
    name : str
    radius : float
        Positive.
    bottom, top : tuple of 3 floats
        The ends of the axis (different points).
    open : bool
        No end discs (``(open 1)``).
    material : str
        A material's name.
    where : Location
        The command's opening parenthesis.
    """

    name: str
    radius: float
    bottom: tuple[float, float, float]
    top: tuple[float, float, float]
    open: bool
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the solid in its own space: its radius or its height."""
        return min(float(self.radius), math.dist(self.bottom, self.top))


class CylinderProfile:
    """The side of the canonical cylinder: ``x^2 + y^2 = 1``, for :mod:`.axial_kernel`."""

    top_radius: ClassVar[float] = 1.0

    def inside(self, o: list[NDArray], d: list[NDArray]) -> tuple[NDArray, NDArray]:
        """The interval of ``t`` on which ``x^2 + y^2 <= 1``; NaN where never.

        Examples
        --------
        >>> o = [np.array([-5.0]), np.array([0.0]), np.array([0.5])]
        >>> d = [np.array([1.0]), np.array([0.0]), np.array([0.0])]
        >>> [v.tolist() for v in CylinderProfile().inside(o, d)]
        [[4.0], [6.0]]
        """
        ox, oy, _ = o
        dx, dy, _ = d
        a = dx * dx + dy * dy
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - 1.0
        cross = ox * dy - oy * dx
        lo, hi = press_roots(a, b, c, a - cross * cross)
        along = a == 0  # parallel to the axis: inside everywhere or nowhere
        if along.any():
            inside = np.where(c <= 0, -np.inf, np.nan).astype(a.dtype)
            lo = np.where(along, inside, lo)
            hi = np.where(along, -inside, hi)
        return lo, hi

    def side_distance(self, p: NDArray) -> NDArray:
        """``|rho - 1|``: the distance from the side (object space)."""
        return np.abs(np.hypot(p[0], p[1]) - 1.0)

    def project_side(self, p: NDArray) -> tuple[NDArray, NDArray]:
        """``(x / rho, y / rho, z)`` with ``z`` clamped to ``[0, 1]``, and its normal."""
        rho = np.hypot(p[0], p[1])
        with np.errstate(invalid="ignore", divide="ignore"):
            # rho = 0 only where a cap is nearer (closed) or never (open); any unit
            # vector will do there.
            x = np.where(rho > 0, p[0] / rho, 1.0)
            y = np.where(rho > 0, p[1] / rho, 0.0)
        point = np.stack([x, y, np.clip(p[2], 0.0, 1.0)])
        normal = np.stack([x, y, np.zeros_like(x)])
        return point, normal


PROFILE = CylinderProfile()


@dataclass(frozen=True)
class CylinderSet(axial.AxialSet):
    """Every cylinder instance of a world; see :class:`.axial.AxialSet`."""

    kind: ClassVar[str] = "cylinder"
    profile: ClassVar[CylinderProfile] = PROFILE


CYLINDER = KIND = register(axial.axial_kind("Cylinder", Cylinder, CylinderSet, order=20))

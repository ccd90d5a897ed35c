"""The ``Cone`` kind: a solid right circular cone, apex at ``top``, base disc at ``bottom``.

``(Cone name (radius r) (top x y z) (bottom x y z) (material m) (open k))``
(docs/contract.md section 9; defaults as for ``Cylinder``): at axial distance s
from the bottom (``0 <= s <= h``) the radius is ``r (1 - s / h)``, plus the base
disc unless ``k = 1``. The definition's frame is folded into each instance's
map (:mod:`.axial`), so the kernel sees the canonical cone
``x^2 + y^2 <= (1 - z)^2``, ``0 <= z <= 1``, apex at ``(0, 0, 1)``.

The side (:class:`ConeProfile`): the ray ``o + t d`` is first restarted at its
point nearest the apex, ``o + t0 d``, so that ``f``, that point relative to the
apex, is no longer than the cone's side wherever the line meets the cone, and
tiny for a line passing close to the apex, where the nappes meet (Mitsuba's
origin shift, done in object space; without it a far ray whose direction is
close to a side's loses digits to cancellation in both ``a`` and ``c`` below).
The quadric is ``Q = f_x^2 + f_y^2 - f_z^2``, a quadratic form of signature
(2, 1); the ray's ``a t^2 + 2 b t + c`` has ``a = <d, d>``, ``b = <f, d>``,
``c = <f, f>`` in that form, and its discriminant is taken in the Lorentzian
form of Lagrange's identity, ``b^2 - a c = g_x^2 + g_y^2 - g_z^2`` with
``g = f x d`` (the ordinary cross product; ``|g|`` is the line's distance from
the apex times ``|d|``), which subtracts nothing large. Roots by Press et al.'s
formula (:func:`.axial_kernel.press_roots`), plus ``t0``. ``Q <= 0`` is the double
cone; the solid is its lower nappe (``z <= 1``), where the line is inside on

* ``[lo, hi]`` when ``a >= 0`` (the line is no steeper than the cone's sides;
  ``a = +0``, parallel to a side, gives the linear root and an infinite one,
  which is the right half-line);
* ``(-inf, lo]`` going up (``d_z > 0``) and ``[hi, inf)`` going down when
  ``a < 0``: a steep line crosses both nappes, and the other half-line is in
  the upper one, beyond the slab.

The apex is a singular point of the surface: its normal is taken as the axis,
``(0, 0, 1)``: the normal of the plane through the apex perpendicular to the
axis, pointing away from the base (finite and unit under any placement; a ray
down the axis onto the apex sees it head on). Points of the side within rounding
of the apex get the side's normal in their own azimuth.

Error bound: ``t`` to a few ulps of ``|t0|`` plus the rounding of the restarted
origin (``u |o|``) over the cosine of the angle with the normal, away from
tangency (the tests check 64 ulps of the object-space ray's terms); the hit point is
re-projected onto the side along the normal of the cone's (rho, z) section
(``rho' = (rho + 1 - z) / 2``) or onto the base (``z = 0``), and its band is
:func:`.axial_kernel.surface`'s. Arrays are component-major ``(3, N)``, in the world's
dtype.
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

__all__ = ["CONE", "Cone", "ConeProfile", "ConeSet"]

_HALF_SQRT2 = math.sqrt(0.5)


@dataclass(frozen=True)
class Cone:
    """``(Cone name (radius r) (top x y z) (bottom x y z) (material m) (open k))``.

    Attributes
    ----------
    name : str
    radius : float
        The base's radius, positive.
    bottom, top : tuple of 3 floats
        The base's centre and the apex (different points).
    open : bool
        No base disc (``(open 1)``).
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


class ConeProfile:
    """The canonical cone's side, ``x^2 + y^2 = (1 - z)^2``, ``z <= 1`` (:mod:`.axial_kernel`)."""

    top_radius: ClassVar[float] = 0.0

    def inside(self, o: list[NDArray], d: list[NDArray]) -> tuple[NDArray, NDArray]:
        """The interval of ``t`` on which the line is inside the lower nappe; NaN where never.

        Examples
        --------
        Down the axis from above the apex: inside from the apex on.

        >>> o = [np.array([0.0]), np.array([0.0]), np.array([3.0])]
        >>> d = [np.array([0.0]), np.array([0.0]), np.array([-1.0])]
        >>> [v.tolist() for v in ConeProfile().inside(o, d)]
        [[2.0], [inf]]
        """
        ox, oy, oz = o
        dx, dy, dz = d
        # Solve from the ray's point nearest the apex: there f (relative to the apex) is
        # no longer than the cone's side wherever the line meets the cone, and tiny for
        # a line that passes close to the apex, where the two nappes meet and telling
        # them apart takes every digit. From a far origin c would cancel, and so would a
        # for a direction close to a side's, and the roots would lose digits in
        # proportion to the distance. (The floor keeps a direction whose square
        # underflows from dividing by zero.)
        oz = oz - 1.0
        length2 = np.maximum(dx * dx + dy * dy + dz * dz, np.finfo(dx.dtype).tiny)
        shift = -(ox * dx + oy * dy + oz * dz) / length2
        fx = ox + shift * dx
        fy = oy + shift * dy
        fz = oz + shift * dz
        a = dx * dx + dy * dy - dz * dz
        b = fx * dx + fy * dy - fz * dz
        c = fx * fx + fy * fy - fz * fz
        gx = fy * dz - fz * dy
        gy = fz * dx - fx * dz
        gz = fx * dy - fy * dx
        disc = gx * gx + gy * gy - gz * gz
        steep = a < 0
        # A steep line always meets the double cone (it crosses the apex's plane
        # inside it); a negative discriminant there is rounding near the apex.
        np.maximum(disc, 0.0, out=disc, where=steep)
        lo, hi = press_roots(a, b, c, disc)
        if steep.any():
            up = dz > 0
            lo, hi = (
                np.where(steep, np.where(up, -np.inf, hi), lo),
                np.where(steep, np.where(up, lo, np.inf), hi),
            )
        lo += shift
        hi += shift
        return lo, hi

    def side_distance(self, p: NDArray) -> NDArray:
        """``|rho - (1 - z)| / sqrt(2)``: the distance from the side (object space)."""
        return np.abs(np.hypot(p[0], p[1]) - (1.0 - p[2])) * _HALF_SQRT2

    def project_side(self, p: NDArray) -> tuple[NDArray, NDArray]:
        """Points moved onto the side across it (in their (rho, z) plane), and the normals.

        The normal is ``(x / rho, y / rho, 1) / sqrt(2)``, and the axis ``(0, 0, 1)``
        where ``rho = 0`` (the apex; see the module's notes).
        """
        rho = np.hypot(p[0], p[1])
        # The nearest point of the line rho = 1 - z in the (rho, z) plane, kept on
        # the segment from the base's rim to the apex.
        on_side = np.clip(0.5 * (rho + (1.0 - p[2])), 0.0, 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = np.where(rho > 0, p[0] / rho, 0.0)
            uy = np.where(rho > 0, p[1] / rho, 0.0)
        point = np.stack([ux * on_side, uy * on_side, 1.0 - on_side])
        nz = np.where(rho > 0, _HALF_SQRT2, 1.0).astype(rho.dtype)
        normal = np.stack([ux * _HALF_SQRT2, uy * _HALF_SQRT2, nz])
        return point, normal


PROFILE = ConeProfile()


@dataclass(frozen=True)
class ConeSet(axial.AxialSet):
    """Every cone instance of a world; see :class:`.axial.AxialSet`."""

    kind: ClassVar[str] = "cone"
    profile: ClassVar[ConeProfile] = PROFILE


CONE = KIND = register(axial.axial_kind("Cone", Cone, ConeSet, order=30))

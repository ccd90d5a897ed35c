"""The ``Quadric`` kind: a quadric surface clipped to a box, under affine maps.

The scene command (docs/contract.md section 9)::

    (Quadric name (coeffs A B C D E F G H I J) (material m) (bounds x0 y0 z0 x1 y1 z1))

defines the points of the box ``x0 <= x <= x1`` (and so on) where

    A x^2 + B y^2 + C z^2 + D xy + E xz + F yz + G x + H y + I z + J = 0

(POV-Ray's order of coefficients). The surface is clipped, not capped: the
box's faces are not part of it, so in general it is neither closed nor convex.
The normal is the gradient, out of the region where the left side is negative.
Defaults: the unit sphere ``(1 1 1 0 0 0 0 0 0 -1)`` and the box -1..1.

Checks when the file is read: every ``x0 < x1`` (else a located error); not all
coefficients zero (else a located error: every point would be on it); and a
quadric that has no point in its box (its left side keeps one sign there) is a
located *warning*, not an error: it renders as nothing, which is harmless, and a
file may well hold a quadric it does not show.

Convexity (for shadow rays, :class:`~raytracer.shapes.base.Shape`): a primitive
is marked convex exactly when the quadratic part S is positive semidefinite,
decided in exact rational arithmetic. Then the region ``Q <= 0`` is convex, so a
ray leaving the surface outwards never meets it again, clipped or not
(ellipsoids, elliptic paraboloids and cylinders, planes). Every other quadric
(cones, hyperboloids) is not.

The flattener keeps each instance's ``(3, 4)`` maps, its coefficients scaled by
a power of two so the largest is in [1, 2) (exact, and the same surface), and
its box (:class:`QuadricSet`); rays meet it in its frame
(:mod:`raytracer.shapes.quadric_kernel`, where the method and the error bound are).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.shapes import quadric_kernel
from raytracer.shapes.affine import (
    AffineKernel,
    AffineKind,
    AffineSet,
    AffineShapes,
    Given,
    Param,
    column,
    register,
)
from raytracer.shapes.ranges import check_length

__all__ = ["QUADRIC", "Quadric", "QuadricSet", "Quadrics", "is_convex", "range_in_box"]

UNIT_SPHERE = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0)
DEFAULT_BOUNDS = (-1.0, -1.0, -1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True, slots=True)
class Quadric:
    """``coeffs`` ``(A, ..., J)`` of a quadric, clipped to the box ``bounds`` (lo then hi)."""

    name: str
    coeffs: tuple[float, ...]
    bounds: tuple[float, ...]
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the surface in its own space: its box's shortest side."""
        lo, hi = self.bounds[:3], self.bounds[3:]
        return float(min(b - a for a, b in zip(lo, hi, strict=True)))


def _check(given: Given) -> dict:
    """Not every coefficient zero, ``x0 < x1`` (and y, z); a warning for an empty box."""
    coeffs, bounds = given.values["coeffs"], given.values["bounds"]
    if not any(coeffs):
        raise SceneError(
            "a quadric's coefficients must not all be zero (every point would be on it)",
            given.where("coeffs"),
        )
    coeffs = _rescaled(coeffs)
    for axis in range(3):
        if not bounds[axis] < bounds[axis + 3]:
            raise SceneError(
                f"a quadric's bounds need {'xyz'[axis]}0 < {'xyz'[axis]}1,"
                f" got {bounds[axis]:g} and {bounds[axis + 3]:g}",
                given.value_where("bounds", axis + 3),
            )
        side = bounds[axis + 3] - bounds[axis]
        check_length(side, f"a quadric's box side along {'xyz'[axis]}", given.where("bounds"))
    low, high = range_in_box(coeffs, bounds[:3], bounds[3:])
    if low > 0 or high < 0:
        given.warn(
            f"quadric {given.name!r} has no point in its bounds (its left side is"
            f" {'positive' if low > 0 else 'negative'} all over the box): it is not drawn",
            given.command,
        )
    return {"coeffs": coeffs, "bounds": bounds}


def _rescaled(coeffs: tuple[float, ...]) -> tuple[float, ...]:
    """Tiny coefficients scaled up by a power of two (exact): the same surface.

    The equation is homogeneous, so ``2^k Q = 0`` is ``Q = 0``; coefficients of
    1e-300 would otherwise underflow in the kernel's products (and in the check
    that the box holds a point of the surface). Ordinary coefficients are kept
    as they are.
    """
    largest = max(abs(c) for c in coeffs)
    if largest >= 2.0**-64:
        return coeffs
    shift = -math.frexp(largest)[1]
    return tuple(math.ldexp(c, shift) for c in coeffs)


def _symmetric(coeffs) -> tuple[NDArray, NDArray, float]:
    """``(S (3, 3), g (3,), J)`` with ``Q(x) = x.S x + 2 g.x + J``."""
    a, b, c, d, e, f, g, h, i, j = coeffs
    s = np.array([[a, d / 2, e / 2], [d / 2, b, f / 2], [e / 2, f / 2, c]])
    return s, np.array([g, h, i]) / 2, j


def range_in_box(coeffs, lo, hi) -> tuple[float, float]:
    """The smallest and largest value of the quadric's left side over a box.

    Parameters
    ----------
    coeffs : sequence of 10 float
        ``A .. J``.
    lo, hi : sequence of 3 float
        The box.

    Returns
    -------
    (float, float)

    Notes
    -----
    A quadratic's extremes over a box lie at a stationary point of its
    restriction to the relative interior of a face of some dimension (the
    interior, six faces, twelve edges, eight corners): each of the 27 cells
    fixes some coordinates at ``lo`` or ``hi`` and solves ``S_ff x_f = -(g_f +
    S_fc x_c)`` for the free ones. A singular ``S_ff`` has its extremes on the
    cell's boundary, which another cell covers.

    Examples
    --------
    >>> range_in_box((1, 1, 1, 0, 0, 0, 0, 0, 0, -1), (-1, -1, -1), (1, 1, 1))
    (-1.0, 2.0)
    """
    s, g, j = _symmetric(coeffs)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    values = []
    for cell in itertools.product((None, 0, 1), repeat=3):
        free = [i for i in range(3) if cell[i] is None]
        fixed = [i for i in range(3) if cell[i] is not None]
        x = np.array([(lo, hi)[cell[i]][i] if cell[i] is not None else 0.0 for i in range(3)])
        if free:
            system = s[np.ix_(free, free)]
            rhs = -(g[free] + s[np.ix_(free, fixed)] @ x[fixed])
            size = np.abs(system).max()
            if not abs(np.linalg.det(system)) > 1e-12 * size ** len(free):
                continue  # singular: the extremes are on the cell's boundary
            x[free] = np.linalg.solve(system, rhs)
            if np.any(x < lo) or np.any(x > hi):
                continue
        values.append(float(x @ s @ x + 2 * g @ x + j))
    return min(values), max(values)


def is_convex(coeffs) -> bool:
    """Whether the region where the quadric is negative is convex: S positive semidefinite.

    Decided exactly: every principal minor of S is non-negative, in rational
    arithmetic on the coefficients' exact values.

    Examples
    --------
    >>> is_convex(UNIT_SPHERE), is_convex((1, 1, -1, 0, 0, 0, 0, 0, 0, 0))  # sphere, cone
    (True, False)
    >>> is_convex((0, 0, 0, 0, 0, 0, 0, 0, 1, 0)), is_convex((1, 1, 0, 2, 0, 0, 0, 0, 0, -1))
    (True, True)
    >>> is_convex((1, 1, -1, 0, 0, 0, 0, 0, 0, -1))  # a hyperboloid of one sheet
    False
    """
    a, b, c, d, e, f = (Fraction(float(v)) for v in coeffs[:6])
    s = [[a, d / 2, e / 2], [d / 2, b, f / 2], [e / 2, f / 2, c]]
    minors = [s[i][i] for i in range(3)]
    minors += [s[i][i] * s[k][k] - s[i][k] ** 2 for i, k in ((0, 1), (0, 2), (1, 2))]
    minors.append(
        s[0][0] * (s[1][1] * s[2][2] - s[1][2] ** 2)
        - s[0][1] * (s[0][1] * s[2][2] - s[1][2] * s[0][2])
        + s[0][2] * (s[0][1] * s[1][2] - s[1][1] * s[0][2])
    )
    return all(m >= 0 for m in minors)


def normalized(coeffs) -> NDArray:
    """The coefficients scaled by a power of two so the largest magnitude is in [1, 2)."""
    values = np.array(coeffs, dtype=np.float64)
    _, exponent = math.frexp(float(np.abs(values).max()))  # max = m 2^e, 0.5 <= m < 1
    return np.ldexp(values, 1 - exponent)


# --------------------------------------------------------------------------------------
# The world's arrays


def box_bounds(world_from_object: NDArray, box: NDArray) -> tuple[NDArray, NDArray]:
    """World boxes ``(lo, hi)``, each ``(P, 3)``, round boxes ``(P, 6)`` under ``(P, 3, 4)`` maps.

    Widened by a few ulps so that every point the kernel accepts lies inside.
    """
    eps = np.finfo(world_from_object.dtype).eps
    mid = 0.5 * (box[:, :3] + box[:, 3:])
    half = 0.5 * (box[:, 3:] - box[:, :3])
    linear = world_from_object[:, :, :3]
    centre = np.einsum("pij,pj->pi", linear, mid) + world_from_object[:, :, 3]
    extent = np.einsum("pij,pj->pi", np.abs(linear), half)
    reach = np.einsum("pij,pj->pi", np.abs(linear), np.abs(mid)) + np.abs(
        world_from_object[:, :, 3]
    )
    extent = extent * (1 + 16 * eps) + 16 * eps * reach
    return centre - extent, centre + extent


class QuadricKernel(AffineKernel):
    """Quadrics clipped to boxes, in object space; see :mod:`raytracer.shapes.quadric_kernel`.

    Its columns: ``s (6, P)`` (A, B, C, D/2, E/2, F/2), ``g (3, P)`` (G/2, H/2, I/2),
    ``j (P,)``, and the box's corners ``lo``, ``hi (3, P)``.
    """

    # The slab test, two sets of coefficients and two roots' box tests keep many
    # temporaries alive per element.
    chunk_elements: ClassVar[int] = 1 << 13

    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances (:func:`.quadric_kernel.intersect`)."""
        s, g, j, lo, hi = (columns[key] for key in ("s", "g", "j", "lo", "hi"))
        return quadric_kernel.intersect_object(rays.o, rays.d, s, g, j, lo, hi, t_min, t_max)

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.quadric_kernel.surface`)."""
        s, g, j = columns["s"], columns["g"], columns["j"]
        inverse = rays.object_from_world
        return quadric_kernel.surface_object(world_from_object, inverse, s, g, j, rays.o, rays.d, t)

    def bounds(self, world_from_object, columns):
        """The clipping boxes' images (:func:`box_bounds`)."""
        return box_bounds(world_from_object, np.concatenate([columns["lo"], columns["hi"]]).T)


class Quadrics(AffineShapes):
    """Quadrics in the form ray queries use (:class:`QuadricKernel`)."""


@dataclass(frozen=True)
class QuadricSet(AffineSet):
    """Every quadric instance of a world.

    Attributes
    ----------
    coeffs : (P, 10) float
        ``A .. J``, scaled by a power of two (:func:`normalized`).
    box : (P, 6) float
        ``x0 y0 z0 x1 y1 z1``.
    convex : (P,) bool
        :func:`is_convex`.
    """

    coeffs: NDArray = field(metadata=column(10))
    box: NDArray = field(metadata=column(6))
    convex: NDArray = field(metadata=column(dtype=bool))
    kind: ClassVar[str] = "quadric"
    kernel: ClassVar[AffineKernel] = QuadricKernel()
    shape_type: ClassVar[type] = Quadrics

    def columns(self) -> dict[str, NDArray]:
        """The kernel's columns (:class:`QuadricKernel`), from the coefficients and boxes."""
        c = self.coeffs.T
        half = c[3:6] / 2
        return {
            "s": np.ascontiguousarray(np.concatenate([c[:3], half])),
            "g": np.ascontiguousarray(c[6:9] / 2),
            "j": np.ascontiguousarray(c[9]),
            "lo": np.ascontiguousarray(self.box[:, :3].T),
            "hi": np.ascontiguousarray(self.box[:, 3:].T),
        }

    def convexity(self) -> NDArray:
        """:func:`is_convex` of each quadric."""
        return self.convex

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``: the clipping boxes' images."""
        return box_bounds(self.world_from_object, self.box)

    def smallest_feature(self) -> float:
        """Half the shortest side of any clipping box, at its shortest world scale."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        if not len(linear):
            return float("inf")
        shortest = np.linalg.svd(linear, compute_uv=False)[:, -1]
        side = (self.box[:, 3:] - self.box[:, :3]).astype(np.float64).min(axis=1)
        return float((shortest * side / 2).min())


# --------------------------------------------------------------------------------------
# The flattener


def _prepare(definition: Quadric) -> tuple[None, dict]:
    row = {
        "coeffs": normalized(definition.coeffs),
        "box": definition.bounds,
        "convex": is_convex(definition.coeffs),
    }
    return None, row


QUADRIC = AffineKind(
    name="quadric",
    command="Quadric",
    noun="a quadric",
    definition=Quadric,
    params={
        "coeffs": Param("A B C D E F G H I J", UNIT_SPHERE),
        "bounds": Param("x0 y0 z0 x1 y1 z1", DEFAULT_BOUNDS),
    },
    check=_check,
    set_type=QuadricSet,
    prepare=_prepare,
    order=50,
)
KIND = register(QUADRIC)

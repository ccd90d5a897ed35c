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
from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.shapes import quadric_kernel, registry
from raytracer.shapes.base import Shape, affine_inverses, box_extent, box_spheres, cast_floats
from raytracer.shapes.ranges import check_length

__all__ = ["Quadric", "QuadricSet", "Quadrics", "is_convex", "range_in_box", "read_quadric"]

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


def read_quadric(reader, node, name: str) -> Quadric:
    """Read ``(Quadric name (coeffs A ... J) (material m) (bounds x0 y0 z0 x1 y1 z1))``.

    Raises
    ------
    SceneError
        Every coefficient zero, a box with ``x0 >= x1`` (or y, z), or no material.
    """
    from raytracer.scene.parser import MATERIAL, Arity

    table = {
        "coeffs": Arity("A B C D E F G H I J", 10, 10),
        "bounds": Arity("x0 y0 z0 x1 y1 z1", 6, 6),
        **MATERIAL,
    }
    subs = reader.subcommands(node.items[2:], "Quadric", table)
    coeffs, bounds = UNIT_SPHERE, DEFAULT_BOUNDS
    if "coeffs" in subs:
        coeffs = tuple(float(v) for v in subs["coeffs"].values)
        if not any(coeffs):
            raise SceneError(
                "a quadric's coefficients must not all be zero (every point would be on it)",
                subs["coeffs"].where,
            )
        coeffs = _rescaled(coeffs)
    if "bounds" in subs:
        sub = subs["bounds"]
        bounds = tuple(float(v) for v in sub.values)
        for axis in range(3):
            if not bounds[axis] < bounds[axis + 3]:
                token = sub.tokens[axis + 3]
                raise SceneError(
                    f"a quadric's bounds need {'xyz'[axis]}0 < {'xyz'[axis]}1,"
                    f" got {bounds[axis]:g} and {bounds[axis + 3]:g}",
                    getattr(token, "where", sub.where),
                )
            side = bounds[axis + 3] - bounds[axis]
            check_length(side, f"a quadric's box side along {'xyz'[axis]}", sub.where)
    material = reader.material_ref(subs, "quadric", name, node)
    low, high = range_in_box(coeffs, bounds[:3], bounds[3:])
    if low > 0 or high < 0:
        reader.warn(
            f"quadric {name!r} has no point in its bounds (its left side is"
            f" {'positive' if low > 0 else 'negative'} all over the box): it is not drawn",
            node.open,
        )
    return Quadric(name=name, coeffs=coeffs, bounds=bounds, material=material, where=node.open)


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


@dataclass(frozen=True)
class QuadricSet:
    """Every quadric instance of a world.

    Attributes
    ----------
    world_from_object, object_from_world : (P, 3, 4) float
        Top rows of each instance's matrix and of its inverse.
    coeffs : (P, 10) float
        ``A .. J``, scaled by a power of two (:func:`normalized`).
    box : (P, 6) float
        ``x0 y0 z0 x1 y1 z1``.
    convex : (P,) bool
        :func:`is_convex`.
    material : (P,) intp
        Material id of each quadric.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    coeffs: NDArray
    box: NDArray
    convex: NDArray
    material: NDArray
    kind: ClassVar[str] = "quadric"

    @property
    def count(self) -> int:
        """Number of quadrics."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``: the clipping boxes' images."""
        return box_bounds(self.world_from_object, self.box)

    def astype(self, dtype: DTypeLike) -> QuadricSet:
        """The same quadrics in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any quadric's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """Half the shortest side of any clipping box, at its shortest world scale."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        if not len(linear):
            return float("inf")
        shortest = np.linalg.svd(linear, compute_uv=False)[:, -1]
        side = (self.box[:, 3:] - self.box[:, :3]).astype(np.float64).min(axis=1)
        return float((shortest * side / 2).min())

    def shapes(self, first_id: int) -> list[Shape]:
        """One :class:`Quadrics` with global ids ``first_id + i``."""
        return [Quadrics.of(first_id + np.arange(self.count), self)]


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


@dataclass(frozen=True)
class Quadrics:
    """Quadrics in the form ray queries use; see :mod:`raytracer.shapes.quadric_kernel`.

    Maps are component-major ``(3, 4, P)`` (as :class:`~raytracer.shapes.sphere_set.Ellipsoids`
    keeps them), coefficients ``(K, P)``: a gather for N rays is a few 1-D takes.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    s: NDArray  # (6, P): A, B, C, D/2, E/2, F/2
    g: NDArray  # (3, P): G/2, H/2, I/2
    j: NDArray  # (P,)
    lo: NDArray  # (3, P)
    hi: NDArray  # (3, P)
    convex: NDArray  # (P,) bool
    material: NDArray
    # The slab test, two sets of coefficients and two roots' box tests keep many
    # temporaries alive per element.
    chunk_elements: ClassVar[int] = 1 << 13
    exact_spheres: ClassVar[bool] = False

    @classmethod
    def of(cls, ids: NDArray, quadrics: QuadricSet) -> Quadrics:
        """The shape of a world's :class:`QuadricSet`."""
        c = quadrics.coeffs.T
        half = c[3:6] / 2
        return cls(
            ids=ids,
            world_cm=np.ascontiguousarray(quadrics.world_from_object.transpose(1, 2, 0)),
            object_cm=np.ascontiguousarray(quadrics.object_from_world.transpose(1, 2, 0)),
            s=np.ascontiguousarray(np.concatenate([c[:3], half])),
            g=np.ascontiguousarray(c[6:9] / 2),
            j=np.ascontiguousarray(c[9]),
            lo=np.ascontiguousarray(quadrics.box[:, :3].T),
            hi=np.ascontiguousarray(quadrics.box[:, 3:].T),
            convex=quadrics.convex,
            material=quadrics.material,
        )

    @staticmethod
    def _maps(cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``."""
        return box_bounds(self.world_cm.transpose(2, 0, 1), np.concatenate([self.lo, self.hi]).T)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the quadrics' boxes."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every quadric."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        col = (slice(None), slice(None), None)
        return quadric_kernel.intersect(
            maps,
            self.s[col],
            self.g[col],
            self.j[:, None],
            self.lo[col],
            self.hi[col],
            origins,
            directions,
            t_min,
            t_max,
        )

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (quadric, ray) pairs."""
        return quadric_kernel.intersect(
            self._maps(self.object_cm, prims),
            self.s.take(prims, axis=1),
            self.g.take(prims, axis=1),
            self.j.take(prims),
            self.lo.take(prims, axis=1),
            self.hi.take(prims, axis=1),
            origins,
            directions,
            t_min,
            t_max,
        )

    def select(self, which: NDArray) -> Quadrics:
        """The quadrics at local indices ``which`` as a set of their own."""
        return Quadrics(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.s.take(which, axis=1),
            self.g.take(which, axis=1),
            self.j[which],
            self.lo.take(which, axis=1),
            self.hi.take(which, axis=1),
            self.convex[which],
            self.material[which],
        )

    def surface(self, prims, origins, directions, t):
        """Hit points, normals and bands of rays on the quadric each hit."""
        return quadric_kernel.surface(
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            self.s.take(prims, axis=1),
            self.g.take(prims, axis=1),
            self.j.take(prims),
            origins,
            directions,
            t,
        )


# --------------------------------------------------------------------------------------
# The flattener


class _Collector:
    """Quadric instances in world order: maps, scaled coefficients, boxes."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.coeffs: list[NDArray] = []
        self.box: list[tuple[float, ...]] = []
        self.convex: list[bool] = []
        self.material: list[int] = []
        # Per definition (by name): its scaled coefficients and convexity, worked out once.
        self._known: dict[str, tuple[NDArray, bool]] = {}

    def add(self, definition: Quadric, matrix: NDArray, material: int, instance) -> None:
        if definition.name not in self._known:
            self._known[definition.name] = (
                normalized(definition.coeffs),
                is_convex(definition.coeffs),
            )
        coeffs, convex = self._known[definition.name]
        self.world.append(np.array(matrix[:3], dtype=np.float64))
        self.coeffs.append(coeffs)
        self.box.append(definition.bounds)
        self.convex.append(convex)
        self.material.append(material)

    def finish(self) -> QuadricSet:
        if not self.world:
            empty = np.zeros((0, 3, 4))
            return QuadricSet(
                empty,
                empty.copy(),
                np.zeros((0, 10)),
                np.zeros((0, 6)),
                np.zeros(0, dtype=bool),
                np.zeros(0, dtype=np.intp),
            )
        world = np.array(self.world)
        return QuadricSet(
            world_from_object=world,
            object_from_world=affine_inverses(world),
            coeffs=np.array(self.coeffs),
            box=np.array(self.box, dtype=np.float64),
            convex=np.array(self.convex, dtype=bool),
            material=np.array(self.material, dtype=np.intp),
        )


KIND = registry.register(
    registry.ShapeKind(
        name="quadric",
        command="Quadric",
        definition=Quadric,
        read=read_quadric,
        collector=_Collector,
        noun="a quadric",
    )
)

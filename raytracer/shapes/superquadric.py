"""The ``Superquadric`` kind: POV-Ray's superellipsoid under affine maps.

``(Superquadric name (exponents e n) (material m))`` defines, in object space, the solid

    (|x|^(2/e) + |y|^(2/e))^(e/n) + |z|^(2/n) <= 1,        0 < e, n <= 4,

(contract section 9; e = n = 1, the default, is the unit sphere; small exponents are
box-like, 2 an octahedron, above 2 star-like with spikes along the axes). An instance
places it with its world matrix, as it places spheres. The flattener keeps every
instance as its ``(3, 4)`` map, its inverse and its exponents (:class:`SuperquadricSet`);
rays see them as one :class:`Superquadrics` (with the powers ``a = 2/e``, ``c = 2/n``),
whose tests are in :mod:`raytracer.shapes.superquadric_kernel` (the certified
first-root search, with its error bound). Normals are the gradient of the implicit
function through the inverse transpose; the solid is convex exactly where ``e <= 2``
and ``n <= 2`` (for larger exponents a line may cross its surface more than twice, so
shadow rays test their own primitive there).

Bounds: the box of the image of the solid under ``x -> L x + t`` has half extent
``h(row_i(L))`` along axis i, ``h`` the support function of the solid, which is the
support function of its convex hull: the dual nested norm
``h(w) = ||(||(w_x, w_y)||_A, w_z)||_C`` with ``A``, ``C`` the Hoelder conjugates of
``max(a, 1)`` and ``max(c, 1)`` (the hull of a star with ``a < 1`` is the diamond).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.shapes import registry
from raytracer.shapes import superquadric_kernel as kernel
from raytracer.shapes.base import Surface, affine_inverses, box_extent, box_spheres, cast_floats
from raytracer.shapes.ranges import MIN_EXPONENT

__all__ = ["SuperquadricDefinition", "SuperquadricSet", "Superquadrics", "support"]

MAX_EXPONENT = 4.0


@dataclass(frozen=True)
class SuperquadricDefinition:
    """``(Superquadric name (exponents e n) (material m))``."""

    name: str
    e: float
    n: float
    material: str
    where: Location


def support(linear: NDArray, a: NDArray, c: NDArray) -> NDArray:
    """Half extents ``(P, 3)`` of superquadrics under ``(P, 3, 3)`` linear maps.

    Row i of the map, ``w``, gives ``max(w . p)`` over the solid: the nested dual norm
    of the module notes.

    Examples
    --------
    The unit sphere (a = c = 2) scaled by 2 along x, and the octahedron (a = c = 1):

    >>> m = np.diag([2.0, 1.0, 1.0])[None]
    >>> support(m, np.array([2.0]), np.array([2.0])).round(12).tolist()
    [[2.0, 1.0, 1.0]]
    >>> r = np.array([[[1.0, 1.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    >>> support(r, np.array([1.0]), np.array([1.0])).round(12).tolist()
    [[1.0, 1.0, 1.0]]
    """
    floor = np.finfo(linear.dtype).tiny
    logs = np.log(np.maximum(np.abs(linear), floor))  # (P, 3 rows, 3 columns)
    a, c = (np.asarray(v, linear.dtype)[:, None] for v in (a, c))
    lq = kernel.log_dual_norm(logs[..., 0], logs[..., 1], a)
    return np.exp(kernel.log_dual_norm(lq, logs[..., 2], c))


def _padded_bounds(world: NDArray, a: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """``(lo, hi)``, each ``(P, 3)``, from ``(P, 3, 4)`` maps, grown by their rounding."""
    centre = world[:, :, 3]
    half = support(world[:, :, :3], a, c)
    # The support function passes through logs and exps (a few ulps each); the
    # accelerators add their own few ulps for the box tests.
    pad = 64 * np.finfo(world.dtype).eps * (np.abs(centre) + half)
    half = half + pad
    return centre - half, centre + half


def _smallest_radius(a: NDArray, c: NDArray) -> NDArray:
    """The shortest of the radii along the axes and diagonals: how thin the solid gets."""
    directions = np.array([[1, 0, 0], [0, 0, 1], [1, 1, 0], [1, 0, 1], [1, 1, 1]], float)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    logs = np.log(np.maximum(directions, np.finfo(float).tiny))
    lg = kernel.log_gauge(*(logs[:, i][:, None] for i in range(3)), a[None], c[None])[1]
    return np.exp(-lg).min(axis=0)


@dataclass(frozen=True)
class SuperquadricSet:
    """Every superquadric instance of a world: the unit solid under affine maps.

    Attributes
    ----------
    world_from_object, object_from_world : (P, 3, 4) float
        The maps (top rows) and their inverses.
    e, n : (P,) float
        The exponents.
    material : (P,) intp
    """

    world_from_object: NDArray
    object_from_world: NDArray
    e: NDArray
    n: NDArray
    material: NDArray
    kind: ClassVar[str] = "superquadric"

    @property
    def count(self) -> int:
        """Number of superquadrics."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes ``(lo, hi)``, each ``(P, 3)`` (module notes)."""
        a, c = kernel.exponents(self.e, self.n)
        return _padded_bounds(self.world_from_object, a, c)

    def astype(self, dtype: DTypeLike) -> SuperquadricSet:
        """The same superquadrics in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The smallest semi-axis times the solid's smallest radius (its spikes' waist)."""
        if not self.count:
            return 0.0
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        sigma = np.linalg.svd(linear, compute_uv=False)[:, -1]
        a, c = kernel.exponents(self.e.astype(np.float64), self.n.astype(np.float64))
        return float((sigma * _smallest_radius(a, c)).min())

    def shapes(self, first_id: int) -> list:
        """One :class:`Superquadrics` with global ids ``first_id + i``."""
        a, c = kernel.exponents(self.e, self.n)
        return [
            Superquadrics(
                ids=first_id + np.arange(self.count),
                world_cm=np.ascontiguousarray(self.world_from_object.transpose(1, 2, 0)),
                object_cm=np.ascontiguousarray(self.object_from_world.transpose(1, 2, 0)),
                a=a.astype(self.e.dtype),
                c=c.astype(self.e.dtype),
                material=self.material,
                convex=(self.e <= 2) & (self.n <= 2),
            )
        ]


@dataclass(frozen=True)
class Superquadrics:
    """Superquadrics in the form rays use; see :mod:`raytracer.shapes.superquadric_kernel`.

    The maps are component-major, ``(3, 4, P)``, as :class:`~raytracer.shapes.sphere_set.Ellipsoids`
    keeps them (gathers per pair are twelve 1-D takes).

    Attributes
    ----------
    a, c : (P,) float
        The powers ``2/e`` and ``2/n``.
    convex : (P,) bool
        ``e <= 2`` and ``n <= 2``.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    a: NDArray
    c: NDArray
    material: NDArray
    convex: NDArray
    # The search loops in Python over its steps, each costing a fixed time: large
    # chunks spread it (measured: 1 << 16 renders the gallery of 100 ~10% faster than
    # 1 << 14); its ~36 rows of state per pair stay ~20 MB.
    chunk_elements: ClassVar[int] = 1 << 16
    exact_spheres: ClassVar[bool] = False

    def _maps(self, cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight boxes ``(lo, hi)``, each ``(P, 3)``."""
        return _padded_bounds(self.world_cm.transpose(2, 0, 1), self.a, self.c)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the boxes."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every superquadric."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        a, c = self.a[:, None], self.c[:, None]
        return kernel.intersect(maps, a, c, origins, directions, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (superquadric, ray) pairs."""
        maps = self._maps(self.object_cm, prims)
        return kernel.intersect(
            maps, self.a.take(prims), self.c.take(prims), origins, directions, t_min, t_max
        )

    def select(self, which: NDArray) -> Superquadrics:
        """The superquadrics at local indices ``which`` as a set of their own."""
        return Superquadrics(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.a[which],
            self.c[which],
            self.material[which],
            self.convex[which],
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the superquadric each hit."""
        return kernel.surface(
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            self.a.take(prims),
            self.c.take(prims),
            origins,
            directions,
            t,
        )


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_superquadric(reader, node, name: str) -> SuperquadricDefinition:
    """Read ``(Superquadric name (exponents e n) (material m))``; e = n = 1 by default."""
    from raytracer.scene.parser import MATERIAL, Arity

    table = {"exponents": Arity("e n", 2, 2), **MATERIAL}
    subs = reader.subcommands(node.items[2:], "Superquadric", table)
    e = n = 1.0
    if "exponents" in subs:
        sub = subs["exponents"]
        e, n = (float(v) for v in sub.values)
        for value, token, label in zip((e, n), sub.tokens, ("e", "n"), strict=True):
            if not 0.0 < value <= MAX_EXPONENT:
                where = getattr(token, "where", sub.where)
                raise SceneError(
                    f"superquadric exponent {label} = {value:g} is outside (0, 4]", where
                )
            if value < MIN_EXPONENT:  # the shape is a box already; 2/e would overflow
                raise SceneError(
                    f"superquadric exponent {label} = {value:g} is smaller than the supported"
                    f" {MIN_EXPONENT:g}, where the shape is already a box (docs/robustness.md)",
                    getattr(token, "where", sub.where),
                )
    material = reader.material_ref(subs, "superquadric", name, node)
    return SuperquadricDefinition(name, e, n, material, node.open)


class _Collector:
    """Superquadric instances in world order, as ``(3, 4)`` maps and exponents."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.exponents: list[tuple[float, float]] = []
        self.material: list[int] = []

    def add(self, definition: SuperquadricDefinition, matrix, material: int, instance) -> None:
        self.world.append(np.asarray(matrix, float)[:3])
        self.exponents.append((definition.e, definition.n))
        self.material.append(material)

    def finish(self) -> SuperquadricSet:
        world = np.array(self.world, dtype=float).reshape(-1, 3, 4)
        en = np.array(self.exponents, dtype=float).reshape(-1, 2)
        if len(world):
            inverse = affine_inverses(world)
        else:
            inverse = world.copy()
        return SuperquadricSet(
            world, inverse, en[:, 0].copy(), en[:, 1].copy(), np.array(self.material, np.intp)
        )


KIND = registry.register(
    registry.ShapeKind(
        name="superquadric",
        command="Superquadric",
        definition=SuperquadricDefinition,
        read=read_superquadric,
        collector=_Collector,
        noun="a superquadric",
    )
)

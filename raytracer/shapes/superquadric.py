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

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.shapes import superquadric_kernel as kernel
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
from raytracer.shapes.ranges import MIN_EXPONENT

__all__ = [
    "SUPERQUADRIC",
    "SuperquadricDefinition",
    "SuperquadricSet",
    "Superquadrics",
    "support",
]

MAX_EXPONENT = 4.0


@dataclass(frozen=True)
class SuperquadricDefinition:
    """``(Superquadric name (exponents e n) (material m))``."""

    name: str
    e: float
    n: float
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the solid in its own space: 1 (the unit solid)."""
        return 1.0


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


class SuperquadricKernel(AffineKernel):
    """The unit superquadric in object space; see :mod:`raytracer.shapes.superquadric_kernel`.

    Its columns ``a`` and ``c`` are the powers ``2/e`` and ``2/n``.
    """

    # The search loops in Python over its steps, each costing a fixed time: large
    # chunks spread it (measured: 1 << 16 renders the gallery of 100 ~10% faster than
    # 1 << 14); its ~36 rows of state per pair stay ~20 MB.
    chunk_elements: ClassVar[int] = 1 << 16

    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances (:func:`.superquadric_kernel.intersect`)."""
        return kernel.intersect_object(rays.o, rays.d, columns["a"], columns["c"], t_min, t_max)

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.superquadric_kernel.surface`)."""
        o, d = np.stack(rays.o), np.stack(rays.d)
        a, c, inverse = columns["a"], columns["c"], rays.object_from_world
        return kernel.surface_object(world_from_object, inverse, a, c, o, d, t)

    def bounds(self, world_from_object, columns):
        """Tight boxes (module notes)."""
        return _padded_bounds(world_from_object, columns["a"], columns["c"])


class Superquadrics(AffineShapes):
    """Superquadrics in the form rays use (:class:`SuperquadricKernel`).

    Convex where ``e <= 2`` and ``n <= 2``.
    """


@dataclass(frozen=True)
class SuperquadricSet(AffineSet):
    """Every superquadric instance of a world: the unit solid under affine maps.

    Attributes
    ----------
    e, n : (P,) float
        The exponents.
    """

    e: NDArray = field(metadata=column())
    n: NDArray = field(metadata=column())
    kind: ClassVar[str] = "superquadric"
    kernel: ClassVar[AffineKernel] = SuperquadricKernel()
    shape_type: ClassVar[type] = Superquadrics

    def columns(self) -> dict[str, NDArray]:
        """The powers ``a = 2/e`` and ``c = 2/n``, in the world's dtype."""
        a, c = kernel.exponents(self.e, self.n)
        return {"a": a.astype(self.e.dtype), "c": c.astype(self.e.dtype)}

    def convexity(self) -> NDArray:
        """``e <= 2`` and ``n <= 2``."""
        return (self.e <= 2) & (self.n <= 2)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes ``(lo, hi)``, each ``(P, 3)`` (module notes)."""
        a, c = kernel.exponents(self.e, self.n)
        return _padded_bounds(self.world_from_object, a, c)

    def smallest_feature(self) -> float:
        """The smallest semi-axis times the solid's smallest radius (its spikes' waist)."""
        if not self.count:
            return 0.0
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        sigma = np.linalg.svd(linear, compute_uv=False)[:, -1]
        a, c = kernel.exponents(self.e.astype(np.float64), self.n.astype(np.float64))
        return float((sigma * _smallest_radius(a, c)).min())


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def _check(given: Given) -> dict:
    """Both exponents in ``(0, 4]``."""
    e, n = given.values["exponents"]
    for i, (value, label) in enumerate(zip((e, n), ("e", "n"), strict=True)):
        if not 0.0 < value <= MAX_EXPONENT:
            raise SceneError(
                f"superquadric exponent {label} = {value:g} is outside (0, 4]",
                given.value_where("exponents", i),
            )
        if value < MIN_EXPONENT:  # the shape is a box already; 2/e would overflow
            raise SceneError(
                f"superquadric exponent {label} = {value:g} is smaller than the supported"
                f" {MIN_EXPONENT:g}, where the shape is already a box (docs/robustness.md)",
                given.value_where("exponents", i),
            )
    return {"e": e, "n": n}


def _prepare(definition: SuperquadricDefinition) -> tuple[None, dict]:
    return None, {"e": definition.e, "n": definition.n}


SUPERQUADRIC = AffineKind(
    name="superquadric",
    command="Superquadric",
    noun="a superquadric",
    definition=SuperquadricDefinition,
    params={"exponents": Param("e n", (1.0, 1.0))},
    check=_check,
    set_type=SuperquadricSet,
    prepare=_prepare,
    order=70,
)
KIND = register(SUPERQUADRIC)

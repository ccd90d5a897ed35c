"""The contracts of a primitive kind, as types (pbrt's ``base/shape.h``).

A primitive kind lives at two levels, and implements one protocol at each:

* :class:`ShapeSet`: every primitive of the kind in a world, as the flattener
  leaves it (structure of arrays, one row per primitive, in world order). It
  says how many there are, which material each uses, how big they are (for the
  float32 check) and how to cast itself to another precision; and it hands out
  its primitives as :class:`Shape` objects, ready for rays.
* :class:`Shape`: a set of primitives in the form the ray queries use. The
  aggregate (:mod:`raytracer.accel.aggregate`) and its accelerators call only these
  methods, so they treat spheres, ellipsoids, triangles and any kind registered
  later alike.

A kind joins the renderer through a :class:`~raytracer.shapes.registry.ShapeKind`
(its scene command and its flattener); nothing outside :mod:`raytracer.shapes`
and the scene front end names a kind.

Array conventions: points and vectors are component-major, ``(3, N)``; a
``(3, 1)`` origin is shared by every ray. Directions are unit vectors, so ``t``
is a distance. Every intersection method returns ``inf`` where a ray misses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import DTypeLike, NDArray


@dataclass(frozen=True)
class Surface:
    """What a kind reports about the points its primitives were hit at.

    Attributes
    ----------
    point : (3, N) float
        World-space hit points.
    normal : (3, N) float
        Unit shading normals, outward (not yet turned to face the ray).
    band : (N,) float
        How far a spawned ray's origin must move along the geometric normal to be
        certainly off the surface, in the arithmetic the intersection tests will
        do: a bound on the point's rounding error projected on that normal, with a
        factor of two to spare. A world-space distance.
    geometric : (3, N) float or None
        Unit outward geometric normals where they differ from ``normal`` (smooth
        shaded triangles); None where the shading normal is the geometric one.
        Spawned rays leave along the geometric normal.
    """

    point: NDArray
    normal: NDArray
    band: NDArray
    geometric: NDArray | None = None


@runtime_checkable
class Shape(Protocol):
    """Primitives of one kind, in the form ray queries use.

    Attributes
    ----------
    ids : (P,) intp
        Global primitive ids, ascending (offsets into the world's tuple of kinds).
    material : (P,) intp
        Material id of each primitive.
    chunk_elements : int
        Tests run on chunks of about this many (primitive, ray) elements, so that
        the kernel's temporaries stay in cache.
    exact_spheres : bool
        Whether :meth:`bounding_spheres` are the primitives themselves (round
        spheres): shadow queries may then cull huge ones by their tangent planes
        (:mod:`raytracer.accel.cull`).
    convex : bool or (P,) bool
        Whether each primitive is convex (every line meets its surface at most
        twice, or along a segment of a face): a shadow ray leaving it outwards
        cannot meet it again, so it is left out of that ray's query. A torus is
        not; a triangle is (it is flat).
    """

    ids: NDArray
    material: NDArray
    chunk_elements: ClassVar[int]
    exact_spheres: ClassVar[bool]
    convex: bool | NDArray

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes ``(lo, hi)``, each ``(P, 3)``, for the BVH."""
        ...

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """``(3, P)`` centres and ``(P,)`` radii of spheres that hold the primitives."""
        ...

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every primitive.

        ``origins`` is ``(3, N)`` or ``(3, 1)``, ``directions`` ``(3, N)``,
        ``t_min`` and ``t_max`` ``(N,)``: a hit counts in the open range.
        """
        ...

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (primitive, ray) pairs.

        ``prims`` are local indices ``(M,)``; the rays' arrays are given per pair.
        """
        ...

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and error bands of N rays on primitives ``prims (N,)``."""
        ...

    def select(self, which: NDArray) -> Shape:
        """The primitives at local indices ``which``, as a set of their own."""
        ...


@runtime_checkable
class ShapeSet(Protocol):
    """Every primitive of one kind in a world, as flattened arrays.

    Attributes
    ----------
    kind : str
        The name of the kind, as registered (``"sphere"``).
    material : (P,) intp
        Material id of each primitive, in world order.
    """

    kind: ClassVar[str]
    material: NDArray

    @property
    def count(self) -> int:
        """Number of primitives."""
        ...

    def shapes(self, first_id: int) -> list[Shape]:
        """The primitives as :class:`Shape` objects, with global ids from ``first_id``.

        A kind may split its primitives into several shapes (round spheres and
        ellipsoids), as long as together they hold ids ``first_id ..
        first_id + count - 1``, each once.
        """
        ...

    def astype(self, dtype: DTypeLike) -> ShapeSet:
        """The same set with every float array in ``dtype``."""
        ...

    def extent(self) -> float:
        """The largest absolute world coordinate any primitive reaches."""
        ...

    def smallest_feature(self) -> float:
        """The size of the smallest detail, for the float32 check (0 if none)."""
        ...


@runtime_checkable
class TextureMapped(Protocol):
    """What a :class:`ShapeSet` may add: texture coordinates at points on its primitives.

    Optional: :mod:`raytracer.world.textures` asks a kind's set for this method where a
    textured material is hit, and a set without it gets the documented fallback,
    the texture's mean colour (docs/textures.md). It lives on the set, not on
    :class:`Shape`, because the set keeps each primitive's object frame (round
    spheres, as ray queries see them, keep no rotation).
    """

    def texcoords(self, prims: NDArray, points: NDArray) -> NDArray:
        """Texture coordinates ``(u, v)`` of points on primitives, ``(2, N)`` float.

        ``prims (N,)`` are indices into the set (a global id minus the set's first
        id); ``points (3, N)`` are world-space hit points on them. NaN where a
        primitive has no mapping (the fallback colour is used there).
        """
        ...


def cast_floats(obj, dtype: DTypeLike):
    """A frozen dataclass with every float array field cast to ``dtype``.

    Examples
    --------
    >>> @dataclass(frozen=True)
    ... class Box:
    ...     lo: NDArray
    ...     ids: NDArray
    >>> b = cast_floats(Box(np.zeros(2), np.arange(2)), np.float32)
    >>> b.lo.dtype, b.ids.dtype == np.arange(2).dtype
    (dtype('float32'), True)
    """
    dtype = np.dtype(dtype)
    changes = {
        name: value.astype(dtype)
        for name, value in vars(obj).items()
        if isinstance(value, np.ndarray) and value.dtype.kind == "f"
    }
    return replace(obj, **changes)


def box_spheres(lo: NDArray, hi: NDArray) -> tuple[NDArray, NDArray]:
    """The spheres round boxes ``(lo, hi)``, each ``(P, 3)``: ``(3, P)`` centres, ``(P,)`` radii.

    Examples
    --------
    >>> c, r = box_spheres(np.zeros((1, 3)), np.full((1, 3), 2.0))
    >>> c.ravel().tolist(), r.round(6).tolist()
    ([1.0, 1.0, 1.0], [1.732051])
    """
    return (0.5 * (lo + hi)).T, 0.5 * np.linalg.norm(hi - lo, axis=1)


def box_extent(lo: NDArray, hi: NDArray) -> float:
    """The largest absolute coordinate of boxes ``(lo, hi)``, each ``(P, 3)`` (0 if none).

    Examples
    --------
    >>> box_extent(np.array([[-3.0, 0.0, 1.0]]), np.array([[2.0, 1.0, 1.5]]))
    3.0
    """
    return float(max(np.abs(lo).max(initial=0.0), np.abs(hi).max(initial=0.0)))


def affine_inverses(world: NDArray) -> NDArray:
    """The inverses of affine maps given by their top rows ``(P, 3, 4)``, as top rows.

    ``x_obj = L^-1 (x - c) = L^-1 x - L^-1 c`` for ``x = L x_obj + c``.

    Examples
    --------
    >>> m = np.array([[[2.0, 0, 0, 1], [0, 4.0, 0, 0], [0, 0, 1.0, -3]]])
    >>> affine_inverses(m)[0].tolist()
    [[0.5, 0.0, 0.0, -0.5], [0.0, 0.25, 0.0, -0.0], [0.0, 0.0, 1.0, 3.0]]
    """
    linear_inv = np.linalg.inv(world[:, :, :3])
    offset = -np.einsum("sij,sj->si", linear_inv, world[:, :, 3])
    return np.concatenate([linear_inv, offset[:, :, None]], axis=2)

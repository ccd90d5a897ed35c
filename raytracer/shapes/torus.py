"""The ``Torus`` kind: POV-Ray's torus, a ring around the y axis, under affine maps.

``(Torus name (major R) (minor r) (material m))`` (SPEC.md section 9) is the surface

    (x^2 + y^2 + z^2 + R^2 - r^2)^2 = 4 R^2 (x^2 + z^2)

in its own frame: the points at distance r from the circle of radius R in the x-z
plane; defaults R = 1, r = 0.25. An instance places it with its world matrix M, as it
places a sphere (any affine M). The solid is where the left side is smaller, and
normals point out of it.

Radii: ``r <= 0``, ``R <= 0`` are located errors (with ``R = 0`` the equation is a
sphere counted twice, with no inside); a tube thinner than ``1e-5 R`` is a located
warning (below the kernel's resolution, it loses hits). ``R = r`` is the horn torus (the tube
touches itself at the centre). ``0 < R < r`` is a spindle torus, supported as the
equation has it: its surface is the outer "apple" and the inner "lemon" (the part
of the tube that crosses the axis), and its solid is the apple with the lemon
hollowed out, so from outside it looks like the apple, and through glass the lemon
shows as a cavity. The two meet at the apexes ``(0, +-sqrt(r^2 - R^2), 0)``, where
the normal is undefined (each side gets its own sheet's normal).

The flattener keeps every instance as the torus of outer radius 1,
``major = R / (R + r)``, ``minor = r / (R + r)``, under ``M S(R + r)``
(:class:`TorusSet`); rays meet it through :class:`Tori` and the kernel in
:mod:`raytracer.shapes.torus_kernel` (a quartic in closed form, shifted to the
ray's foot point, polished by Newton's method on the surface's product form; its
docstring has the error bound). A torus is not convex: a shadow ray leaving it may
meet it again (its inner side is shadowed by the rest of the ring), so
:attr:`Tori.convex` is False and shadow rays test their own torus too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.scene import transforms
from raytracer.shapes import registry, torus_kernel
from raytracer.shapes.base import Surface, affine_inverses, box_extent, cast_floats
from raytracer.shapes.ranges import check_length

__all__ = ["Tori", "Torus", "TorusSet", "read_torus"]

DEFAULT_MAJOR = 1.0
DEFAULT_MINOR = 0.25
# The thinnest tube (minor / major) the kernel resolves: thinner ones lose hits, as
# the quartic's two roots across the tube come closer than its closed form separates
# (torus_kernel's error bound); the reader warns.
THINNEST = 1e-5


@dataclass(frozen=True, slots=True)
class Torus:
    """``(Torus name (major R) (minor r) (material m))``: a torus around its y axis."""

    name: str
    major: float
    minor: float
    material: str
    where: Location


def torus_bounds(world_from_object: NDArray, major: NDArray, minor: NDArray):
    """Tight boxes ``(lo, hi)``, each ``(P, 3)``, of tori under ``(P, 3, 4)`` maps.

    Notes
    -----
    The torus is the core circle (radius ``major`` in the x-z plane) swept by a ball
    of radius ``minor``; its image's extent along axis i is the sum of the two
    images' (support functions add under Minkowski sums): ``major |(L_i0, L_i2)|``
    for the ellipse and ``minor |L_i|`` for the ellipsoid. A few ulps are added so
    that rounding never makes the box smaller than the torus.
    """
    linear = world_from_object[:, :, :3]
    centre = world_from_object[:, :, 3]
    half = major[:, None] * np.sqrt(linear[:, :, 0] ** 2 + linear[:, :, 2] ** 2)
    half += minor[:, None] * np.sqrt(np.sum(linear**2, axis=2))
    eps = np.finfo(world_from_object.dtype).eps
    half += 8 * eps * (half + np.abs(centre))
    return centre - half, centre + half


@dataclass(frozen=True)
class TorusSet:
    """Every torus instance of a world, as the torus of outer radius 1 under an affine map.

    Attributes
    ----------
    world_from_object : (P, 3, 4) float
        Top rows of the matrix taking the object-space torus to the instance.
    object_from_world : (P, 3, 4) float
        Its inverse (top rows).
    major, minor : (P,) float
        ``R / (R + r)`` and ``r / (R + r)``: the radii in object space.
    material : (P,) intp
        Material id of each torus.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    major: NDArray
    minor: NDArray
    material: NDArray
    kind: ClassVar[str] = "torus"

    @property
    def count(self) -> int:
        """Number of tori."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes ``(lo, hi)``, each ``(P, 3)`` (see :func:`torus_bounds`)."""
        return torus_bounds(self.world_from_object, self.major, self.minor)

    def astype(self, dtype: DTypeLike) -> TorusSet:
        """The same tori in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any torus's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The thinnest tube: ``minor`` times the map's smallest stretch."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        if not len(linear):
            return float(np.inf)
        stretch = np.linalg.svd(linear, compute_uv=False)[:, -1]
        return float((self.minor.astype(np.float64) * stretch).min())

    def shapes(self, first_id: int) -> list:
        """One :class:`Tori` with global ids ``first_id + i``."""
        ids = first_id + np.arange(self.count)
        return [
            Tori.of(
                ids,
                self.world_from_object,
                self.object_from_world,
                self.major,
                self.minor,
                self.material,
            )
        ]


@dataclass(frozen=True)
class Tori:
    """Tori in the form ray queries use; see :mod:`raytracer.shapes.torus_kernel`.

    The maps are stored component-major, ``(3, 4, P)``, as for ellipsoids, so that
    gathering those of M pairs is twelve 1-D takes.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    major: NDArray  # (P,)
    minor: NDArray  # (P,)
    material: NDArray
    # The quartic keeps about twenty (4, M) temporaries alive: smaller chunks than
    # the spheres' keep them in cache.
    chunk_elements: ClassVar[int] = 1 << 14
    exact_spheres: ClassVar[bool] = False
    convex: ClassVar[bool] = False

    @classmethod
    def of(cls, ids, world_from_object, object_from_world, major, minor, material) -> Tori:
        """From ``(P, 3, 4)`` maps."""
        return cls(
            ids,
            np.ascontiguousarray(world_from_object.transpose(1, 2, 0)),
            np.ascontiguousarray(object_from_world.transpose(1, 2, 0)),
            major,
            minor,
            material,
        )

    def _maps(self, cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight boxes ``(lo, hi)``, each ``(P, 3)`` (see :func:`torus_bounds`)."""
        return torus_bounds(self.world_cm.transpose(2, 0, 1), self.major, self.minor)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """``(3, P)`` centres and ``(P,)`` radii: the outer radius 1 under the largest stretch."""
        linear = self.world_cm[:, :3].transpose(2, 0, 1).astype(np.float64)
        stretch = np.linalg.svd(linear, compute_uv=False)[:, 0] if len(linear) else np.zeros(0)
        radius = (stretch * (1 + 1e-9)).astype(self.world_cm.dtype)
        return np.ascontiguousarray(self.world_cm[:, 3]), radius

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every torus."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        return torus_kernel.intersect(
            maps, self.major[:, None], self.minor[:, None], origins, directions, t_min, t_max
        )

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (torus, ray) pairs."""
        return torus_kernel.intersect(
            self._maps(self.object_cm, prims),
            self.major.take(prims),
            self.minor.take(prims),
            origins,
            directions,
            t_min,
            t_max,
        )

    def select(self, which: NDArray) -> Tori:
        """The tori at local indices ``which`` as a set of their own."""
        return Tori(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.major[which],
            self.minor[which],
            self.material[which],
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the torus each hit."""
        return torus_kernel.surface(
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            self.major.take(prims),
            self.minor.take(prims),
            origins,
            directions,
            t,
        )


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_torus(reader, node, name: str) -> Torus:
    """Read ``(Torus name (major R) (minor r) (material m))``; defaults R = 1, r = 0.25."""
    from raytracer.scene.parser import MATERIAL, Arity

    table = {"major": Arity("R", 1, 1), "minor": Arity("r", 1, 1), **MATERIAL}
    subs = reader.subcommands(node.items[2:], "Torus", table)
    major = float(subs["major"].values[0]) if "major" in subs else DEFAULT_MAJOR
    minor = float(subs["minor"].values[0]) if "minor" in subs else DEFAULT_MINOR
    if not minor > 0:
        where = subs["minor"].where if "minor" in subs else node.open
        raise SceneError(f"a torus's minor radius must be positive, got {minor:g}", where)
    if not major > 0:
        where = subs["major"].where if "major" in subs else node.open
        hint = " (with 0 the torus is a sphere counted twice: use a Sphere)" if major == 0 else ""
        raise SceneError(f"a torus's major radius must be positive, got {major:g}{hint}", where)
    for value, key in ((major, "major"), (minor, "minor")):
        where = subs[key].where if key in subs else node.open
        check_length(value, f"a torus's {key} radius", where)
    if minor < THINNEST * major:
        where = subs["minor"].where if "minor" in subs else node.open
        reader.warn(
            f"a torus's tube thinner than {THINNEST:g} of its ring is below the kernel's"
            " resolution: some of its hits will be lost",
            where,
        )
    material = reader.material_ref(subs, "torus", name, node)
    return Torus(name=name, major=major, minor=minor, material=material, where=node.open)


class _Collector:
    """Torus instances in world order, as ``(3, 4)`` maps of the torus of outer radius 1."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.major: list[float] = []
        self.minor: list[float] = []
        self.material: list[int] = []

    def add(self, definition: Torus, matrix: NDArray, material: int, instance) -> None:
        outer = definition.major + definition.minor
        self.world.append(matrix[:3] @ transforms.scale(outer, outer, outer))
        self.major.append(definition.major / outer)
        self.minor.append(definition.minor / outer)
        self.material.append(material)

    def finish(self) -> TorusSet:
        if not self.world:
            empty = np.zeros((0, 3, 4))
            return TorusSet(empty, empty.copy(), np.zeros(0), np.zeros(0), np.zeros(0, np.intp))
        world = np.array(self.world)
        return TorusSet(
            world_from_object=world,
            object_from_world=affine_inverses(world),
            major=np.array(self.major),
            minor=np.array(self.minor),
            material=np.array(self.material, dtype=np.intp),
        )


KIND = registry.register(
    registry.ShapeKind(
        name="torus",
        command="Torus",
        definition=Torus,
        read=read_torus,
        collector=_Collector,
        noun="a torus",
    )
)

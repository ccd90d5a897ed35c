"""The ``Lens`` kind: biconvex lenses, the intersection of two balls, under affine maps.

The scene command ``(Lens name (radius r) (width w) (material m))`` (docs/contract.md
section 9) defines the intersection of the two balls of radius r centred at
``(0, 0, +(r - w/2))`` and ``(0, 0, -(r - w/2))``: a lens of thickness w along z
whose rim, the circle where its two spherical faces meet, has radius
``sqrt(w (r - w/4))``. Defaults r = 1, w = 0.5; ``0 < w <= 2r`` (w = 2r is the
whole ball). Each face's normal is its own sphere's outward normal.

The flattener keeps every instance as the lens of radius 1 under ``M S(r)``
(:class:`LensSet`: ``(P, 3, 4)`` maps and the balls' offset ``k = 1 - w/(2r)``),
and rays meet it in that frame (:mod:`raytracer.shapes.lens_kernel`: the
intersection of the ray's spans in the two balls, each from the stable sphere
quadratic; error bound there). A lens is convex and closed, so shadow rays
leaving it outwards skip it and refraction sees a solid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.scene import transforms
from raytracer.shapes import lens_kernel, registry
from raytracer.shapes.base import Shape, affine_inverses, box_extent, box_spheres, cast_floats
from raytracer.shapes.ranges import check_length

__all__ = ["Lens", "LensSet", "Lenses", "read_lens"]

DEFAULT_RADIUS = 1.0
DEFAULT_WIDTH = 0.5


@dataclass(frozen=True, slots=True)
class Lens:
    """A biconvex lens of ``radius`` and ``width`` centred at the origin, its axis z."""

    name: str
    radius: float
    width: float
    material: str
    where: Location


def read_lens(reader, node, name: str) -> Lens:
    """Read ``(Lens name (radius r) (width w) (material m))``.

    Raises
    ------
    SceneError
        A radius that is not positive, a width outside ``(0, 2r]``, a radius or
        width below the supported size (:mod:`raytracer.shapes.ranges`), or no
        material.
    """
    from raytracer.scene.parser import MATERIAL, Arity

    table = {"radius": Arity("r", 1, 1), "width": Arity("w", 1, 1), **MATERIAL}
    subs = reader.subcommands(node.items[2:], "Lens", table)
    radius, width = DEFAULT_RADIUS, DEFAULT_WIDTH
    if "radius" in subs:
        radius = float(subs["radius"].values[0])
        if not radius > 0:
            raise SceneError(
                f"a lens's radius must be positive, got {radius:g}", subs["radius"].where
            )
        check_length(radius, "a lens's radius", subs["radius"].where)
    if "width" in subs:
        width = float(subs["width"].values[0])
        where = subs["width"].where
    else:
        where = subs["radius"].where if "radius" in subs else node.open
    if not 0 < width <= 2 * radius:
        given = "" if "width" in subs else " (the default)"
        raise SceneError(
            f"a lens's width must be in (0, 2 radius] = (0, {2 * radius:g}], got {width:g}{given}",
            where,
        )
    check_length(width, "a lens's width", where)
    material = reader.material_ref(subs, "lens", name, node)
    return Lens(name=name, radius=radius, width=width, material=material, where=node.open)


# --------------------------------------------------------------------------------------
# The world's arrays


@dataclass(frozen=True)
class LensSet:
    """Every lens instance of a world: the lens of radius 1 under an affine map.

    Attributes
    ----------
    world_from_object : (P, 3, 4) float
        Top rows of the matrix taking the radius-1 lens to the instance.
    object_from_world : (P, 3, 4) float
        Its inverse (top rows).
    k : (P,) float
        The balls' centres are at ``z = +-k``, ``k = 1 - w / (2 r)`` in ``[0, 1)``.
    material : (P,) intp
        Material id of each lens.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    k: NDArray
    material: NDArray
    kind: ClassVar[str] = "lens"

    @property
    def count(self) -> int:
        """Number of lenses."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes ``(lo, hi)``, each ``(P, 3)``."""
        return lens_bounds(self.world_from_object, self.k)

    def astype(self, dtype: DTypeLike) -> LensSet:
        """The same lenses in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any lens's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The thinnest lens's thickness, at its shortest world scale."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        shortest = np.linalg.svd(linear, compute_uv=False)[:, -1] if len(linear) else np.zeros(0)
        return float((shortest * 2 * (1 - self.k.astype(np.float64))).min(initial=np.inf))

    def shapes(self, first_id: int) -> list[Shape]:
        """One :class:`Lenses` with global ids ``first_id + i``."""
        ids = first_id + np.arange(self.count)
        return [
            Lenses.of(ids, self.world_from_object, self.object_from_world, self.k, self.material)
        ]


def lens_bounds(world_from_object: NDArray, k: NDArray) -> tuple[NDArray, NDArray]:
    """Boxes ``(lo, hi)``, each ``(P, 3)``, of lenses under ``(P, 3, 4)`` maps.

    The support function of the lens along each axis
    (:func:`~raytracer.shapes.lens_kernel.support`), widened by a few ulps of the
    box so that every point the kernel can report lies inside.
    """
    eps = np.finfo(world_from_object.dtype).eps
    centre = world_from_object[:, :, 3]
    half = lens_kernel.support(world_from_object[:, :, :3], k)
    half = half * (1 + 16 * eps) + 16 * eps * np.abs(centre)
    return centre - half, centre + half


@dataclass(frozen=True)
class Lenses:
    """Lenses in the form ray queries use; see :mod:`raytracer.shapes.lens_kernel`.

    The maps are stored component-major, ``(3, 4, P)``, as
    :class:`~raytracer.shapes.sphere_set.Ellipsoids` stores them, so that
    gathering N rays' maps is twelve 1-D takes.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    k: NDArray  # (P,)
    material: NDArray
    # Two balls' worth of temporaries per element: half the ellipsoids' chunks.
    chunk_elements: ClassVar[int] = 1 << 13
    exact_spheres: ClassVar[bool] = False
    convex: ClassVar[bool] = True

    @classmethod
    def of(cls, ids, world_from_object, object_from_world, k, material) -> Lenses:
        """From ``(P, 3, 4)`` maps."""
        return cls(
            ids,
            np.ascontiguousarray(world_from_object.transpose(1, 2, 0)),
            np.ascontiguousarray(object_from_world.transpose(1, 2, 0)),
            k,
            material,
        )

    @staticmethod
    def _maps(cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight boxes ``(lo, hi)``, each ``(P, 3)``."""
        return lens_bounds(self.world_cm.transpose(2, 0, 1), self.k)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the lenses' boxes."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every lens."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        return lens_kernel.intersect(maps, self.k[:, None], origins, directions, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (lens, ray) pairs."""
        maps = self._maps(self.object_cm, prims)
        return lens_kernel.intersect(maps, self.k.take(prims), origins, directions, t_min, t_max)

    def select(self, which: NDArray) -> Lenses:
        """The lenses at local indices ``which`` as a set of their own."""
        return Lenses(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.k[which],
            self.material[which],
        )

    def surface(self, prims, origins, directions, t):
        """Hit points, normals and bands of rays on the lens each hit."""
        return lens_kernel.surface(
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            self.k.take(prims),
            origins,
            directions,
            t,
        )


# --------------------------------------------------------------------------------------
# The flattener


class _Collector:
    """Lens instances in world order, as maps of the radius-1 lens."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.k: list[float] = []
        self.material: list[int] = []

    def add(self, definition: Lens, matrix: NDArray, material: int, instance) -> None:
        r = definition.radius
        self.world.append(matrix[:3] @ transforms.scale(r, r, r))
        # The balls' offset in units of r: 0 for w = 2r (the same ball twice).
        self.k.append(1.0 - definition.width / (2.0 * r))
        self.material.append(material)

    def finish(self) -> LensSet:
        if not self.world:
            empty = np.zeros((0, 3, 4))
            return LensSet(empty, empty.copy(), np.zeros(0), np.zeros(0, dtype=np.intp))
        world = np.array(self.world)
        return LensSet(
            world_from_object=world,
            object_from_world=affine_inverses(world),
            k=np.array(self.k),
            material=np.array(self.material, dtype=np.intp),
        )


KIND = registry.register(
    registry.ShapeKind(
        name="lens",
        command="Lens",
        definition=Lens,
        read=read_lens,
        collector=_Collector,
        noun="a lens",
    )
)

"""The ``Sphere`` kind: unit spheres under affine maps, round or not.

The scene command ``(Sphere name (radius r) (material m))`` defines a sphere of
radius r at the origin of its frame; an instance places it with its world matrix
M, so it may come out as an ellipsoid (docs/contract.md section 1). The flattener keeps
every instance as the unit sphere under ``M S(r)`` (:class:`SphereSet`); for rays
they split in two shapes:

* :class:`RoundSpheres`: instances whose map is a rotation times a uniform
  scale, tested in world space by centre and radius (:mod:`.spheres`);
* :class:`Ellipsoids`: the others, tested in object space (:mod:`.ellipsoids`).

Both keep the sphere's global id, so the split never changes which of two
equally near primitives a ray reports (the lower id wins).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import SceneError
from raytracer.scene import model, transforms
from raytracer.shapes import ellipsoids, registry, spheres
from raytracer.shapes.base import Surface, affine_inverses, box_extent, box_spheres, cast_floats

__all__ = ["Ellipsoids", "RoundSpheres", "SphereSet", "round_spheres"]


@dataclass(frozen=True)
class SphereSet:
    """Every sphere instance of a world, as a unit sphere under an affine map.

    Attributes
    ----------
    world_from_object : (S, 3, 4) float
        Top rows of the matrix taking the unit sphere to the instance.
    object_from_world : (S, 3, 4) float
        Its inverse (top rows).
    material : (S,) intp
        Material id of each sphere.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    material: NDArray
    kind: ClassVar[str] = "sphere"

    @property
    def count(self) -> int:
        """Number of spheres."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes, ``(lo, hi)``, each ``(S, 3)``.

        Notes
        -----
        The image of the unit sphere under ``x -> L x + c`` has half extent
        ``|row_i(L)|`` along axis i: the support function of an ellipsoid.
        """
        centre = self.world_from_object[:, :, 3]
        half = np.sqrt(np.sum(self.world_from_object[:, :, :3] ** 2, axis=2))
        return centre - half, centre + half

    def astype(self, dtype: DTypeLike) -> SphereSet:
        """The same spheres in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any sphere's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The smallest semi-axis of any sphere."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        return float(np.linalg.svd(linear, compute_uv=False)[:, -1].min(initial=np.inf))

    def texcoords(self, prims: NDArray, points: NDArray) -> NDArray:
        """Longitude and latitude of points on spheres, in object space, ``(2, N)``.

        Parameters
        ----------
        prims : (N,) intp
            Indices of the spheres.
        points : (3, N) float
            World-space points on them.

        Returns
        -------
        (2, N) float
            ``u = 1/2 + atan2(x, z) / (2 pi)``, ``v = 1/2 + asin(y) / pi`` of the
            direction ``(x, y, z)`` from the centre in the sphere's own frame
            (before its instance's transforms): the +y axis is north (``v = 1``),
            the meridian ``u = 1/2`` faces +z and u grows towards +x, east seen
            from outside, so an equirectangular world map wraps an unrotated
            sphere as a globe, north up, with its centre column facing +z.

        Examples
        --------
        >>> s = SphereSet(np.eye(3, 4)[None], np.eye(3, 4)[None], np.zeros(1, np.intp))
        >>> p = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
        >>> s.texcoords(np.zeros(3, np.intp), p).round(3).tolist()
        [[0.5, 0.75, 0.5], [0.5, 0.5, 1.0]]
        """
        inverse = self.object_from_world[prims]  # (N, 3, 4)
        local = np.einsum("nij,jn->in", inverse[:, :, :3], points) + inverse[:, :, 3].T
        # Hit points are on the unit sphere to rounding: normalise before asin.
        length = np.sqrt(np.sum(local * local, axis=0))
        y = np.divide(local[1], length, out=np.zeros_like(length), where=length > 0)
        u = 0.5 + np.arctan2(local[0], local[2]) / (2 * np.pi)
        v = 0.5 + np.arcsin(np.clip(y, -1.0, 1.0)) / np.pi
        return np.stack([u, v])

    def shapes(self, first_id: int) -> list:
        """Round spheres and ellipsoids, with global ids ``first_id + i``."""
        is_round, radius = round_spheres(self.world_from_object[:, :, :3])
        ids = first_id + np.arange(self.count)
        out: list = []
        if is_round.any():
            out.append(
                RoundSpheres(
                    ids=ids[is_round],
                    center=np.ascontiguousarray(self.world_from_object[is_round, :, 3].T),
                    radius=radius[is_round],
                    material=self.material[is_round],
                )
            )
        if not is_round.all():
            e = ~is_round
            out.append(
                Ellipsoids.of(
                    ids[e], self.world_from_object[e], self.object_from_world[e], self.material[e]
                )
            )
        return out


@dataclass(frozen=True)
class RoundSpheres:
    """Spheres given by centre and radius; see :mod:`raytracer.shapes.spheres`."""

    ids: NDArray
    center: NDArray  # (3, P), component-major for fast gathers
    radius: NDArray  # (P,)
    material: NDArray
    # Each sphere's error band (one number per sphere), worked out once here
    # rather than for every hit.
    band: NDArray = field(init=False)
    chunk_elements: ClassVar[int] = 1 << 15
    exact_spheres: ClassVar[bool] = True
    convex: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "band", spheres.band(self.center, self.radius))

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``."""
        c, r = self.center.T, self.radius[:, None]
        return c - r, c + r

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres themselves: ``(3, P)`` centres, ``(P,)`` radii."""
        return self.center, self.radius

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every sphere."""
        return spheres.intersect(
            self.center[:, :, None], self.radius[:, None], origins, directions, t_min, t_max
        )

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (sphere, ray) pairs."""
        center = self.center.take(prims, axis=1)
        return spheres.intersect(center, self.radius.take(prims), origins, directions, t_min, t_max)

    def select(self, which: NDArray) -> RoundSpheres:
        """The spheres at local indices ``which`` as a set of their own."""
        return RoundSpheres(
            self.ids[which],
            self.center.take(which, axis=1),
            self.radius[which],
            self.material[which],
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the sphere each hit."""
        return spheres.surface(
            self.center.take(prims, axis=1),
            self.radius[prims],
            origins,
            directions,
            t,
            self.band[prims],
        )


@dataclass(frozen=True)
class Ellipsoids:
    """Unit spheres under general affine maps; see :mod:`raytracer.shapes.ellipsoids`.

    The maps are stored component-major, ``(3, 4, P)``, so that gathering those of
    N rays' primitives is twelve 1-D takes, and are handed to the kernels as
    ``(N, 3, 4)`` views whose ``[..., i, j]`` are contiguous.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    material: NDArray
    # Smaller chunks than the round spheres': the object-space ray's six rows and
    # the quadric's terms keep more temporaries alive per element.
    chunk_elements: ClassVar[int] = 1 << 14
    exact_spheres: ClassVar[bool] = False
    convex: ClassVar[bool] = True

    @classmethod
    def of(cls, ids, world_from_object, object_from_world, material) -> Ellipsoids:
        """From ``(P, 3, 4)`` maps."""
        return cls(
            ids,
            np.ascontiguousarray(world_from_object.transpose(1, 2, 0)),
            np.ascontiguousarray(object_from_world.transpose(1, 2, 0)),
            material,
        )

    def _maps(self, cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight boxes ``(lo, hi)``: the half extent along axis i is ``|row_i(L)|``."""
        centre = self.world_cm[:, 3].T
        half = np.sqrt(np.sum(self.world_cm[:, :3] ** 2, axis=1)).T
        return centre - half, centre + half

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the ellipsoids' boxes."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every ellipsoid."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        return ellipsoids.intersect(maps, origins, directions, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (ellipsoid, ray) pairs."""
        maps = self._maps(self.object_cm, prims)
        return ellipsoids.intersect(maps, origins, directions, t_min, t_max)

    def select(self, which: NDArray) -> Ellipsoids:
        """The ellipsoids at local indices ``which`` as a set of their own."""
        return Ellipsoids(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.material[which],
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the ellipsoid each hit."""
        return ellipsoids.surface(
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            origins,
            directions,
            t,
        )


def round_spheres(linear: NDArray) -> tuple[NDArray, NDArray]:
    """Which ``(S, 3, 3)`` linear maps are a rotation times a uniform scale, and the scale.

    ``L^T L = r^2 I`` exactly for such maps; rounding in the rotation leaves a
    residual of a few ulps of ``r^2``, which is allowed (8 ulps). Mirror images
    (a negative scale) count too: the set of points is the same sphere.

    Returns
    -------
    round : (S,) bool
    radius : (S,) float
    """
    gram = np.einsum("sji,sjk->sik", linear, linear)
    r2 = np.trace(gram, axis1=1, axis2=2) / 3
    residual = np.abs(gram - r2[:, None, None] * np.eye(3)).max(axis=(1, 2), initial=0.0)
    eps = np.finfo(linear.dtype).eps
    return residual <= 8 * eps * r2, np.sqrt(r2)


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_sphere(reader, node, name: str) -> model.Sphere:
    """Read ``(Sphere name (radius r) (material m))``; the radius defaults to 1."""
    from raytracer.scene.parser import MATERIAL, Arity

    subs = reader.subcommands(node.items[2:], "Sphere", {"radius": Arity("r", 1, 1), **MATERIAL})
    radius = 1.0
    if "radius" in subs:
        radius = float(subs["radius"].values[0])
        if radius == 0.0:
            raise SceneError("radius must not be zero", subs["radius"].where)
    material = reader.material_ref(subs, "sphere", name, node)
    # A negative radius describes the same set of points.
    return model.Sphere(name=name, radius=abs(radius), material=material, where=node.open)


class _Collector:
    """Sphere instances in world order, as ``(3, 4)`` maps of the unit sphere."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.material: list[int] = []

    def add(self, definition: model.Sphere, matrix: NDArray, material: int, instance) -> None:
        self.world.append(matrix[:3] @ transforms.scale(*[definition.radius] * 3))
        self.material.append(material)

    def finish(self) -> SphereSet:
        if not self.world:
            empty = np.zeros((0, 3, 4))
            return SphereSet(empty, empty.copy(), np.zeros(0, dtype=np.intp))
        world = np.array(self.world)
        return SphereSet(
            world_from_object=world,
            object_from_world=affine_inverses(world),
            material=np.array(self.material, dtype=np.intp),
        )


KIND = registry.register(
    registry.ShapeKind(
        name="sphere",
        command="Sphere",
        definition=model.Sphere,
        read=read_sphere,
        collector=_Collector,
        noun="a sphere",
    )
)

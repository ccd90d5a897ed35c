"""Primitive kinds: each one a set of arrays and the math of rays against it.

A kind offers the same few things, so that the acceleration structure and the
tracer treat spheres, ellipsoids and triangles alike:

* ``ids``: ``(P,)`` global primitive ids (ascending), and ``material``: ``(P,)``;
* ``bounds()`` -> ``(lo, hi)``, ``(P, 3)`` boxes for the BVH;
* ``intersect_all(origins, directions, t_min, t_max)`` -> ``(P, N)`` hit
  distances of N rays on every primitive of the kind (``inf`` where no hit);
* ``intersect_pairs(prims, origins, directions, t_min, t_max)`` -> ``(M,)`` hit
  distances of M (primitive, ray) pairs, the rays' arrays given per pair;
* ``surface(prims, origins, directions, t)`` -> :class:`Surface` of N rays on
  the primitive each hit;
* ``select(which)``: the primitives at some local indices, as a kind of their own.

Global ids number the world's spheres first (in world order), then its triangles.
Sphere instances whose transform is a rotation times a uniform scale are round
and take the fast world-space path; the others are ellipsoids.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.shapes import ellipsoids, spheres
from raytracer.shapes.common import Surface
from raytracer.world import World

__all__ = ["Ellipsoids", "RoundSpheres", "Surface", "kinds_of"]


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

    def __post_init__(self) -> None:
        object.__setattr__(self, "band", spheres.band(self.center, self.radius))

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``."""
        c, r = self.center.T, self.radius[:, None]
        return c - r, c + r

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
        """The spheres at local indices ``which`` as a kind of their own."""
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
    # Tests run on chunks of this many (primitive, ray) elements: the object-space
    # ray's six rows and the quadric's terms fill the L2 cache at twice this
    # (measured: spheres-5 2-3% faster than at the round spheres' 32k).
    chunk_elements: ClassVar[int] = 1 << 14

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

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every ellipsoid."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        return ellipsoids.intersect(maps, origins, directions, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (ellipsoid, ray) pairs."""
        maps = self._maps(self.object_cm, prims)
        return ellipsoids.intersect(maps, origins, directions, t_min, t_max)

    def select(self, which: NDArray) -> Ellipsoids:
        """The ellipsoids at local indices ``which`` as a kind of their own."""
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
    residual = np.abs(gram - r2[:, None, None] * np.eye(3)).max(axis=(1, 2))
    eps = np.finfo(linear.dtype).eps
    return residual <= 8 * eps * r2, np.sqrt(r2)


def kinds_of(world: World) -> list:
    """The primitive kinds a world holds, empty kinds left out."""
    out = []
    s = world.spheres
    if s.count:
        is_round, radius = round_spheres(s.world_from_object[:, :, :3])
        ids = np.arange(s.count)
        if is_round.any():
            out.append(
                RoundSpheres(
                    ids=ids[is_round],
                    center=np.ascontiguousarray(s.world_from_object[is_round, :, 3].T),
                    radius=radius[is_round],
                    material=s.material[is_round],
                )
            )
        if not is_round.all():
            e = ~is_round
            out.append(
                Ellipsoids.of(ids[e], s.world_from_object[e], s.object_from_world[e], s.material[e])
            )
    if world.triangles.count:
        from raytracer.shapes.triangles import TriangleShapes

        out.append(TriangleShapes.from_world(world.triangles, first_id=s.count))
    return out

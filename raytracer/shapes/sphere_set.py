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
from numpy.typing import NDArray

from raytracer.core.errors import SceneError
from raytracer.scene import model, transforms
from raytracer.shapes import ellipsoids, spheres
from raytracer.shapes.affine import (
    AffineKernel,
    AffineKind,
    AffineSet,
    AffineShapes,
    Param,
    register,
)
from raytracer.shapes.base import Surface

__all__ = ["Ellipsoids", "RoundSpheres", "SphereSet", "round_spheres"]


class EllipsoidKernel(AffineKernel):
    """The unit sphere in object space; see :mod:`raytracer.shapes.ellipsoids`."""

    # Smaller chunks than the round spheres': the object-space ray's six rows and
    # the quadric's terms keep more temporaries alive per element.
    chunk_elements: ClassVar[int] = 1 << 14

    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances of rays on ellipsoids (:func:`.ellipsoids.intersect`)."""
        return ellipsoids.intersect_object(rays.o, rays.d, t_min, t_max)

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.ellipsoids.surface`)."""
        o, d = np.stack(rays.o), np.stack(rays.d)
        return ellipsoids.surface_object(world_from_object, rays.object_from_world, o, d, t)

    def bounds(self, world_from_object, columns):
        """Tight boxes ``(lo, hi)``, each ``(P, 3)``.

        Notes
        -----
        The image of the unit sphere under ``x -> L x + c`` has half extent
        ``|row_i(L)|`` along axis i: the support function of an ellipsoid.
        """
        centre = world_from_object[:, :, 3]
        half = np.sqrt(np.sum(world_from_object[:, :, :3] ** 2, axis=2))
        return centre - half, centre + half


class Ellipsoids(AffineShapes):
    """Unit spheres under general affine maps, for rays (:class:`EllipsoidKernel`)."""


ELLIPSOID = EllipsoidKernel()


@dataclass(frozen=True)
class SphereSet(AffineSet):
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

    kind: ClassVar[str] = "sphere"
    kernel: ClassVar[AffineKernel] = ELLIPSOID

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
                    ELLIPSOID,
                    ids[e],
                    self.world_from_object[e],
                    self.object_from_world[e],
                    self.material[e],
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


def _check(given) -> dict:
    radius = given.values["radius"]
    if radius == 0.0:
        raise SceneError("radius must not be zero", given.where("radius"))
    # A negative radius describes the same set of points.
    return {"radius": abs(radius)}


def _prepare(definition: model.Sphere) -> tuple[NDArray, dict]:
    return transforms.scale(*[definition.radius] * 3), {}


SPHERE = AffineKind(
    name="sphere",
    command="Sphere",
    noun="a sphere",
    definition=model.Sphere,
    params={"radius": Param("r", 1.0)},
    check=_check,
    set_type=SphereSet,
    prepare=_prepare,
    order=0,
)
KIND = register(SPHERE)

"""Where a ray can first meet a wall sphere: a cheap lower bound from a tangent plane.

The course builds its rooms from spheres of radius 1e5 (its refraction and
area-light scenes among them), and every ray of such a room is tested
against each of them. A sphere lies wholly on one side of each of its tangent
planes, so a ray cannot meet it before it crosses that plane: with the plane
facing the eye, the crossing is one dot product per (ray, wall), a matrix
product for all of them, against about forty array passes for the sphere test
itself. For a wall that bound is tight (the sphere departs from the plane by
``d^2 / 2r`` at a distance ``d`` from the tangent point: 0.05 at ``d = 100``,
the far end of a room), so a ray is tested against the one wall it reaches first
and, but near corners, no other; and a shadow ray, whose segment ends at the
room's surfaces, is tested against almost none.

The bound is conservative by a margin far wider than the sphere test's rounding
error, so a wall it rules out is one the test would have missed anyway: the
image stays the same as testing every wall (``tests/accel/test_cull.py``).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.bvh import big_primitives
from raytracer.accel.dense import Dense, any_hit, chunks
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.shapes.base import Shape

# The margin, in units of the scene's coordinate size times machine epsilon:
# 4096 ulps, where the sphere test decides a grazing ray to within a few.
MARGIN_ULPS = 4096.0
# A round sphere is a wall when its radius is this many times the size of the
# rest of the scene: its tangent plane then departs from it by at most 1/32 of
# that size within the scene.
WALL_RATIO = 16.0


@dataclass(frozen=True)
class TangentPlanes:
    """For K spheres, a plane each with the sphere wholly on its far side.

    Attributes
    ----------
    normal : (K, 3) float
        Unit normals, pointing away from the sphere (towards the eye).
    offset : (K,) float
        The sphere lies in ``normal . x <= offset``.
    scale : float
        The largest coordinate size of the spheres' points, for the margin.
    """

    normal: NDArray
    offset: NDArray
    scale: float

    @classmethod
    def facing(cls, center: NDArray, radius: NDArray, eye: NDArray) -> TangentPlanes:
        """The tangent planes of spheres that face a point (the eye).

        Parameters
        ----------
        center : (3, K) float
        radius : (K,) float
        eye : (3,) float
            Rays start near here; a sphere's plane is the one at its point
            nearest the eye (any unit normal, for an eye at its centre).

        Returns
        -------
        TangentPlanes
        """
        dtype = center.dtype
        toward = eye.astype(dtype)[:, None] - center
        length = np.sqrt(np.sum(toward * toward, axis=0))
        normal = np.where(length > 0, toward / np.where(length > 0, length, 1), [[0], [0], [1]])
        normal = np.ascontiguousarray(normal.T.astype(dtype))
        eps = np.finfo(dtype).eps
        # |normal| is 1 to a few ulps: the far side holds the sphere with r (1 + 4 eps).
        offset = np.einsum("ki,ik->k", normal, center) + radius * (1 + 4 * eps)
        scale = float(np.max(np.abs(center).max(axis=0) + radius, initial=0.0))
        return cls(normal=normal, offset=offset.astype(dtype), scale=scale)

    def entry(self, origins: NDArray, directions: NDArray) -> NDArray:
        """A lower bound on the distance at which each ray can first meet each sphere.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
            Unit directions.

        Returns
        -------
        (K, N) float
            ``-inf`` where a ray starts on the sphere's side of its plane (or within
            the margin of it): no bound. ``inf`` where it starts outside and never
            comes nearer the plane: it cannot meet the sphere at all.

        Notes
        -----
        The plane is moved out by a margin ``m`` of ``MARGIN_ULPS`` ulps of the
        largest coordinate in play. A ray at ``s = n.o - offset - m > 0`` from the
        moved plane, approaching it at ``a = -n.d``, crosses it at ``s / a``.
        ``a`` is rounded up by its own error bound (a few ulps, as ``|n| = |d| = 1``),
        so that a nearly parallel ray is never given a later crossing than its
        exact one, and the quotient is rounded down.
        """
        dtype = directions.dtype
        eps = np.finfo(dtype).eps
        reach = max(self.scale, float(np.abs(origins).max(initial=0.0)))
        margin = dtype.type(MARGIN_ULPS * eps * reach)
        s = self.normal @ origins - (self.offset + margin)[:, None]
        a = self.normal @ directions
        np.negative(a, out=a)
        a += 8 * eps
        s = np.broadcast_to(s, a.shape)
        outside = s > 0
        enter = np.full(a.shape, np.inf, dtype=dtype)
        np.divide(s, a, out=enter, where=outside & (a > 0))
        enter *= 1 - 4 * eps
        enter[~outside] = -np.inf
        return enter


@dataclass(frozen=True)
class Walls:
    """A densely tested shape of exact spheres, some of them walls.

    Nearest hits test every sphere (the walls' planes would cost as much as the
    test they save); shadow rays test the ``rest`` densely and each wall only
    where their segments reach its tangent plane: for shadow rays within a room,
    hardly any.

    Attributes
    ----------
    shape : Shape
        All the spheres.
    walls : Shape
        The walls among them.
    planes : TangentPlanes
        The walls' tangent planes facing the eye.
    rest : Shape or None
        The other spheres (None if every one is a wall).
    """

    shape: Shape
    walls: Shape
    planes: TangentPlanes
    rest: Shape | None
    # Light buffers for area lights' shadow rays on the rest (see dense.any_hit).
    buffers: OrderedDict = field(default_factory=OrderedDict, compare=False)
    tree = False

    @classmethod
    def split(cls, shape: Shape, walls: NDArray, eye: NDArray) -> Walls | None:
        """``shape`` with its primitives of global ids ``walls`` marked; None if it has none."""
        which = np.isin(shape.ids, walls)
        if not shape.exact_spheres or not which.any():
            return None
        wall = shape.select(np.flatnonzero(which))
        rest = shape.select(np.flatnonzero(~which)) if not which.all() else None
        return cls(shape, wall, TangentPlanes.facing(*wall.bounding_spheres(), eye), rest)

    def closest(self, rays: Rays, best) -> None:
        """Merge each ray's nearest hit on any of the spheres into ``best``."""
        Dense(self.shape).closest(rays, best)

    def any_hit(self, rays: ShadowBatch) -> NDArray:
        """``(N,) bool``: whether each ray's segment meets any of the spheres."""
        blocked = self._walls_between(rays)
        if self.rest is not None:
            blocked |= any_hit(self.rest, rays, self.buffers)
        return blocked

    def _walls_between(self, rays: ShadowBatch) -> NDArray:
        """Which rays' segments meet a wall sphere (other than their ``exclude`` id).

        Only the (ray, wall) pairs whose segment reaches the wall's tangent plane
        are tested: the bounds are worked out chunk by chunk, and the few pairs
        they leave are then tested together (one kernel call for them all, not
        one per chunk and wall, which for small sets costs more in NumPy's
        per-call overhead than in arithmetic).
        """
        walls = self.walls
        t_min, t_max = rays.segments()
        wall_of, ray_of = [], []
        for part in chunks(rays.size, len(walls.ids), walls):
            o, d = rays.origins_of(part), rays.direction[:, part]
            may = self.planes.entry(o, d) < t_max[part]
            if rays.exclude is not None:
                may &= walls.ids[:, None] != rays.exclude[part]
            wall, ray = np.nonzero(may)
            wall_of.append(wall)
            ray_of.append(ray + part.start)
        wall, ray = np.concatenate(wall_of), np.concatenate(ray_of)
        blocked = np.zeros(rays.size, dtype=bool)
        for tests in chunks(len(ray), 1, walls):
            w, r = wall[tests], ray[tests]
            t = walls.intersect_pairs(
                w, rays.origins_of(r), rays.direction.take(r, axis=1), t_min[r], t_max[r]
            )
            blocked[r[np.isfinite(t)]] = True
        return blocked


def wall_spheres(shapes: list[Shape], points: NDArray, most: int) -> NDArray:
    """Global ids of the exact spheres that are walls.

    Candidates are the (at most ``most``) primitives whose box is big next to the
    box of everything (:func:`raytracer.accel.bvh.big_primitives`, over all shapes at
    once); the rest of the scene is the box of ``points`` and every other
    primitive; a candidate exact sphere whose radius is ``WALL_RATIO`` times that
    box's largest side is a wall.

    Parameters
    ----------
    shapes : list of Shape
        Every shape of the world.
    points : (K, 3) float
        Points the rest of the scene must hold as well (the eye, point lights).
    most : int
        The most candidates there may be (else there are none).

    Returns
    -------
    (W,) intp
    """
    if not shapes:  # nothing to draw
        return np.zeros(0, dtype=np.intp)
    boxes = [shape.bounds() for shape in shapes]
    lo = np.concatenate([box[0] for box in boxes])
    hi = np.concatenate([box[1] for box in boxes])
    ids = np.concatenate([shape.ids for shape in shapes])
    big = ids[big_primitives(lo, hi, most)]
    rest = ~np.isin(ids, big)
    rest_lo = np.concatenate([lo[rest], points]).min(axis=0)
    rest_hi = np.concatenate([hi[rest], points]).max(axis=0)
    size = float((rest_hi - rest_lo).max())
    walls = []
    for shape in shapes:
        if shape.exact_spheres:
            _, radius = shape.bounding_spheres()
            walls.append(shape.ids[np.isin(shape.ids, big) & (radius > WALL_RATIO * size)])
    return np.concatenate(walls) if walls else np.zeros(0, dtype=np.intp)

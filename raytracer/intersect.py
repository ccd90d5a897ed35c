"""Rays against the whole world: nearest hits, occlusion, and the public ray cast.

:class:`Geometry` holds every primitive kind of a world with its acceleration
structure (a BVH when a kind has many primitives, plain groups otherwise) and
answers the two queries a Whitted tracer needs, pbrt's ``Intersect`` and
``IntersectP``:

* :meth:`Geometry.closest`: for each ray, the nearest hit in ``(t_min, t_max)``;
* :meth:`Geometry.occluded`: for each ray, whether anything lies in ``(t_min, t_max)``.

Primitive ids are global: spheres first, then triangles. Ties between equal
distances go to the lowest id, whichever structure found them, so the BVH and
brute force give the same image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from raytracer import accel, vecmath
from raytracer.shapes import Surface, kinds_of
from raytracer.world import World

NO_HIT = -1

# Brute force below this many primitives of a kind: a BVH only pays once a ray would
# otherwise test more primitives than the few box tests that replace them.
BVH_THRESHOLD = 16
# At most this many (primitive x ray) elements per dense pass: the temporaries of
# one pass then stay in cache (16k-64k per array ran fastest here, DESIGN.md).
CHUNK_ELEMENTS = 1 << 16


@dataclass(frozen=True)
class Hits:
    """Nearest hits of a batch of rays.

    Attributes
    ----------
    t : (N,) float
        Distance along each ray (in units of its direction's length); ``inf``
        where nothing was hit.
    prim : (N,) intp
        Global primitive id; ``NO_HIT`` (-1) where nothing was hit.
    """

    t: NDArray
    prim: NDArray


@dataclass
class _Part:
    """One primitive kind with its structure and the offset of its global ids."""

    kind: object
    offset: int
    bvh: accel.BVH | None
    groups: list  # brute force: consecutive id ranges, as index arrays


class Geometry:
    """Every primitive of a world, ready for ray queries.

    Parameters
    ----------
    world : World
        The scene's arrays; the geometry keeps their dtype.
    accelerate : bool or None
        Build a BVH for primitive kinds with more than ``BVH_THRESHOLD``
        primitives (None, the default), for every kind (True) or for none (False,
        brute force: the reference the BVH is tested against).
    """

    def __init__(self, world: World, *, accelerate: bool | None = None) -> None:
        self.dtype = world.dtype
        self.parts: list[_Part] = []
        materials = []
        offset = 0
        for kind in kinds_of(world):
            use_bvh = kind.count > BVH_THRESHOLD if accelerate is None else accelerate
            if use_bvh:
                lo, hi = kind.bounds()
                part = _Part(kind, offset, accel.build(lo, hi), [])
            else:
                step = accel.LEAF_SIZE * 2
                part = _Part(
                    kind,
                    offset,
                    None,
                    [np.arange(s, min(s + step, kind.count)) for s in range(0, kind.count, step)],
                )
            self.parts.append(part)
            materials.append(kind.material)
            offset += kind.count
        self.count = offset
        self.material = np.concatenate(materials) if materials else np.zeros(0, dtype=np.intp)

    # ----------------------------------------------------------------------------------

    def closest(
        self,
        origins: NDArray,
        directions: NDArray,
        t_min: NDArray | float = 0.0,
        t_max: NDArray | float = np.inf,
    ) -> Hits:
        """Nearest hit of every ray in ``(t_min, t_max)``.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
        t_min, t_max : (N,) float or float

        Returns
        -------
        Hits
        """
        n = directions.shape[1]
        best_t = np.full(n, np.inf, dtype=self.dtype)
        best_prim = np.full(n, NO_HIT, dtype=np.intp)
        t_min, t_max = self._segments(t_min, t_max, n)
        reach = t_max.copy()  # min(t_max, nearest hit so far): farther boxes are skipped
        for part, prims, rays in self._work(origins, directions, t_min, t_max, reach):
            for chunk in _chunks(rays, len(prims)):
                t = part.kind.intersect(
                    prims,
                    _take(origins, chunk),
                    directions[:, chunk],
                    t_min[chunk],
                    t_max[chunk],
                )
                # The nearest within the group; argmin takes the first, lowest id.
                j = np.argmin(t, axis=0)
                t_group = np.take_along_axis(t, j[None], axis=0)[0]
                prim_group = prims[j] + part.offset
                old_t, old_prim = best_t[chunk], best_prim[chunk]
                better = (t_group < old_t) | ((t_group == old_t) & (prim_group < old_prim))
                best_t[chunk] = np.where(better, t_group, old_t)
                best_prim[chunk] = np.where(better, prim_group, old_prim)
                reach[chunk] = np.minimum(reach[chunk], t_group)
        return Hits(best_t, best_prim)

    def occluded(
        self,
        origins: NDArray,
        directions: NDArray,
        t_min: NDArray | float = 0.0,
        t_max: NDArray | float = np.inf,
    ) -> NDArray:
        """Whether each ray's segment ``(t_min, t_max)`` meets any primitive.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
        t_min, t_max : (N,) float or float

        Returns
        -------
        (N,) bool
        """
        n = directions.shape[1]
        blocked = np.zeros(n, dtype=bool)
        t_min, t_max = self._segments(t_min, t_max, n)
        # A blocked ray needs no further tests: its t_max drops to -inf, which the
        # box tests reject.
        reach = t_max.copy()
        for part, prims, rays in self._work(origins, directions, t_min, reach, reach):
            rays = rays[~blocked[rays]]
            for chunk in _chunks(rays, len(prims)):
                t = part.kind.intersect(
                    prims,
                    _take(origins, chunk),
                    directions[:, chunk],
                    t_min[chunk],
                    t_max[chunk],
                )
                hit = np.isfinite(t).any(axis=0)
                blocked[chunk[hit]] = True
                reach[chunk[hit]] = -np.inf
        return blocked

    def surface(self, origins: NDArray, directions: NDArray, hits: Hits) -> Surface:
        """Points, outward normals and error bands of rays that hit something.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
        hits : Hits
            Every ray must have hit (``prim >= 0``).

        Returns
        -------
        Surface
        """
        n = directions.shape[1]
        point = np.empty((3, n), dtype=self.dtype)
        normal = np.empty((3, n), dtype=self.dtype)
        band = np.empty(n, dtype=self.dtype)
        for part in self.parts:
            local = hits.prim - part.offset
            mine = np.flatnonzero((local >= 0) & (local < part.kind.count))
            if not mine.size:
                continue
            s = part.kind.surface(
                local[mine], _take(origins, mine), directions[:, mine], hits.t[mine]
            )
            point[:, mine], normal[:, mine], band[mine] = s.point, s.normal, s.band
        return Surface(point=point, normal=normal, band=band)

    # ----------------------------------------------------------------------------------

    def _segments(self, t_min, t_max, n):
        return (
            np.broadcast_to(np.asarray(t_min, dtype=self.dtype), (n,)),
            np.broadcast_to(np.asarray(t_max, dtype=self.dtype), (n,)).copy(),
        )

    def _work(self, origins, directions, t_min, t_max, reach):
        """Yield ``(part, prims, rays)``: rays that may hit a group of primitives.

        ``reach`` is read at every step (the nearest hit so far, or -inf for a
        blocked shadow ray), so rays drop out of far boxes as hits are found.
        """
        everything = np.arange(directions.shape[1])
        inverse = None
        for part in self.parts:
            if part.bvh is None:
                for group in part.groups:
                    yield part, group, everything
                continue
            if inverse is None:
                inverse = accel.safe_inverse(directions)
            bvh = part.bvh
            found = accel.candidates(bvh, origins, inverse, t_min, t_max)
            for i, leaf in enumerate(found.leaves):
                rays = found.rays[found.offsets[i] : found.offsets[i + 1]]
                _, hit = accel.ray_slab(
                    bvh.lo[leaf],
                    bvh.hi[leaf],
                    _take(origins, rays),
                    inverse[:, rays],
                    t_min[rays],
                    reach[rays],
                )
                rays = rays[hit]
                if rays.size:
                    start = bvh.start[leaf]
                    yield part, bvh.order[start : start + bvh.count[leaf]], rays


def _take(origins: NDArray, rays: NDArray) -> NDArray:
    """The origins of some rays; a shared ``(3, 1)`` origin stays shared."""
    return origins if origins.shape[1] == 1 else origins[:, rays]


def _chunks(rays: NDArray, group_size: int):
    """Split ray indices so that (group x chunk) stays within ``CHUNK_ELEMENTS``."""
    step = max(1, CHUNK_ELEMENTS // max(group_size, 1))
    for s in range(0, len(rays), step):
        yield rays[s : s + step]


# --------------------------------------------------------------------------------------
# The public ray cast


@dataclass(frozen=True)
class RayHits:
    """What :func:`cast_rays` finds, one row per ray.

    Attributes
    ----------
    t : (N,) float
        Distance to the nearest hit along the unit direction; ``inf`` for a miss.
    prim : (N,) intp
        Global primitive id (spheres first, then triangles); -1 for a miss.
    point : (N, 3) float
        World-space hit point; NaN for a miss.
    normal : (N, 3) float
        Unit outward surface normal at the hit; NaN for a miss.
    """

    t: NDArray
    prim: NDArray
    point: NDArray
    normal: NDArray


def cast_rays(
    world: World | Geometry,
    origins: ArrayLike,
    directions: ArrayLike,
    *,
    t_max: ArrayLike = np.inf,
) -> RayHits:
    """Trace rays against a world and report their nearest hits.

    Parameters
    ----------
    world : World or Geometry
        What to trace against (a Geometry is reused; a World is prepared first).
    origins : (N, 3) or (3,) array_like
        Ray origins; one row is shared by every ray.
    directions : (N, 3) array_like
        Ray directions, normalised here; zero directions never hit.
    t_max : float or (N,) array_like
        Ignore hits farther than this.

    Returns
    -------
    RayHits

    Examples
    --------
    >>> from raytracer.scene import parse_scene
    >>> from raytracer.world import flatten
    >>> w = flatten(parse_scene('''
    ...     (Material m (color 1 1 1) (ml 1))
    ...     (Sphere s (radius 2) (material m))
    ...     (Camera c)
    ...     (G g (I c1 c) (I s1 s (T 0 0 -10)))
    ...     (Render g)'''))
    >>> hit = cast_rays(w, [0, 0, 0], [[0, 0, -1], [0, 1, 0]])
    >>> hit.t.tolist(), hit.prim.tolist(), hit.normal[0].tolist()
    ([8.0, inf], [0, -1], [0.0, 0.0, 1.0])
    """
    geometry = world if isinstance(world, Geometry) else Geometry(world)
    dtype = geometry.dtype
    d = np.atleast_2d(np.asarray(directions, dtype=dtype)).T
    o = np.atleast_2d(np.asarray(origins, dtype=dtype)).T
    if o.shape[0] != 3 or d.shape[0] != 3:
        raise ValueError("origins and directions must have 3 columns")
    if o.shape[1] not in (1, d.shape[1]):
        raise ValueError("origins must be one row or one row per direction")
    d, length = vecmath.safe_normalize(d)
    n = d.shape[1]
    t_max = np.where(length > 0, np.broadcast_to(np.asarray(t_max, dtype=dtype), (n,)), -np.inf)
    hits = geometry.closest(o, d, 0.0, t_max)

    point = np.full((n, 3), np.nan, dtype=dtype)
    normal = np.full((n, 3), np.nan, dtype=dtype)
    found = np.flatnonzero(hits.prim >= 0)
    if found.size:
        s = geometry.surface(_take(o, found), d[:, found], Hits(hits.t[found], hits.prim[found]))
        point[found], normal[found] = s.point.T, s.normal.T
    return RayHits(t=hits.t, prim=hits.prim, point=point, normal=normal)

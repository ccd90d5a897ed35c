"""Rays against the whole world: nearest hits, occlusion, and the public ray cast.

:class:`Geometry` holds every primitive kind of a world with its acceleration
structure (a BVH when a kind has many primitives, plain groups otherwise) and
answers the two queries a Whitted tracer needs, pbrt's ``Intersect`` and
``IntersectP``:

* :meth:`Geometry.closest`: for each ray, the nearest hit in ``(t_min, t_max)``;
* :meth:`Geometry.occluded`: for each ray, whether anything lies in ``(t_min, t_max)``.

Primitive ids are global: the world's spheres first, then its triangles. Ties
between equal distances go to the lowest id, whichever structure found them, so
the BVH and brute force give the same image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from raytracer import accel, vecmath
from raytracer.cull import TangentPlanes
from raytracer.lightbuffer import LightBuffer, ParallelBuffer
from raytracer.shapes import RoundSpheres, Surface, kinds_of
from raytracer.vecmath import columns
from raytracer.world import World

NO_HIT = -1

# Brute force up to this many primitives of a kind: every ray against every one
# in a dense (P, N) pass, which beats any tree until a ray would test more
# primitives than the few box tests that replace them.
BVH_THRESHOLD = 16
# Primitive tests run in chunks of about this many (primitive, ray) elements, so
# that the temporaries of a test stay in the L2 cache: measured here, 8k-50k
# elements per array ran twice as fast as 400k.
CHUNK_ELEMENTS = 1 << 15
# Rays from one point are sorted by direction for the BVH from this many on
# (fewer hardly fill a packet).
SORT_MIN = 64
# Light buffers kept per geometry (one per point light and tree, in a render).
MAX_BUFFERS = 32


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
    """One primitive kind with its BVH (None: brute force).

    A brute-force part of round spheres may hold walls (:mod:`raytracer.cull`):
    shadow rays then test ``rest`` (the others, None if none) densely and the
    ``walls`` only where their segments reach the walls' tangent ``planes``.
    """

    kind: object
    bvh: accel.BVH | None
    walls: object = None
    planes: TangentPlanes | None = None
    rest: object = None

    def with_walls(self, walls: NDArray, eye: NDArray) -> _Part:
        """The same part, with its round spheres of global ids ``walls`` marked as walls."""
        which = np.isin(self.kind.ids, walls)
        if self.bvh is not None or not isinstance(self.kind, RoundSpheres) or not which.any():
            return self
        wall = self.kind.select(np.flatnonzero(which))
        rest = self.kind.select(np.flatnonzero(~which)) if not which.all() else None
        planes = TangentPlanes.facing(wall.center, wall.radius, eye)
        return _Part(self.kind, None, wall, planes, rest)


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
        self.count = world.spheres.count + world.triangles.count
        self.material = np.concatenate([world.spheres.material, world.triangles.material])
        # Which part holds global id i, and at which local index.
        self.part_of = np.zeros(self.count, dtype=np.intp)
        self.local_of = np.zeros(self.count, dtype=np.intp)
        parts = []
        kinds = kinds_of(world)
        for kind in kinds:
            size = len(kind.ids)
            if not (size > BVH_THRESHOLD if accelerate is None else accelerate):
                parts.append(_Part(kind, None))
                continue
            big = _big_primitives(*kind.bounds()) if accelerate is None else np.zeros(0, int)
            if big.size:
                parts.append(_Part(kind.select(big), None))
                kind = kind.select(np.setdiff1d(np.arange(size), big))
            parts.append(_Part(kind, accel.build(*kind.bounds())))
        if accelerate is None:
            walls = _wall_spheres(world, kinds)
            parts = [part.with_walls(walls, world.camera.eye) for part in parts]
        # Brute-force parts first: their hits then bound the tree traversals.
        self.parts = sorted(parts, key=lambda part: part.bvh is not None)
        self._buffers: dict[tuple, LightBuffer | None] = {}
        for number, part in enumerate(self.parts):
            self.part_of[part.kind.ids] = number
            self.local_of[part.kind.ids] = np.arange(len(part.kind.ids))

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
            Unit directions.
        t_min, t_max : (N,) float or float

        Returns
        -------
        Hits

        Notes
        -----
        A BVH yields, per ray, the leaves whose boxes it meets. They are tested in
        two rounds: first each ray's nearest-entered leaf, then only the leaves the
        ray enters before the nearest hit found so far (front to back, without a
        per-ray loop).
        """
        n = directions.shape[1]
        t_min, t_max = self._segments(t_min, t_max, n)
        best = _Nearest(n, self.dtype)
        inverse = None
        for part in self.parts:
            if part.bvh is None:
                for rays in _chunks(n, len(part.kind.ids), part.kind):
                    t = part.kind.intersect_all(
                        _take(origins, rays), columns(directions, rays), t_min[rays], t_max[rays]
                    )
                    t_near, j = _first_minimum(t)
                    best.merge(rays, t_near, part.kind.ids[j])
                continue
            if inverse is None:
                inverse = accel.safe_inverse(directions)
            pairs = accel.traverse(part.bvh, origins, inverse, t_min, np.minimum(t_max, best.t))
            # Round one: each ray's nearest-entered leaf (or leaves, on a tie).
            nearest_enter = np.full(n, np.inf, dtype=self.dtype)
            np.minimum.at(nearest_enter, pairs.ray, pairs.enter)
            first = pairs.enter == nearest_enter[pairs.ray]
            self._nearest_in_leaves(
                part, pairs.ray[first], pairs.leaf[first], origins, directions, t_min, t_max, best
            )
            # Round two: the other leaves, where entered before the nearest hit so far.
            later = np.flatnonzero(~first)
            later = later[pairs.enter[later] <= best.t[pairs.ray[later]]]
            self._nearest_in_leaves(
                part, pairs.ray[later], pairs.leaf[later], origins, directions, t_min, t_max, best
            )
        return Hits(best.t, best.prim)

    def occluded(
        self,
        origins: NDArray,
        directions: NDArray,
        t_min: NDArray | float = 0.0,
        t_max: NDArray | float = np.inf,
        *,
        exclude: NDArray | None = None,
    ) -> NDArray:
        """Whether each ray's segment ``(t_min, t_max)`` meets any primitive.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
            Unit directions.
        t_min, t_max : (N,) float or float
        exclude : (N,) intp or None
            A global primitive id each ray ignores (-1 for none).

        Returns
        -------
        (N,) bool
        """
        n = directions.shape[1]
        t_min, t_max = self._segments(t_min, t_max, n)
        # One direction for every ray (a directional light's shadow rays, given
        # as a broadcast column) is seen here, before compaction copies it.
        along = directions[:, 0] if n and directions.strides[1] == 0 else None
        blocked = np.zeros(n, dtype=bool)
        for number, part in enumerate(self.parts):
            # Rays already blocked by an earlier kind need no further tests.
            live = np.flatnonzero(~blocked)
            if not live.size:
                break
            o, d = _take(origins, live), columns(directions, live)
            lo, hi = t_min[live], t_max[live]
            skip = None if exclude is None else exclude[live]
            if part.bvh is None:
                if part.walls is not None:
                    blocked[live[self._walls_between(part, o, d, lo, hi, skip)]] = True
                dense = part.kind if part.walls is None else part.rest
                if dense is not None:
                    for rays in _chunks(len(live), len(dense.ids), dense):
                        t = dense.intersect_all(
                            _take(o, rays), columns(d, rays), lo[rays], hi[rays]
                        )
                        hit = np.isfinite(t)
                        if skip is not None:
                            hit &= dense.ids[:, None] != skip[rays]
                        blocked[live[rays][hit.any(axis=0)]] = True
                continue
            # Rays from one point (shadow rays cast from a point light) or along
            # one direction (from a directional light) look up their primitives
            # in a light buffer, where there is one.
            shared = origins.shape[1] == 1
            buffer = self._shadow_buffer(
                number, origin=origins if shared else None, along=None if shared else along
            )
            if buffer is not None:
                all_rays, all_prims, rest = buffer.candidates(o, d, lo, hi)
                if rest.size:  # rays in long cells: through the tree
                    more_rays, more_prims = _traverse(part.bvh, o, d, lo, hi, rest)
                    all_rays = np.concatenate([all_rays, more_rays])
                    all_prims = np.concatenate([all_prims, more_prims])
            else:
                all_rays, all_prims = _traverse(part.bvh, o, d, lo, hi, np.arange(len(live)))
            if skip is not None:
                wanted = part.kind.ids[all_prims] != skip[all_rays]
                all_rays, all_prims = all_rays[wanted], all_prims[wanted]
            for tests in _chunks(len(all_rays), 1, part.kind):
                ray, prim = all_rays[tests], all_prims[tests]
                t = part.kind.intersect_pairs(
                    prim, _take(o, ray), columns(d, ray), lo[ray], hi[ray]
                )
                blocked[live[ray[np.isfinite(t)]]] = True
        return blocked

    def _shadow_buffer(
        self, number: int, *, origin: NDArray | None = None, along: NDArray | None = None
    ) -> LightBuffer | ParallelBuffer | None:
        """The light buffer of part ``number`` for a batch of shadow rays (cached), if any.

        For rays from a ``(3, 1)`` ``origin`` or along a ``(3,)`` direction
        ``along``. Only parts with a tree get one, and only where it pays
        (:mod:`raytracer.lightbuffer`); None otherwise.
        """
        part = self.parts[number]
        if part.bvh is None or (origin is None and along is None):
            return None
        point = origin is not None
        key = (number, point, (origin if point else along).tobytes())
        if key not in self._buffers:
            if len(self._buffers) >= MAX_BUFFERS:
                self._buffers.clear()
            spheres = _bounding_spheres(part.kind)
            self._buffers[key] = (
                LightBuffer.build(origin[:, 0], *spheres)
                if point
                else ParallelBuffer.build(along, *spheres)
            )
        return self._buffers[key]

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
            With ``geometric`` always filled in (equal to ``normal`` where the
            primitive shades with its geometric normal).
        """
        n = directions.shape[1]
        point = np.empty((3, n), dtype=self.dtype)
        normal = np.empty((3, n), dtype=self.dtype)
        geometric = np.empty((3, n), dtype=self.dtype)
        band = np.empty(n, dtype=self.dtype)
        part_of = self.part_of[hits.prim]
        for number, part in enumerate(self.parts):
            mine = np.flatnonzero(part_of == number)
            if not mine.size:
                continue
            s = part.kind.surface(
                self.local_of[hits.prim[mine]],
                _take(origins, mine),
                columns(directions, mine),
                hits.t[mine],
            )
            g = s.normal if s.geometric is None else s.geometric
            if mine.size == n:  # one kind of primitive hit: no scatter needed
                return Surface(point=s.point, normal=s.normal, band=s.band, geometric=g)
            vecmath.put_columns(point, mine, s.point)
            vecmath.put_columns(normal, mine, s.normal)
            vecmath.put_columns(geometric, mine, g)
            band[mine] = s.band
        return Surface(point=point, normal=normal, band=band, geometric=geometric)

    # ----------------------------------------------------------------------------------

    def _segments(self, t_min, t_max, n):
        return (
            np.broadcast_to(np.asarray(t_min, dtype=self.dtype), (n,)),
            np.broadcast_to(np.asarray(t_max, dtype=self.dtype), (n,)),
        )

    @staticmethod
    def _walls_between(part, origins, directions, t_min, t_max, skip) -> NDArray:
        """Which rays' segments meet a wall sphere (other than their ``skip`` id).

        Only the (ray, wall) pairs whose segment reaches the wall's tangent plane
        are tested: for shadow rays within a room, hardly any.
        """
        kind = part.walls
        n = directions.shape[1]
        blocked = np.zeros(n, dtype=bool)
        for rays in _chunks(n, len(kind.ids), kind):
            o, d = _take(origins, rays), columns(directions, rays)
            may = part.planes.entry(o, d) < t_max[rays]
            if skip is not None:
                may &= kind.ids[:, None] != skip[rays]
            for wall in np.flatnonzero(may.any(axis=1)):
                which = np.flatnonzero(may[wall] & ~blocked[rays])
                t = kind.intersect_pairs(
                    np.full(which.size, wall),
                    _take(o, which),
                    d[:, which],
                    t_min[rays][which],
                    t_max[rays][which],
                )
                blocked[rays.start + which[np.isfinite(t)]] = True
        return np.flatnonzero(blocked)

    @staticmethod
    def _nearest_in_leaves(part, ray, leaf, origins, directions, t_min, t_max, best) -> None:
        """Test (ray, leaf) pairs and keep each ray's nearest hit among them."""
        if not ray.size:
            return
        ray, prim = _expand(part.bvh, ray, leaf)
        t = np.empty(len(ray), dtype=best.t.dtype)
        for tests in _chunks(len(ray), 1, part.kind):
            r = ray[tests]
            t[tests] = part.kind.intersect_pairs(
                prim[tests], _take(origins, r), columns(directions, r), t_min[r], t_max[r]
            )
        # Scatter each ray's nearest distance, then its lowest id at that distance.
        n = len(best.t)
        t_near = np.full(n, np.inf, dtype=t.dtype)
        np.minimum.at(t_near, ray, t)
        at_nearest = np.isfinite(t) & (t == t_near[ray])
        id_near = np.full(n, np.iinfo(np.intp).max, dtype=np.intp)
        np.minimum.at(id_near, ray[at_nearest], part.kind.ids[prim[at_nearest]])
        found = np.flatnonzero(np.isfinite(t_near))
        best.merge(found, t_near[found], id_near[found])


class _Nearest:
    """The nearest hit found so far for each ray of a batch."""

    def __init__(self, n: int, dtype) -> None:
        self.t = np.full(n, np.inf, dtype=dtype)
        self.prim = np.full(n, NO_HIT, dtype=np.intp)

    def merge(self, rays: NDArray, t: NDArray, prim: NDArray) -> None:
        """Take the candidates that are nearer, or as near with a lower id."""
        old_t, old_prim = self.t[rays], self.prim[rays]
        better = (t < old_t) | ((t == old_t) & (prim < old_prim) & np.isfinite(t))
        self.t[rays] = np.where(better, t, old_t)
        self.prim[rays] = np.where(better, prim, old_prim)


# A round sphere is a wall when its radius is this many times the size of the
# rest of the scene: its tangent plane then departs from it by at most 1/32 of
# that size within the scene.
WALL_RATIO = 16.0


def _wall_spheres(world: World, kinds: list) -> NDArray:
    """Global ids of the round spheres that are walls (see :mod:`raytracer.cull`).

    Candidates are the primitives whose box is big next to the box of everything
    (:func:`_big_primitives`, over all kinds at once); the rest of the scene is
    the box of the eye, the point lights and every other primitive; a round
    candidate whose radius is ``WALL_RATIO`` times that box's largest side is a wall.
    """
    if not kinds:  # nothing to draw
        return np.zeros(0, dtype=np.intp)
    boxes = [kind.bounds() for kind in kinds]
    lo = np.concatenate([box[0] for box in boxes])
    hi = np.concatenate([box[1] for box in boxes])
    ids = np.concatenate([kind.ids for kind in kinds])
    big = _big_primitives(lo, hi)
    rest = np.setdiff1d(np.arange(len(ids)), big)
    points = np.concatenate([world.camera.eye[None], world.lights.point_position])
    rest_lo = np.concatenate([lo[rest], points]).min(axis=0)
    rest_hi = np.concatenate([hi[rest], points]).max(axis=0)
    size = float((rest_hi - rest_lo).max())
    walls = []
    for kind in kinds:
        if isinstance(kind, RoundSpheres):
            candidate = np.isin(kind.ids, ids[big])
            walls.append(kind.ids[candidate & (kind.radius > WALL_RATIO * size)])
    return np.concatenate(walls) if walls else np.zeros(0, dtype=np.intp)


def _first_minimum(t: NDArray) -> tuple[NDArray, NDArray]:
    """Each column's smallest value and the first row that has it: ``(K, N) -> (N,), (N,)``.

    What ``argmin`` along the first axis gives (the first of equal values: the
    lowest id), row by row: for the few rows of a dense test, a quarter of
    ``argmin``'s time on a (K, N) array here, where it walks each column with a
    stride.

    Examples
    --------
    >>> t, j = _first_minimum(np.array([[3.0, 1.0, 2.0], [1.0, 1.0, np.inf]]))
    >>> t.tolist(), j.tolist()
    ([1.0, 1.0, 2.0], [1, 0, 0])
    """
    nearest = t[0].copy()
    row = np.zeros(t.shape[1], dtype=np.intp)
    for k in range(1, len(t)):
        nearer = t[k] < nearest
        np.copyto(nearest, t[k], where=nearer)
        row[nearer] = k
    return nearest, row


def _big_primitives(lo: NDArray, hi: NDArray) -> NDArray:
    """Primitives so large that most rays would test them anyway, at most BVH_THRESHOLD.

    Those whose box has more than 1/16 of the surface area of the box of all of
    them: the course's radius-1e5 wall spheres, or a huge floor sphere. In a tree
    they sit near the root, every ray visits them, and their boxes tell nothing;
    tested densely beside the tree they cost no box tests, and their hits bound
    the traversal of everything else.
    """
    area = accel.box_area(lo, hi)
    total = accel.box_area(lo.min(axis=0), hi.max(axis=0))
    big = np.flatnonzero(area > total / 16)
    return big if len(big) <= BVH_THRESHOLD else np.zeros(0, dtype=np.intp)


def _bounding_spheres(kind) -> tuple[NDArray, NDArray]:
    """``(3, P)`` centres and ``(P,)`` radii of spheres around a kind's primitives.

    Round spheres are their own; the others get the spheres round their boxes.
    """
    if isinstance(kind, RoundSpheres):
        return kind.center, kind.radius
    lo, hi = kind.bounds()
    return (0.5 * (lo + hi)).T, 0.5 * np.linalg.norm(hi - lo, axis=1)


def _traverse(bvh, origins, directions, t_min, t_max, rays) -> tuple[NDArray, NDArray]:
    """The (ray, primitive) tests that some rays of a batch need in a tree, for ``occluded``.

    Rays from one point (shadow rays cast from a point light) are sorted by
    direction first: neighbours in the batch then form narrow packets that the
    tree traverses together, whatever order the hits they go to came in.
    """
    if origins.shape[1] == 1 and len(rays) >= SORT_MIN:
        rays = rays[accel.direction_order(columns(directions, rays))]
    d = columns(directions, rays)
    o = _take(origins, rays)
    pairs = accel.traverse(bvh, o, accel.safe_inverse(d), t_min[rays], t_max[rays])
    return _expand(bvh, rays[pairs.ray], pairs.leaf)


def _expand(bvh: accel.BVH, ray: NDArray, leaf: NDArray) -> tuple[NDArray, NDArray]:
    """(ray, leaf) pairs to (ray, primitive) tests, in the same order."""
    prims = bvh.leaf_prims[leaf]  # (P, W), padded with -1
    real = prims >= 0
    return np.broadcast_to(ray[:, None], prims.shape)[real], prims[real]


def _chunks(n: int, per_item: int = 1, kind=None):
    """Consecutive slices of ``range(n)`` of about ``CHUNK_ELEMENTS / per_item`` items.

    A primitive kind whose test keeps more temporaries alive asks for smaller
    chunks with a ``chunk_elements`` of its own.
    """
    elements = getattr(kind, "chunk_elements", CHUNK_ELEMENTS)
    step = max(1, elements // max(per_item, 1))
    if n <= step:
        yield slice(0, n)
        return
    for start in range(0, n, step):
        yield slice(start, min(start + step, n))


def _take(origins: NDArray, rays) -> NDArray:
    """The origins of some rays; a shared ``(3, 1)`` origin stays shared."""
    return origins if origins.shape[1] == 1 else columns(origins, rays)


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
        s = geometry.surface(
            _take(o, found), columns(d, found), Hits(hits.t[found], hits.prim[found])
        )
        point[found], normal[found] = s.point.T, s.normal.T
    return RayHits(t=hits.t, prim=hits.prim, point=point, normal=normal)

"""Every primitive of a world behind the two queries a Whitted tracer asks.

pbrt's ``Intersect`` and ``IntersectP``:

* :meth:`Aggregate.intersect_closest`: each ray's nearest hit in ``(t_min, t_max)``;
* :meth:`Aggregate.intersect_any`: whether anything lies on each shadow ray's
  segment;
* :meth:`Aggregate.transmittance`: how much of the light a shadow ray's segment
  lets through, where some surfaces are transparent (the product of their
  ``mt``, crossing by crossing; docs/contract.md section 7);

and :meth:`Aggregate.surface`, the hit record of the rays that hit.

The aggregate is thin: it holds the world's shapes (:mod:`raytracer.shapes`),
each behind an accelerator that answers both queries for it, and merges their
answers. The accelerators, each in its own module and each conservative (the
same primitive tests decide every hit as with brute force, which the tests
check):

* :class:`~raytracer.accel.dense.Dense`: brute force, for shapes of a few primitives
  and for huge ones that every ray reaches anyway;
* :class:`~raytracer.accel.tree.Tree`: a BVH, with light buffers for shadow rays;
* :class:`~raytracer.accel.cull.Walls`: dense spheres, some of them the course's
  radius-1e5 walls, culled for shadow rays by their tangent planes.

Ties between equal distances go to the lowest global id, whichever accelerator
found them, so every choice of accelerators gives the same image.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from numpy.typing import NDArray

from raytracer.accel import bvh as accel
from raytracer.accel.cull import Walls, wall_spheres
from raytracer.accel.dense import Dense, Nearest
from raytracer.accel.tree import Tree
from raytracer.core import vecmath
from raytracer.core.hits import Hits, SurfaceHits
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.lights.penumbra import Blockers
from raytracer.shapes.base import Shape
from raytracer.world.model import World

# Transparent surfaces a shadow ray is followed through, at most (beyond that, what
# it lets through is taken as the product so far).
MAX_CROSSINGS = 256
# Brute force up to this many primitives of a shape: every ray against every one
# in a dense (P, N) pass, which beats any tree until a ray would test more
# primitives than the few box tests that replace them.
BVH_THRESHOLD = 16


class Aggregate:
    """Every primitive of a world, ready for ray queries.

    Parameters
    ----------
    world : World
        The scene's arrays; the aggregate keeps their dtype.
    accelerate : bool or None
        Build a BVH for shapes with more than ``BVH_THRESHOLD`` primitives (None,
        the default), for every shape (True) or for none (False, brute force: the
        reference the accelerators are tested against).
    only : (K,) intp or None
        Hold only the primitives of these global ids (None: all of them).
    """

    def __init__(
        self, world: World, *, accelerate: bool | None = None, only: NDArray | None = None
    ) -> None:
        self.dtype = world.dtype
        self.material = world.material_ids()
        self.count = len(self.material)
        self._world, self._accelerate = world, accelerate
        # Built on the first transmittance query: (opaque, transparent) aggregates.
        self._by_opacity: tuple[Aggregate | None, Aggregate | None] | None = None
        self._blockers: dict[bool, Blockers] = {}
        shapes = shapes_of(world)
        if only is not None:
            shapes = [
                shape.select(np.flatnonzero(np.isin(shape.ids, only)))
                for shape in shapes
                if np.isin(shape.ids, only).any()
            ]
        # Convex primitives (the built-in ones all are) let shadow rays skip the
        # primitive they leave from (SurfaceHits.alone); None: every one is.
        convex = np.ones(self.count, dtype=bool)
        for shape in shapes:
            convex[shape.ids] = shape.convex
        self.convex = None if convex.all() else convex
        parts: list = []
        for shape in shapes:
            size = len(shape.ids)
            if not (size > BVH_THRESHOLD if accelerate is None else accelerate):
                # accelerate=False is brute force through and through.
                parts.append(Dense(shape, None if accelerate is False else OrderedDict()))
                continue
            big = (
                accel.big_primitives(*shape.bounds(), BVH_THRESHOLD)
                if accelerate is None
                else np.zeros(0, int)
            )
            if big.size:
                parts.append(Dense(shape.select(big)))
                shape = shape.select(np.setdiff1d(np.arange(size), big))
            parts.append(Tree.build(shape))
        if accelerate is None:
            parts = _with_walls(parts, shapes, world)
        # Brute-force parts first: their hits then bound the tree traversals.
        self.parts = sorted(parts, key=lambda part: part.tree)
        # Which part holds global id i, and at which local index.
        self.part_of = np.zeros(self.count, dtype=np.intp)
        self.local_of = np.zeros(self.count, dtype=np.intp)
        for number, part in enumerate(self.parts):
            self.part_of[part.shape.ids] = number
            self.local_of[part.shape.ids] = np.arange(len(part.shape.ids))

    # ----------------------------------------------------------------------------------

    def intersect_closest(self, rays: Rays) -> Hits:
        """Nearest hit of every ray in its range ``(t_min, t_max)``.

        Parameters
        ----------
        rays : Rays
            Unit directions.

        Returns
        -------
        Hits
        """
        best = Nearest(rays.size, self.dtype)
        inverse = None
        for part in self.parts:
            if not part.tree:
                part.closest(rays, best)
                continue
            if inverse is None:
                inverse = accel.safe_inverse(rays.direction)
            part.closest(rays, best, inverse)
        return Hits(best.t, best.prim)

    def intersect_any(self, rays: ShadowBatch) -> NDArray:
        """Whether each shadow ray's segment ``(t_min, t_max)`` meets any primitive.

        Parameters
        ----------
        rays : ShadowBatch
            Unit directions; each ray ignores its ``exclude`` primitive.

        Returns
        -------
        (N,) bool
        """
        blocked = np.zeros(rays.size, dtype=bool)
        for part in self.parts:
            # Rays already blocked by an earlier part need no further tests.
            live = np.flatnonzero(~blocked)
            if not live.size:
                break
            blocked[live[part.any_hit(rays.take(live))]] = True
        return blocked

    def transmittance(self, rays: ShadowBatch, mt: NDArray, tint=None) -> NDArray:
        """How much light passes along each shadow ray's segment ``(t_min, t_max)``.

        Parameters
        ----------
        rays : ShadowBatch
            Unit directions; each ray ignores its ``exclude`` primitive.
        mt : (M,) float
            The transmission coefficient of each material: 0 is opaque.
        tint : callable or None
            Tinted glass (:func:`raytracer.integrator.tint.crossing_tint`): ``tint(at)``
            gives the ``(3, K)`` factor of each crossing in the hit record ``at``
            (``mt * C``), which replaces ``mt``; None: untinted.

        Returns
        -------
        (N,) float, or (3, N) float with ``tint``
            0 where an opaque primitive meets the segment, else the product of
            ``mt`` (with ``tint``: of ``mt * C``, per channel) over every crossing
            of a transparent surface on it (a glass sphere in the way counts
            twice), 1 where nothing is in the way.

        Notes
        -----
        The opaque primitives answer an any-hit query through their own
        accelerators, light buffers included; the transparent ones (usually a
        few) are crossed one after another by nearest-hit queries along the same
        ray, each starting past the previous crossing by twice its error band.
        Hits within that band are the same surface crossed once: the neighbour of
        a mesh triangle when the ray passes through their shared edge (each gives
        its own rounding of the same distance), or another surface through the
        same point (the rule of docs/contract.md section 3 for shadow rays). The
        far side of a sphere, its other root, is the next crossing found.
        """
        opaque, clear = self.by_opacity(mt)
        passed = np.ones(rays.size if tint is None else (3, rays.size))
        if opaque is not None:
            passed[..., opaque.intersect_any(rays)] = 0.0
        if clear is None:
            return passed
        live = np.flatnonzero(passed > 0 if tint is None else passed.any(axis=0))
        batch = rays.take(live)
        t_min, t_max = (np.array(v) for v in batch.segments())
        for _ in range(MAX_CROSSINGS):
            if not live.size:
                break
            rays_now = Rays(batch.origin, batch.direction, t_min, t_max)
            hits = clear.intersect_closest(rays_now)
            crossed = np.flatnonzero(hits.prim >= 0)
            if not crossed.size:
                break
            prim = hits.prim[crossed]
            counts = batch.exclude is None or batch.exclude[crossed] != prim
            at = clear.surface(rays_now.take(crossed), hits.take(crossed))
            if tint is None:
                passed[live[crossed]] *= np.where(counts, mt[self.material[prim]], 1.0)
            else:
                passed[:, live[crossed]] *= np.where(counts, tint(at), 1.0)
            # Go on past each crossing, with the rays that crossed something.
            band = at.band
            live, batch = live[crossed], batch.take(crossed)
            t_min, t_max = hits.t[crossed] + 2 * band, t_max[crossed]
        return passed

    def blockers(self, mt: NDArray | None = None) -> Blockers:
        """Every primitive as a sphere, for :func:`raytracer.lights.penumbra.classify` (cached).

        Parameters
        ----------
        mt : (K,) float or None
            Transparency of each material, where shadows pass through
            transparent surfaces (only opaque round spheres may then block a
            whole light); None where every surface is opaque.
        """
        key = mt is None
        if key not in self._blockers:
            center = np.zeros((3, self.count))
            radius = np.full(self.count, -np.inf)
            solid = np.zeros(self.count, dtype=bool)
            for part in self.parts:
                ids = part.shape.ids
                center[:, ids], radius[ids] = part.shape.bounding_spheres()
                solid[ids] = part.shape.exact_spheres
            if mt is not None:
                solid &= mt[self.material] == 0
            self._blockers[key] = Blockers(center, radius, solid)
        return self._blockers[key]

    def by_opacity(self, mt: NDArray) -> tuple[Aggregate | None, Aggregate | None]:
        """The opaque and the transparent primitives as aggregates of their own (None: none).

        Built on the first call and kept (the renderer calls it once before it
        starts worker processes, so that they inherit it).
        """
        if self._by_opacity is None:
            clear = mt[self.material] > 0
            ids = np.arange(self.count)

            def of(which: NDArray) -> Aggregate | None:
                if not which.any():
                    return None
                return Aggregate(self._world, accelerate=self._accelerate, only=ids[which])

            self._by_opacity = (of(~clear), of(clear))
        return self._by_opacity

    def surface(self, rays: Rays, hits: Hits) -> SurfaceHits:
        """The hit record of rays that hit something.

        Parameters
        ----------
        rays : Rays
        hits : Hits
            Of those rays; every one must have hit (``prim >= 0``).

        Returns
        -------
        SurfaceHits
            Normals turned to face the incoming rays (docs/contract.md: flipped where a ray
            arrives from inside); the geometric normal decides the side, and a
            smooth shading normal follows it.
        """
        n = rays.size
        point = np.empty((3, n), dtype=self.dtype)
        normal = np.empty((3, n), dtype=self.dtype)
        geometric = np.empty((3, n), dtype=self.dtype)
        band = np.empty(n, dtype=self.dtype)
        part_of = self.part_of[hits.prim]
        for number, part in enumerate(self.parts):
            mine = np.flatnonzero(part_of == number)
            if not mine.size:
                continue
            s = part.shape.surface(
                self.local_of[hits.prim[mine]],
                rays.origins_of(mine),
                vecmath.columns(rays.direction, mine),
                hits.t[mine],
            )
            g = s.normal if s.geometric is None else s.geometric
            if mine.size == n:  # one kind of primitive hit: no scatter needed
                point, normal, geometric, band = s.point, s.normal, g, s.band
                break
            vecmath.put_columns(point, mine, s.point)
            vecmath.put_columns(normal, mine, s.normal)
            vecmath.put_columns(geometric, mine, g)
            band[mine] = s.band
        outward = np.where(vecmath.dot(geometric, rays.direction) > 0, -1.0, 1.0).astype(
            normal.dtype
        )
        return SurfaceHits(
            t=hits.t,
            prim=hits.prim,
            material=self.material[hits.prim],
            point=point,
            normal=outward * normal,
            geometric=outward * geometric,
            outward=outward,
            band=band,
            view=rays.direction,
            convex=None if self.convex is None else self.convex[hits.prim],
        )


def shapes_of(world: World) -> list[Shape]:
    """Every shape of a world's kinds, with their global ids."""
    return [
        shape
        for first, shape_set in zip(world.first_ids(), world.shapes, strict=True)
        for shape in shape_set.shapes(first)
    ]


def _with_walls(parts: list, shapes: list, world: World) -> list:
    """The dense parts of exact spheres that hold walls, as :class:`~raytracer.accel.cull.Walls`."""
    points = np.concatenate([world.camera.eye[None], world.lights.positions()])
    walls = wall_spheres(shapes, points, BVH_THRESHOLD)
    out = []
    for part in parts:
        split = Walls.split(part.shape, walls, world.camera.eye) if not part.tree else None
        out.append(part if split is None else split)
    return out

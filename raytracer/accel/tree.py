"""A shape under a BVH: nearest hits in two rounds, shadow rays through light buffers.

The tree (:mod:`raytracer.accel.bvh`) yields, per ray, the leaves whose boxes it
meets; this module turns those into primitive tests:

* nearest hits are tested in two rounds: first each ray's nearest-entered leaf,
  then only the leaves the ray enters before the nearest hit found so far (front
  to back, without a per-ray loop);
* shadow rays of a light look up the primitives they may meet in that light's
  buffer (:mod:`raytracer.accel.lightbuffer`), built once per light and cached; rays
  in crowded cells, and shadow rays of no particular light, traverse the tree.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from raytracer.accel import bvh as accel
from raytracer.accel.dense import Nearest, chunks, pairs_blocked
from raytracer.accel.lightbuffer import MAX_BUFFERS, LightBuffer, ParallelBuffer, cached_buffer
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.core.vecmath import columns
from raytracer.shapes.base import Shape

# Rays from one point are sorted by direction for the BVH from this many on
# (fewer hardly fill a packet).
SORT_MIN = 64


@dataclass(frozen=True)
class Tree:
    """A shape with its BVH, and the light buffers built for it so far."""

    shape: Shape
    bvh: accel.BVH
    buffers: OrderedDict = field(default_factory=OrderedDict, compare=False)
    tree = True

    @classmethod
    def build(cls, shape: Shape) -> Tree:
        """The shape with a BVH over its boxes."""
        return cls(shape, accel.build(*shape.bounds()))

    # ----------------------------------------------------------------------------------
    # Nearest hits

    def closest(self, rays: Rays, best: Nearest, inverse: NDArray) -> None:
        """Merge each ray's nearest hit on the shape into ``best``.

        ``inverse`` is :func:`raytracer.accel.bvh.safe_inverse` of the directions,
        shared by every tree a batch traverses.
        """
        t_min, t_max = rays.segments()
        pairs = accel.traverse(self.bvh, rays.origin, inverse, t_min, np.minimum(t_max, best.t))
        # Round one: each ray's nearest-entered leaf (or leaves, on a tie).
        nearest_enter = np.full(rays.size, np.inf, dtype=best.t.dtype)
        np.minimum.at(nearest_enter, pairs.ray, pairs.enter)
        first = pairs.enter == nearest_enter[pairs.ray]
        self._nearest_in_leaves(pairs.ray[first], pairs.leaf[first], rays, best)
        # Round two: the other leaves, where entered before the nearest hit so far.
        later = np.flatnonzero(~first)
        later = later[pairs.enter[later] <= best.t[pairs.ray[later]]]
        self._nearest_in_leaves(pairs.ray[later], pairs.leaf[later], rays, best)

    def _nearest_in_leaves(self, ray: NDArray, leaf: NDArray, rays: Rays, best: Nearest) -> None:
        """Test (ray, leaf) pairs and keep each ray's nearest hit among them."""
        if not ray.size:
            return
        shape = self.shape
        t_min, t_max = rays.segments()
        ray, prim = expand(self.bvh, ray, leaf)
        t = np.empty(len(ray), dtype=best.t.dtype)
        for tests in chunks(len(ray), 1, shape):
            r = ray[tests]
            t[tests] = shape.intersect_pairs(
                prim[tests], rays.origins_of(r), columns(rays.direction, r), t_min[r], t_max[r]
            )
        # Scatter each ray's nearest distance, then its lowest id at that distance.
        n = len(best.t)
        t_near = np.full(n, np.inf, dtype=t.dtype)
        np.minimum.at(t_near, ray, t)
        at_nearest = np.isfinite(t) & (t == t_near[ray])
        id_near = np.full(n, np.iinfo(np.intp).max, dtype=np.intp)
        np.minimum.at(id_near, ray[at_nearest], shape.ids[prim[at_nearest]])
        found = np.flatnonzero(np.isfinite(t_near))
        best.merge(found, t_near[found], id_near[found])

    # ----------------------------------------------------------------------------------
    # Shadow rays

    def any_hit(self, rays: ShadowBatch) -> NDArray:
        """``(N,) bool``: whether each ray's segment meets a primitive of the shape."""
        t_min, t_max = rays.segments()
        buffer = self.buffer_for(rays)
        if buffer is not None:
            all_rays, all_prims, rest = buffer.candidates(rays.origin, rays.direction, t_min, t_max)
            if rest.size:  # rays in long cells: through the tree
                more_rays, more_prims = self.traverse(rays, rest)
                all_rays = np.concatenate([all_rays, more_rays])
                all_prims = np.concatenate([all_prims, more_prims])
        else:
            all_rays, all_prims = self.traverse(rays, np.arange(rays.size))
        return pairs_blocked(self.shape, rays, all_rays, all_prims)

    def buffer_for(self, rays: ShadowBatch) -> LightBuffer | ParallelBuffer | None:
        """The light buffer for the light a batch of shadow rays serves (cached), if any.

        Only where it pays (:mod:`raytracer.accel.lightbuffer`) is there one; None for
        rays of no particular light.
        """
        return cached_buffer(self.buffers, self.shape, rays, MAX_BUFFERS)

    def traverse(self, rays: ShadowBatch, which: NDArray) -> tuple[NDArray, NDArray]:
        """The (ray, primitive) tests that rays ``which`` of a batch need in the tree.

        Rays from one point (shadow rays cast from a point light) are sorted by
        direction first: neighbours in the batch then form narrow packets that the
        tree traverses together, whatever order the hits they go to came in.
        """
        if rays.shared_origin and len(which) >= SORT_MIN:
            which = which[accel.direction_order(columns(rays.direction, which))]
        t_min, t_max = rays.segments()
        d = columns(rays.direction, which)
        pairs = accel.traverse(
            self.bvh, rays.origins_of(which), accel.safe_inverse(d), t_min[which], t_max[which]
        )
        return expand(self.bvh, which[pairs.ray], pairs.leaf)


def expand(bvh: accel.BVH, ray: NDArray, leaf: NDArray) -> tuple[NDArray, NDArray]:
    """(ray, leaf) pairs to (ray, primitive) tests, in the same order."""
    prims = bvh.leaf_prims[leaf]  # (P, W), padded with -1
    real = prims >= 0
    return np.broadcast_to(ray[:, None], prims.shape)[real], prims[real]

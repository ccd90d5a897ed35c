"""Brute force: every ray against every primitive of a shape, in cache-sized chunks.

The reference every accelerator is tested against, and the fastest way for a
handful of primitives: a dense ``(P, N)`` pass beats any tree until a ray would
test more primitives than the few box tests that replace them.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.lightbuffer import MAX_BUFFERS, cached_buffer
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.core.vecmath import columns
from raytracer.shapes.base import Shape


@dataclass(frozen=True)
class Dense:
    """A shape whose primitives every ray tests (an accelerator that accelerates nothing)."""

    shape: Shape
    # Light buffers for area lights' shadow rays (see any_hit), by light; None for
    # plain brute force (the reference the accelerators are tested against).
    buffers: OrderedDict | None = field(default_factory=OrderedDict, compare=False)
    tree = False

    def closest(self, rays: Rays, best: Nearest) -> None:
        """Merge each ray's nearest hit on the shape into ``best``."""
        t_min, t_max = rays.segments()
        shape = self.shape
        for part in chunks(rays.size, len(shape.ids), shape):
            t = shape.intersect_all(
                rays.origins_of(part), rays.direction[:, part], t_min[part], t_max[part]
            )
            t_near, j = first_minimum(t)
            best.merge(part, t_near, shape.ids[j])

    def any_hit(self, rays: ShadowBatch) -> NDArray:
        """``(N,) bool``: whether each ray's segment meets a primitive of the shape."""
        return any_hit(self.shape, rays, self.buffers)


def any_hit(shape: Shape, rays: ShadowBatch, buffers: OrderedDict | None = None) -> NDArray:
    """Whether each ray's segment meets any primitive of ``shape`` (but its ``exclude``).

    Shadow rays of an area light start at many points: the dense test then loses
    the shortcut a shared origin gives the kernels, so where a cache of
    ``buffers`` is given and the shape has several primitives, a light buffer
    round the light (:func:`raytracer.accel.lightbuffer.cached_buffer`) picks the few each
    ray may meet instead.
    """
    if buffers is not None and rays.light_radius > 0 and len(shape.ids) > 1:
        buffer = cached_buffer(buffers, shape, rays, MAX_BUFFERS)
        if buffer is not None:
            t_min, t_max = rays.segments()
            ray, prim, rest = buffer.candidates(rays.origin, rays.direction, t_min, t_max)
            blocked = pairs_blocked(shape, rays, ray, prim)
            if rest.size:  # rays in long cells: every primitive
                blocked[rest] |= any_hit(shape, rays.take(rest))
            return blocked
    t_min, t_max = rays.segments()
    blocked = np.zeros(rays.size, dtype=bool)
    for part in chunks(rays.size, len(shape.ids), shape):
        t = shape.intersect_all(
            rays.origins_of(part), rays.direction[:, part], t_min[part], t_max[part]
        )
        hit = np.isfinite(t)
        if rays.exclude is not None:
            hit &= shape.ids[:, None] != rays.exclude[part]
        blocked[part] = hit.any(axis=0)
    return blocked


class Nearest:
    """The nearest hit found so far for each ray of a batch.

    Ties between equal distances go to the lowest global id, whichever
    accelerator found them, so that every accelerator gives the same image.
    """

    def __init__(self, n: int, dtype) -> None:
        self.t = np.full(n, np.inf, dtype=dtype)
        self.prim = np.full(n, -1, dtype=np.intp)

    def merge(self, rays, t: NDArray, prim: NDArray) -> None:
        """Keep the candidates of ``rays`` (indices or a slice) that beat the best so far.

        A candidate beats it by being nearer, or as near with a lower id.
        """
        old_t, old_prim = self.t[rays], self.prim[rays]
        better = (t < old_t) | ((t == old_t) & (prim < old_prim) & np.isfinite(t))
        self.t[rays] = np.where(better, t, old_t)
        self.prim[rays] = np.where(better, prim, old_prim)


# Primitive tests run in chunks of about this many (primitive, ray) elements
# unless a shape asks for its own (``Shape.chunk_elements``), so that the
# temporaries of a test stay in the L2 cache.
CHUNK_ELEMENTS = 1 << 15


def chunks(n: int, per_item: int = 1, shape: Shape | None = None):
    """Consecutive slices of ``range(n)`` of about ``chunk_elements / per_item`` items.

    Examples
    --------
    >>> [(s.start, s.stop) for s in chunks(5, per_item=CHUNK_ELEMENTS // 2)]
    [(0, 2), (2, 4), (4, 5)]
    """
    elements = getattr(shape, "chunk_elements", CHUNK_ELEMENTS)
    step = max(1, elements // max(per_item, 1))
    if n <= step:
        yield slice(0, n)
        return
    for start in range(0, n, step):
        yield slice(start, min(start + step, n))


def first_minimum(t: NDArray) -> tuple[NDArray, NDArray]:
    """Each column's smallest value and the first row that has it: ``(K, N) -> (N,), (N,)``.

    What ``argmin`` along the first axis gives (the first of equal values: the
    lowest id), row by row: for the few rows of a dense test much faster than
    ``argmin``, which walks each column with a stride.

    Examples
    --------
    >>> t, j = first_minimum(np.array([[3.0, 1.0, 2.0], [1.0, 1.0, np.inf]]))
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


def pairs_blocked(shape: Shape, rays: ShadowBatch, ray: NDArray, prim: NDArray) -> NDArray:
    """``(N,) bool``: which rays of a batch some of their (ray, primitive) tests block."""
    if rays.exclude is not None:
        wanted = shape.ids[prim] != rays.exclude[ray]
        ray, prim = ray[wanted], prim[wanted]
    t_min, t_max = rays.segments()
    blocked = np.zeros(rays.size, dtype=bool)
    for tests in chunks(len(ray), 1, shape):
        r, p = ray[tests], prim[tests]
        t = shape.intersect_pairs(
            p, rays.origins_of(r), columns(rays.direction, r), t_min[r], t_max[r]
        )
        blocked[r[np.isfinite(t)]] = True
    return blocked

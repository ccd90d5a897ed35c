"""Ray batches: the rays a stage hands to the next, as frozen dataclasses of arrays.

After pbrt-v4's wavefront queues (``RayWorkItem``, ``ShadowRayWorkItem``): a
batch is structure-of-arrays, component-major, and never a Python object per ray.

* :class:`Rays`: origins, directions and the open range ``(t_min, t_max)`` of
  accepted hits: what the geometry queries take.
* :class:`RayBatch`: camera or bounce rays, with what the integrator carries along
  (throughput, the sample each belongs to, the bounce count).
* :class:`ShadowBatch`: shadow rays, with the light they serve: from a point
  light's position (a shared origin) or along a directional light's direction,
  so that accelerators can pick their light buffers without guessing.

A shared origin is stored once, as a ``(3, 1)`` column (every camera ray, every
shadow ray of a point light); :meth:`Rays.origins_of` and :meth:`Rays.take` keep
it shared. Batches own their compaction: ``take(keep)`` with indices from
``np.flatnonzero`` is the identity (no copy) when it keeps every ray.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray


def pick(v: NDArray, idx: NDArray) -> NDArray:
    """The entries (last axis) at increasing indices ``idx``; all of them: ``v`` itself.

    Every index set in the renderer comes from ``np.flatnonzero`` (or a subset of
    one), so a full-length set is the identity and the gather can be skipped.

    Examples
    --------
    >>> v = np.arange(6.0).reshape(2, 3)
    >>> pick(v, np.array([0, 2])).tolist(), pick(v, np.arange(3)) is v
    ([[0.0, 2.0], [3.0, 5.0]], True)
    """
    if len(idx) == v.shape[-1]:
        return v
    return v.take(idx, axis=-1)


@dataclass(frozen=True)
class Rays:
    """Rays for a geometry query.

    Attributes
    ----------
    origin : (3, N) or (3, 1) float
        Where each ray starts; one column when all rays share it.
    direction : (3, N) float
        Unit directions (a zero column is a ray that hits nothing).
    t_min, t_max : (N,) float or float
        The open range of distances at which a hit counts.
    """

    origin: NDArray
    direction: NDArray
    t_min: NDArray | float = 0.0
    t_max: NDArray | float = np.inf

    @property
    def size(self) -> int:
        """Number of rays."""
        return self.direction.shape[1]

    @property
    def shared_origin(self) -> bool:
        """Whether every ray starts at one point (a ``(3, 1)`` origin)."""
        return self.origin.shape[1] == 1

    def origins_of(self, idx) -> NDArray:
        """The origins of some rays (indices or a slice); a shared origin stays shared."""
        if self.shared_origin:
            return self.origin
        return self.origin[:, idx] if isinstance(idx, slice) else self.origin.take(idx, axis=1)

    def segments(self) -> tuple[NDArray, NDArray]:
        """``t_min`` and ``t_max`` as ``(N,)`` arrays in the directions' dtype."""
        n, dtype = self.size, self.direction.dtype
        return (
            np.broadcast_to(np.asarray(self.t_min, dtype=dtype), (n,)),
            np.broadcast_to(np.asarray(self.t_max, dtype=dtype), (n,)),
        )

    def take(self, keep: NDArray) -> Rays:
        """The rays at increasing indices ``keep``, in order (compaction)."""
        return replace(self, **self._taken(keep))

    def _taken(self, keep: NDArray) -> dict:
        """The gathered fields of :class:`Rays` (a shared origin, a scalar range stay)."""
        return {
            "origin": self.origin if self.shared_origin else pick(self.origin, keep),
            "direction": pick(self.direction, keep),
            "t_min": self.t_min if np.ndim(self.t_min) == 0 else pick(self.t_min, keep),
            "t_max": self.t_max if np.ndim(self.t_max) == 0 else pick(self.t_max, keep),
        }


@dataclass(frozen=True)
class RayBatch(Rays):
    """Camera or bounce rays of a tile, with the state the integrator carries.

    Attributes
    ----------
    throughput : (N,) float, or (3, N) float with tinted glass
        What a hit's colour is multiplied by: the product of the coefficients of
        the mirrors the ray came through (1 for camera rays).
    sample : (N,) intp
        Which sample of the tile the ray belongs to (its colour goes there).
    depth : int
        How many bounces the batch's rays have taken (0: camera rays).
    branch : (N,) int8 or None
        Which term of :data:`raytracer.integrator.loop.TERMS` what the ray finds adds
        to (:data:`REFLECTION` or :data:`REFRACTION`, by its first bounce), when
        the per-term images are asked for; None otherwise.
    parent : (N,) intp or None
        For a recorder (:mod:`raytracer.explain`): the index of the hit each ray
        left, among the previous bounce's hits (-1 for camera rays); None when
        nothing records.
    via : (N,) int8 or None
        With ``parent``: :data:`REFLECTION` or :data:`REFRACTION`, how the ray
        left that hit (0 for camera rays).
    """

    throughput: NDArray = None  # type: ignore[assignment]
    sample: NDArray = None  # type: ignore[assignment]
    depth: int = 0
    branch: NDArray | None = None
    parent: NDArray | None = None
    via: NDArray | None = None

    def take(self, keep: NDArray) -> RayBatch:
        """The rays at increasing indices ``keep``, with their state."""
        return replace(
            self,
            **self._taken(keep),
            throughput=pick(self.throughput, keep),
            sample=pick(self.sample, keep),
            branch=None if self.branch is None else pick(self.branch, keep),
            parent=None if self.parent is None else pick(self.parent, keep),
            via=None if self.via is None else pick(self.via, keep),
        )

    @staticmethod
    def concatenate(first: RayBatch, second: RayBatch) -> RayBatch:
        """The rays of two batches of the same depth with per-ray origins, one after the other.

        An empty batch adds nothing: the other comes back as it is.
        """
        if not second.size:
            return first
        if not first.size:
            return second

        def both(a, b):
            if np.ndim(a) == 0 and np.ndim(b) == 0 and a == b:
                return a
            n, m = first.size, second.size
            return np.concatenate([np.broadcast_to(a, (n,)), np.broadcast_to(b, (m,))])

        return RayBatch(
            origin=np.concatenate([first.origin, second.origin], axis=1),
            direction=np.concatenate([first.direction, second.direction], axis=1),
            t_min=both(first.t_min, second.t_min),
            t_max=both(first.t_max, second.t_max),
            throughput=np.concatenate([first.throughput, second.throughput], axis=-1),
            sample=np.concatenate([first.sample, second.sample]),
            depth=first.depth,
            branch=None if first.branch is None else np.concatenate([first.branch, second.branch]),
            parent=None if first.parent is None else np.concatenate([first.parent, second.parent]),
            via=None if first.via is None else np.concatenate([first.via, second.via]),
        )


# What a bounce ray's finds adds to, in the per-term images.
REFLECTION, REFRACTION = 1, 2


@dataclass(frozen=True)
class ShadowBatch(Rays):
    """Shadow rays, each asking whether its segment ``(t_min, t_max)`` is blocked.

    Attributes
    ----------
    light_position : (3, 1) float or None
        For a point light's rays, which start at the light (the shared origin);
        for an area light's, which start at its sample points, the centre of its
        square, with ``light_radius`` the radius round it that holds them all.
    light_radius : float
    light_direction : (3,) float or None
        For a directional light's rays: the one direction they all run along.
    exclude : (N,) intp or None
        A global primitive id each ray ignores (the one its hit point is on,
        for rays cast from the light), or None.
    """

    light_position: NDArray | None = None
    light_direction: NDArray | None = None
    exclude: NDArray | None = None
    light_radius: float = 0.0

    def take(self, keep: NDArray) -> ShadowBatch:
        """The rays at increasing indices ``keep``; the light stays the same."""
        exclude = None if self.exclude is None else pick(self.exclude, keep)
        return replace(self, **self._taken(keep), exclude=exclude)

"""Point lights (``(type 2)`` Stanford, ``(type 1)`` Berkeley): light from one point.

Seen from a point ``p``, a point light at ``L`` lies along ``l = (L - p) / dist``
and gives ``I = colour / (dist + deaddistance)^falloff`` (docs/contract.md
section 3). Its shadow rays run from the light towards the hits (occlusion is
symmetric, and a shared origin makes the rays of a tile a narrow cone, which the
BVH traverses as a few packets), up to the hit but not onto it, and starting
``SHADOW_MARGIN_ULPS`` units of rounding away from the light, so that a surface
the light sits on does not shadow it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.core.hits import NO_HIT, SurfaceHits
from raytracer.core.rays import ShadowBatch, pick
from raytracer.lights import registry
from raytracer.lights.base import (
    SHADOW_MARGIN_ULPS,
    LightArrays,
    LightSample,
    attenuation,
    rows,
)


@dataclass(frozen=True)
class PointSample(LightSample):
    """A light at one point ``position (3, 1)``, seen from the batch's shading points.

    ``margin (N,)``: how far from the light each shadow ray starts.
    """

    position: NDArray | None = None
    margin: NDArray | float = 0.0

    def shadow_rays(self, at: SurfaceHits, entries: NDArray) -> ShadowBatch:
        """From the light towards each hit of ``entries``.

        The primitive a hit is on is left out where the hit is on the outside of
        a convex one (the segment meets it at the hit alone:
        :meth:`SurfaceHits.alone`; from inside, or on a torus, it may cross the
        primitive again, and that crossing counts).
        """
        band = pick(at.band, entries)
        return ShadowBatch(
            self.position,
            -pick(self.to_light, entries),
            pick(self.margin, entries),
            pick(self.distance, entries) - 2 * band,
            light_position=self.position,
            exclude=np.where(pick(at.alone(), entries), pick(at.prim, entries), NO_HIT),
        )


def sample(
    position: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    points: NDArray,
) -> PointSample:
    """A point light at ``position (3,)`` seen from ``points (3, N)``.

    Parameters
    ----------
    position, color : (3,) float
    falloff, deaddistance : float
    points : (3, N) float

    Returns
    -------
    PointSample

    Notes
    -----
    A point at the light itself (``dist == 0``) has no direction to it: ``l`` is
    zero there, so ``n.l = 0`` and the light contributes nothing (the documented
    finite rule for ``dist + deaddistance = 0``).

    Examples
    --------
    >>> s = sample(np.zeros(3), np.ones(3), 2.0, 0.0, np.array([[3.0], [4.0], [0.0]]))
    >>> s.to_light.ravel().tolist(), s.intensity.ravel().tolist()
    ([-0.6, -0.8, 0.0], [0.04, 0.04, 0.04])
    """
    dtype = points.dtype
    light = np.asarray(position, dtype=dtype)[:, None]
    to_light, dist = vecmath.safe_normalize(light - points)
    color = np.asarray(color, dtype=dtype)[:, None]
    if falloff == 0:
        intensity = np.broadcast_to(color, points.shape)
    else:
        intensity = color * attenuation(dist + deaddistance, falloff)
    u = float(np.finfo(dtype).eps) / 2
    scale = np.abs(light).max() + np.abs(points).max(axis=0) + dist
    margin = SHADOW_MARGIN_ULPS * u * scale
    return PointSample(
        to_light=to_light,
        intensity=intensity,
        distance=dist,
        center=light,
        position=light,
        margin=margin,
    )


@dataclass(frozen=True)
class PointLights(LightArrays):
    """Placed point lights.

    ``position``, ``color``: ``(P, 3)``; ``falloff``, ``deaddistance``: ``(P,)``.
    """

    position: NDArray
    color: NDArray
    falloff: NDArray
    deaddistance: NDArray
    kind = "point"

    def positions(self) -> NDArray:
        """``(K, 3)``: where the lights are, for the wall test."""
        return self.position

    def extent(self) -> float:
        """The largest absolute world coordinate a light reaches."""
        return float(np.abs(self.position).max(initial=0.0))

    def samples(self, index, at, settings, stats) -> Iterator[LightSample]:
        """Light ``index`` seen from the shading points ``at`` (see :class:`LightArrays`)."""
        with stats.timer("shade"):
            light = sample(
                self.position[index],
                self.color[index],
                self.falloff[index],
                self.deaddistance[index],
                at.point,
            )
        yield light


class PointCollector:
    """Each point light at ``M (origin)``."""

    def __init__(self) -> None:
        self.placed: list = []

    def add(self, light, matrix: NDArray, instance) -> None:
        """One light instance placed by the ``(4, 4)`` world matrix."""
        color = np.asarray(light.color, dtype=np.float64)
        self.placed.append((matrix[:3, 3].copy(), color, light.falloff, light.deaddistance))

    def finish(self) -> PointLights:
        """The lights added so far, as the kind's set."""
        p = self.placed
        return PointLights(
            position=rows([x[0] for x in p]),
            color=rows([x[1] for x in p]),
            falloff=rows([x[2] for x in p], None),
            deaddistance=rows([x[3] for x in p], None),
        )


KIND = registry.LightKind("point", {"stanford": 2, "berkeley": 1}, collector=PointCollector)

"""Directional lights (``(type 1)`` Stanford, ``(type 0)`` Berkeley): light from one direction.

A directional light placed by ``M`` travels along ``M (0, 0, -1)``, normalised;
seen from any point it lies along ``l = -direction`` with ``I = colour``
(docs/contract.md section 3). Its shadow rays leave the surface from an origin
moved off it by the hit point's error band (:meth:`raytracer.core.hits.SurfaceHits.spawn`),
towards the light, to any distance; that, not a fixed epsilon, is what keeps
them from hitting the surface they leave.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core.hits import SurfaceHits
from raytracer.core.rays import ShadowBatch, pick
from raytracer.lights import registry
from raytracer.lights.base import LightArrays, LightSample, aim, rows


class DirectionalSample(LightSample):
    """A light at infinity: one ``to_light (3, 1)`` and ``intensity (3, 1)`` for every point."""

    def shadow_rays(self, at: SurfaceHits, entries: NDArray) -> ShadowBatch:
        """From each hit of ``entries``, off its surface, towards the light."""
        band = pick(at.band, entries)
        to_light = np.broadcast_to(self.to_light, (3, len(entries)))
        return ShadowBatch(
            at.spawn(to_light, entries, same_side=True),
            to_light,
            band,
            np.inf,
            light_direction=self.to_light[:, 0],
        )


def sample(direction: NDArray, color: NDArray) -> DirectionalSample:
    """A directional light travelling along unit ``direction (3,)`` with ``color (3,)``."""
    return DirectionalSample(
        to_light=-np.asarray(direction)[:, None],
        intensity=np.asarray(color)[:, None],
        distance=np.inf,
    )


@dataclass(frozen=True)
class DirectionalLights(LightArrays):
    """Placed directional lights: unit ``direction`` and ``color``, each ``(D, 3)``."""

    direction: NDArray
    color: NDArray
    kind = "directional"

    def samples(self, index, at, settings, stats) -> Iterator[LightSample]:
        """Light ``index`` seen from the shading points ``at`` (see :class:`LightArrays`)."""
        yield sample(self.direction[index], self.color[index])


class DirectionalCollector:
    """Each directional light along ``M (0, 0, -1)``."""

    def __init__(self) -> None:
        self.placed: list = []

    def add(self, light, matrix: NDArray, instance) -> None:
        """One light instance placed by the ``(4, 4)`` world matrix."""
        color = np.asarray(light.color, dtype=np.float64)
        self.placed.append((aim(matrix, instance, "directional"), color))

    def finish(self) -> DirectionalLights:
        """The lights added so far, as the kind's set."""
        return DirectionalLights(
            direction=rows([d for d, _ in self.placed]),
            color=rows([c for _, c in self.placed]),
        )


KIND = registry.LightKind(
    "directional", {"stanford": 1, "berkeley": 0}, collector=DirectionalCollector
)

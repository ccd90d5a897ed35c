"""Tinted glass (docs/contract.md section 7, the option ``--tint-glass``).

With the option, light that passes through a transparent surface takes on the
surface's colour C, per channel: a transmitted ray adds ``mt * C`` times what it
sees, and a shadow ray's light is multiplied by ``mt * C`` at every crossing. C is
the material's colour, or its texture's colour at the point where it has one.

Without the option nothing here runs: the integrator keeps one scalar throughput
per ray and the transmittance of a shadow ray stays one scalar too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from raytracer.core.hits import SurfaceHits
from raytracer.world.model import World


def surface_colors(world: World, at: SurfaceHits) -> NDArray:
    """The object colour C of each hit, ``(3, N)`` float64: its material's or its texture's.

    Parameters
    ----------
    world : World
    at : SurfaceHits
        Hits on any primitives of ``world`` (global ids).

    Returns
    -------
    (3, N) float64
    """
    color = world.materials.color.take(at.material, axis=0).T
    if world.textures is not None:
        color = world.textures.colors(world, at, color)
    return np.asarray(color, dtype=np.float64)


def crossing_tint(world: World) -> Callable[[SurfaceHits], NDArray]:
    """The per-channel factor ``mt * C`` of each crossing, as ``tint(at) -> (3, K)``.

    For :meth:`raytracer.accel.aggregate.Aggregate.transmittance`, which calls it with
    the hit record of the transparent surfaces a batch of shadow rays crosses.
    """
    mt = world.materials.mt

    def tint(at: SurfaceHits) -> NDArray:
        return mt[at.material] * surface_colors(world, at)

    return tint


def transmitted_weights(world: World, at: SurfaceHits, keep: NDArray, mt: NDArray) -> NDArray:
    """The weight ``mt * C`` of the transmitted rays from hits ``keep``, ``(3, K)`` float64.

    Parameters
    ----------
    world : World
    at : SurfaceHits
        The hits of a bounce.
    keep : (K,) intp
        Increasing indices of the hits that spawn a transmitted ray.
    mt : (K,) float
        Their materials' ``mt``.
    """
    color = surface_colors(world, at)
    return mt * (color if len(keep) == color.shape[1] else color.take(keep, axis=1))

"""Where each light is as seen from a batch of surface points, and how bright.

For every light and every point the shading needs the unit direction to the
light ``l``, the intensity ``I`` there, and how far a shadow ray must look
(docs/contract.md section 3):

* directional: ``l = -direction``, ``I = colour``, shadow rays to any distance;
* point: ``l = (L - p) / dist``, ``I = colour / (dist + deaddistance)^falloff``,
  shadow rays up to the light but not onto it.

Shadow rays of a directional light leave the surface from an origin moved off it
by the hit point's error band (:meth:`raytracer.hits.SurfaceHits.spawn`); that,
not a fixed epsilon, is what keeps them from hitting the surface they leave.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer import vecmath

# A point light's attenuation is capped here. It is reached only within a hair of
# the light, e.g. dist + deaddistance < 1e-9 at falloff 2, where the formula heads
# for infinity; the cap keeps every sum finite in float32 output (docs/robustness.md HC14).
MAX_ATTENUATION = 2.0**64

# Shadow rays of a point light keep this many units of rounding (relative to the
# coordinates involved) away from it, so that a surface the light sits on does
# not shadow it: pbrt stops at (1 - 1e-4); this is the same idea scaled to the
# arithmetic's own error.
SHADOW_MARGIN_ULPS = 64


@dataclass(frozen=True)
class LightSample:
    """One light as seen from a batch of points.

    Attributes
    ----------
    to_light : (3, N) or (3, 1) float
        Unit direction from each point to the light (zero where undefined).
    intensity : (3, N) or (3, 1) float
        The light's intensity at each point.
    distance : (N,) float or float
        Distance from each point to the light (``inf`` for a directional light).
    position : (3, 1) float or None
        Where a point light is (None for a directional light).
    margin : (N,) float or float
        How far from a point light its shadow rays start (0 for directional).
    """

    to_light: NDArray
    intensity: NDArray
    distance: NDArray | float
    position: NDArray | None = None
    margin: NDArray | float = 0.0


def directional(direction: NDArray, color: NDArray) -> LightSample:
    """A directional light travelling along unit ``direction (3,)`` with ``color (3,)``."""
    return LightSample(
        to_light=-np.asarray(direction)[:, None],
        intensity=np.asarray(color)[:, None],
        distance=np.inf,
    )


def point(
    position: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    points: NDArray,
) -> LightSample:
    """A point light at ``position (3,)`` seen from ``points (3, N)``.

    Parameters
    ----------
    position, color : (3,) float
    falloff, deaddistance : float
    points : (3, N) float

    Returns
    -------
    LightSample

    Notes
    -----
    A point at the light itself (``dist == 0``) has no direction to it: ``l`` is
    zero there, so ``n.l = 0`` and the light contributes nothing (the documented
    finite rule for ``dist + deaddistance = 0``). Shadow rays start
    ``SHADOW_MARGIN_ULPS`` units of rounding of the coordinates away from the
    light, so that a surface the light sits on does not shadow it.

    Examples
    --------
    >>> s = point(np.zeros(3), np.ones(3), 2.0, 0.0, np.array([[3.0], [4.0], [0.0]]))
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
        # (dist + dd)^-falloff <= MAX_ATTENUATION  <=>  dist + dd >= MAX^(-1/falloff)
        base = dist + deaddistance
        if falloff > 0:
            base = np.maximum(base, MAX_ATTENUATION ** (-1.0 / falloff))
            attenuation = np.power(base, -falloff)
        else:
            # A negative falloff grows with distance: cap it the same way.
            with np.errstate(over="ignore"):
                attenuation = np.minimum(np.power(base, -falloff), MAX_ATTENUATION)
        intensity = color * attenuation
    u = float(np.finfo(dtype).eps) / 2
    scale = np.abs(light).max() + np.abs(points).max(axis=0) + dist
    margin = SHADOW_MARGIN_ULPS * u * scale
    return LightSample(
        to_light=to_light, intensity=intensity, distance=dist, position=light, margin=margin
    )

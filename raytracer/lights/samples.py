"""Where each light is as seen from a batch of surface points, and how bright.

For every light and every point the shading needs the unit direction to the
light ``l``, the intensity ``I`` there, and how far a shadow ray must look
(docs/contract.md section 3):

* directional: ``l = -direction``, ``I = colour``, shadow rays to any distance;
* point: ``l = (L - p) / dist``, ``I = colour / (dist + deaddistance)^falloff``,
  shadow rays up to the light but not onto it;
* spot (docs/contract.md section 10): a point light whose ``I`` is scaled by
  ``cos(theta)^x`` where ``cos(theta) > 0`` and is 0 elsewhere, theta the angle
  between its axis and the direction from the light to the point.

Shadow rays of a directional light leave the surface from an origin moved off it
by the hit point's error band (:meth:`raytracer.core.hits.SurfaceHits.spawn`); that,
not a fixed epsilon, is what keeps them from hitting the surface they leave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath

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
    position : (3, 1) or (3, N) float or None
        Where a point light is, or each sample point of an area light (None for
        a directional light).
    margin : (N,) float or float
        How far from a point light its shadow rays start (0 for directional).
    block : slice or None
        For an area light, the shading points (a range of a batch's hits, M of
        them) whose (point, sample) pairs the N = samples M entries are, sample by
        sample: entry ``s M + m`` is sample s seen from point m of the block.
        None where the N entries are the N shading points themselves.
    samples : int
        For an area light, its number of samples.
    center : (3, 1) float or None
        For an area light, the centre of its square, and ``reach``, the radius of
        a sphere round the centre that holds every sample point (light buffers
        built there serve every sample).
    reach : float
    attenuation : (N,) float or None
        For an area light, each pair's falloff factor: pair k's intensity is
        ``intensity * attenuation[k]``, ``intensity`` being one sample's colour
        ``(3, 1)`` (None: no falloff). An area light's ``position`` is then its
        samples ``(3, S, 1)`` (or ``(3, S, M)`` jittered, one per pair), and its
        shadow rays' start and margin come from :func:`area_origins`, for the
        pairs whose rays are traced.
    """

    to_light: NDArray
    intensity: NDArray
    distance: NDArray | float
    position: NDArray | None = None
    margin: NDArray | float = 0.0
    block: slice | None = None
    samples: int = 1
    center: NDArray | None = None
    reach: float = 0.0
    attenuation: NDArray | None = None


def _attenuation(base: NDArray, falloff: float) -> NDArray:
    """``base^-falloff``, capped at ``MAX_ATTENUATION`` (``base`` is dist + deaddistance)."""
    if falloff > 0:
        # (dist + dd)^-falloff <= MAX_ATTENUATION  <=>  dist + dd >= MAX^(-1/falloff)
        base = np.maximum(base, MAX_ATTENUATION ** (-1.0 / falloff))
        return np.power(base, -falloff)
    # A negative falloff grows with distance: cap it the same way.
    with np.errstate(over="ignore"):
        return np.minimum(np.power(base, -falloff), MAX_ATTENUATION)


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
        intensity = color * _attenuation(dist + deaddistance, falloff)
    u = float(np.finfo(dtype).eps) / 2
    scale = np.abs(light).max() + np.abs(points).max(axis=0) + dist
    margin = SHADOW_MARGIN_ULPS * u * scale
    return LightSample(
        to_light=to_light, intensity=intensity, distance=dist, position=light, margin=margin
    )


def spot(
    position: NDArray,
    axis: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    exponent: float,
    points: NDArray,
) -> LightSample:
    """A spot light at ``position (3,)`` aimed along unit ``axis (3,)``, seen from ``points``.

    Parameters
    ----------
    position, axis, color : (3,) float
    falloff, deaddistance : float
    exponent : float
        ``angularfalloff`` x >= 0.
    points : (3, N) float

    Returns
    -------
    LightSample
        :func:`point`'s, with the intensity scaled by the cone factor
        ``max(cos theta, 0)^x``, and ``to_light`` zero where the factor is 0.

    Notes
    -----
    ``cos theta = axis . (p - L) / dist = -axis . l``. Outside the cone (``cos theta
    <= 0``, or a factor that underflows to 0) the light sends nothing: ``l`` is
    made zero there, as at the light itself, so ``n.l = 0`` and those points get
    no shadow ray and no term, by the same rule as any light (no separate test
    in the integrator). The cosine, a dot product of unit vectors, may round
    above 1; it is clamped so that a large x cannot make the factor exceed 1
    (docs/robustness.md HC15). ``x = 0`` gives 1 over the whole half-space in
    front (``cos^0 = 1``).

    Examples
    --------
    >>> pts = np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0], [-2.0, -4.0, 1.0]])
    >>> s = spot(np.zeros(3), np.array([0.0, 0.0, -1.0]), np.ones(3), 0.0, 0.0, 2.0, pts)
    >>> s.intensity[0].round(12).tolist()  # on the axis, cos 0.8 off it, behind the light
    [1.0, 0.64, 0.0]
    >>> s.to_light[:, 2].tolist()
    [0.0, 0.0, 0.0]
    """
    sample = point(position, color, falloff, deaddistance, points)
    to_light = sample.to_light
    axis = np.asarray(axis, dtype=points.dtype)[:, None]
    cos = -vecmath.dot(axis, to_light)
    front = cos > 0
    # The base is 1 behind the light, so that no x makes the discarded power invalid.
    base = np.where(front, np.minimum(cos, 1), 1)
    factor = np.where(front, np.power(base, exponent), 0).astype(points.dtype)
    dark = factor == 0
    if dark.any():
        to_light = np.where(dark, 0, to_light).astype(points.dtype)
    return replace(sample, to_light=to_light, intensity=sample.intensity * factor)


def area_offsets(samples: int) -> NDArray:
    """The regular grid of an area light's sample points, in units of its side.

    Returns
    -------
    (2, N) float
        ``((a + 0.5) / g - 0.5, (b + 0.5) / g - 0.5)`` for ``g = sqrt(N)``,
        ``0 <= a, b < g``: the cell centres, ``a`` along the square's first edge.

    Examples
    --------
    >>> area_offsets(4).tolist()
    [[-0.25, -0.25, 0.25, 0.25], [-0.25, 0.25, -0.25, 0.25]]
    """
    g = math.isqrt(samples)
    a, b = np.divmod(np.arange(g * g), g)
    return np.stack([(a + 0.5) / g - 0.5, (b + 0.5) / g - 0.5])


def area(
    position: NDArray,
    u: NDArray,
    v: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    points: NDArray,
    samples: int,
    jitter: NDArray | None = None,
    block: slice | None = None,
) -> LightSample:
    """An area light seen from ``points (3, M)``: one entry per (point, sample) pair.

    Parameters
    ----------
    position, u, v : (3,) float
        The square's centre and its two edges (docs/contract.md section 8).
    color : (3,) float
        The whole light's colour; each of the N samples carries ``color / N``.
    falloff, deaddistance : float
        As a point light's, measured from each sample point.
    points : (3, M) float
        The shading points.
    samples : int
        N, a perfect square.
    jitter : (2, N, M) float in [0, 1) or None
        Where each pair's sample lies inside its grid cell (None: at its centre).
    block : slice or None
        Which hits of the batch ``points`` are (kept in the result).

    Returns
    -------
    LightSample
        Over the ``P = N M`` pairs, sample-major (entry ``s M + m`` is sample s
        seen from point m), with ``attenuation`` per pair and ``position`` the
        sample points (see :class:`LightSample`).
    """
    dtype = points.dtype
    m, n = points.shape[1], samples
    grid = area_offsets(n).astype(dtype)[:, :, None]  # (2, N, 1)
    if jitter is not None:
        grid = grid + ((jitter - 0.5) / math.isqrt(n)).astype(dtype)  # (2, N, M)
    center = np.asarray(position, dtype=dtype)[:, None, None]
    u = np.asarray(u, dtype=dtype)[:, None, None]
    v = np.asarray(v, dtype=dtype)[:, None, None]
    sample = center + grid[0] * u + grid[1] * v  # (3, N, 1), or (3, N, M) jittered
    to_light, dist = vecmath.safe_normalize((sample - points[:, None, :]).reshape(3, -1))
    share = np.asarray(color, dtype=dtype)[:, None] / n
    attenuation = None if falloff == 0 else _attenuation(dist + deaddistance, falloff)
    # Half the square's diagonal bounds every sample's distance from the centre;
    # grown by the rounding of the sample points' coordinates, so that a light
    # buffer built for this reach holds them in float32 too. math.hypot, not
    # np.linalg.norm: an edge component of 1e-200 must not raise an underflow.
    edges = math.hypot(*u.ravel().tolist()) + math.hypot(*v.ravel().tolist())
    ulp = float(np.finfo(dtype).eps)
    reach = 0.5 * edges * (1 + 4 * ulp) + 4 * ulp * float(np.abs(center).max())
    return LightSample(
        to_light=to_light,
        intensity=share,
        distance=dist,
        position=sample,
        block=slice(0, m) if block is None else block,
        samples=n,
        center=center[:, :, 0],
        reach=reach,
        attenuation=attenuation,
    )


def area_origins(light: LightSample, entries: NDArray, points: NDArray) -> tuple[NDArray, NDArray]:
    """Where the shadow rays of an area light's pairs ``entries`` start, and their margins.

    Parameters
    ----------
    light : LightSample
        Made by :func:`area`.
    entries : (E,) intp
        Pair indices (``s M + m``: sample s seen from point m of the block).
    points : (3, M) float
        The block's shading points.

    Returns
    -------
    position : (3, E) float
        Each pair's sample point.
    margin : (E,) float
        How far from it the pair's shadow ray starts: ``SHADOW_MARGIN_ULPS``
        units of rounding of the coordinates involved, as for a point light.
    """
    m = points.shape[1]
    sample = light.position
    if sample.shape[2] == 1:
        position = sample[:, entries // m, 0]
    else:
        position = sample.reshape(3, -1)[:, entries]
    eps = float(np.finfo(points.dtype).eps) / 2
    near = np.abs(points).max(axis=0)[entries % m]
    scale = np.abs(position).max(axis=0) + near + light.distance[entries]
    return position, SHADOW_MARGIN_ULPS * eps * scale

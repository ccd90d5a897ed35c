"""Which shading points see all of an area light, or none of it, before any shadow ray.

An area light of N samples costs N shadow rays per shading point
(docs/contract.md section 8). Most points, though, lie wholly in the light or
wholly in the umbra; only those in a penumbra see some samples and not others.
Every segment from a point ``p`` to a sample of the light lies in the cone

    K(p) = { a(s) + e : s in [0, 1], |e| <= s h },    a(s) = p + s (q - p),

where ``q`` is the light's centre and ``h`` its reach (the distance from ``q``
that holds every sample, jittered or not). Against a sphere ``(c, R)``:

* the sphere **misses** every segment when ``|c - a(s)| - s h > R`` for every
  s in [0, 1];
* the sphere **blocks** every segment when, for some s, the whole slice of
  the cone at s lies inside it, ``|c - a(s)| + s h < R``, while ``p`` and
  every sample are outside it: each segment then enters and leaves the ball
  between its ends.

Both sides are minima of ``|w - s v| + beta s`` over s in [0, 1] (``w = c - p``,
``v = q - p``, ``beta = -h`` or ``+h``): a convex function with a closed-form
minimiser (:func:`min_along`). A point is *lit* when every primitive's
bounding sphere misses its cone, *dark* when an opaque round sphere blocks it;
the others are traced sample by sample as before. Each test keeps a margin of
the points' error bands and of the arithmetic's rounding, so that it decides
only where every shadow ray's own test would certainly agree: the image is the
same as with every ray traced, bit for bit, only cheaper.

Before the pairs, one test per primitive and block of points removes those
whose sphere misses the cone round the whole block (the block's points in a
ball of radius ``r_p`` round ``p_c``: the cone of the same form, radius
``r_p`` at its apex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# Blocks of points whose cone meets more primitives than this are traced ray by
# ray: the pair tests would cost about what the shadow rays' own tests cost.
MAX_PRIMITIVES = 48
# The decisions keep this many units of rounding (relative to the coordinates in
# play) from the surfaces, on top of the points' error bands: far more than the
# intersection kernels' own error, so that no traced ray would decide otherwise.
MARGIN_ULPS = 1024


@dataclass(frozen=True)
class Blockers:
    """Every primitive of a world as a sphere, by global id.

    Attributes
    ----------
    center : (3, P) float
        Centres of the primitives' bounding spheres.
    radius : (P,) float
        Their radii.
    solid : (P,) bool
        Where the sphere is the primitive itself (a round sphere) and opaque to
        shadow rays: only these may block a point's whole cone.
    """

    center: NDArray
    radius: NDArray
    solid: NDArray


def min_along(w: NDArray, v: NDArray, beta) -> NDArray:
    """The minimum over ``s`` in [0, 1] of ``|w - s v| + beta s``, elementwise.

    Parameters
    ----------
    w, v : (3, ...) float
        The offset of a sphere's centre from the cone's apex, and the cone's axis
        (apex to the far end).
    beta : float or (...) float
        The radius slope: ``-h`` for the miss test, ``+h`` for the block test.

    Returns
    -------
    (...) float

    Notes
    -----
    With ``L = |v|``, ``s0 = w.v / L^2`` and ``d`` the distance from the centre
    to the axis line, the function ``sqrt(d^2 + L^2 (s - s0)^2) + beta s`` is
    convex; its minimiser on the line is ``s0 - beta d / (L sqrt(L^2 - beta^2))``
    for ``|beta| < L`` (found by setting the derivative to zero), and it is
    monotone otherwise. Clamping the minimiser to [0, 1] gives the minimum on
    the segment.

    Examples
    --------
    >>> w, v = np.array([[0.0], [1.0], [5.0]]), np.array([[0.0], [0.0], [10.0]])
    >>> min_along(w, v, 0.0).round(12).tolist()  # distance from (0, 1, 5) to the axis
    [1.0]
    >>> (min_along(w, v, -0.1) <= 0.95).tolist()  # the cone is 0.05 wide at s = 0.5
    [True]
    """
    length2 = np.einsum("i...,i...->...", v, v)
    length = np.sqrt(length2)
    beta = np.broadcast_to(beta, length.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.einsum("i...,i...->...", w, v) / length2
        along = w - s0 * v
        d = np.sqrt(np.einsum("i...,i...->...", along, along))
        s = s0 - beta * d / (length * np.sqrt(length2 - beta * beta))
    s = np.where(beta >= length, 0.0, np.where(beta <= -length, 1.0, s))
    s = np.clip(np.nan_to_num(s, nan=0.0), 0.0, 1.0)
    off = w - s * v
    return np.sqrt(np.einsum("i...,i...->...", off, off)) + beta * s


def classify(
    blockers: Blockers,
    points: NDArray,
    band: NDArray,
    exclude: NDArray,
    center: NDArray,
    reach: float,
) -> tuple[NDArray, NDArray]:
    """Which points of a block see every sample of an area light, and which none.

    Parameters
    ----------
    blockers : Blockers
        The world's primitives as spheres.
    points : (3, M) float
        Shading points.
    band : (M,) float
        Their error bands (:class:`raytracer.core.hits.SurfaceHits`).
    exclude : (M,) intp
        The primitive each point's shadow rays leave out (its own, where convex
        and lit from outside), or -1.
    center : (3, 1) float
        The light's centre ``q``.
    reach : float
        Distance from ``q`` within which every sample lies.

    Returns
    -------
    lit, dark : (M,) bool
        Points whose every shadow ray towards the light would come back
        unblocked, and points whose every one would be blocked (never both);
        the rest must be traced.
    """
    m = points.shape[1]
    lit, dark = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    if not m:
        return lit, dark
    eps = float(np.finfo(points.dtype).eps)
    q = np.asarray(center, dtype=np.float64).reshape(3, 1)
    p = points.astype(np.float64, copy=False)
    # The block's cone: its points lie in a ball round their mean.
    mean = p.mean(axis=1, keepdims=True)
    spread = float(np.sqrt(((p - mean) ** 2).sum(axis=0)).max())
    size = float(np.abs(p).max()) + float(np.abs(q).max()) + reach + spread
    slack = MARGIN_ULPS * eps * (size + np.abs(blockers.center).max(axis=0) + blockers.radius)
    near = min_along(blockers.center - mean, q - mean, spread - reach)
    which = np.flatnonzero(~(near > blockers.radius + spread + slack + 4 * band.max()))
    if which.size > MAX_PRIMITIVES:
        return lit, dark
    if not which.size:
        return ~lit, dark
    c, radius = blockers.center[:, which], blockers.radius[which]
    margin = slack[which, None] + 4 * band[None, :]  # (K, M)
    own = which[:, None] == exclude[None, :]
    # First, for every pair, a test as cheap as two matrix products: the segments
    # to the samples lie within ``reach`` of the segment from q to p, so a sphere
    # farther than R + reach from that segment misses them all. The distance is
    # expanded (|c - q|^2 - 2 t (c - q).u + t^2 |u|^2, u = p - q); ``rounding``
    # bounds the expansion's error, so the test stays conservative.
    u, cq = p - q, c - q
    uu, cc = (u * u).sum(axis=0), (cq * cq).sum(axis=0)[:, None]
    cu = cq.T @ u  # (K, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.nan_to_num(cu / uu, nan=0.0), 0.0, 1.0)
    d2 = cc - 2 * t * cu + t * t * uu
    rounding = 8 * float(np.finfo(np.float64).eps) * (cc + uu)
    clear = own | (d2 - rounding > (radius[:, None] + reach + margin) ** 2)
    # Then the cone itself, pair by pair, where the capsule was not enough.
    k, j = np.nonzero(~clear)
    w, v = c[:, k] - p[:, j], q - p[:, j]
    r, slack_kj = radius[k], margin[k, j]
    misses = min_along(w, v, -reach) > r + slack_kj
    blocks = (
        blockers.solid[which[k]]
        & (np.sqrt((w * w).sum(axis=0)) > r + slack_kj)
        & (np.sqrt(((c[:, k] - q) ** 2).sum(axis=0)) > r + reach + slack_kj)
        & (min_along(w, v, reach) < r - slack_kj)
    )
    seen = np.ones(m, dtype=bool)
    seen[j[~misses]] = False
    dark[j[blocks]] = True
    return seen, dark

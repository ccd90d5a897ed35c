"""Ray-sphere intersection for round spheres, in world space.

Most sphere instances are rotated and uniformly scaled at most, and then the
unit sphere maps to a round sphere: a centre ``c`` and a radius ``r``. Those are
intersected here directly in world space, about half the arithmetic of the
object-space path (:mod:`raytracer.shapes.ellipsoids`), which stays for real
ellipsoids. Ray directions must be unit length (the tracer's always are), so the
quadratic's leading term is 1 and ``t`` is a distance.

Numerics, as in the ellipsoid path (docs/robustness.md sections 1.1-1.3, 3.7): with
``f = o - c``, ``b = f.d``, the discriminant is ``r^2 - |f - b d|^2`` (Hearn and
Baker: the squared distance of the ray line from the centre is computed
directly, so small and far spheres do not cancel away), and the roots come from
Press et al.'s ``q = -(b + sign(b) sqrt(disc))``: ``q`` and ``(|f|^2 - r^2) / q``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma, nearest_root


def intersect(
    center: NDArray,
    radius: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on spheres, for every broadcast combination.

    Every argument is component-major and broadcasts against the others: give
    ``center (3, L, 1)`` with ``origins (3, N)`` for every sphere against every
    ray, or ``center (3, M)`` with ``origins (3, M)`` for M (sphere, ray) pairs.
    The same arithmetic runs on every element either way, so both give the very
    same distances.

    Parameters
    ----------
    center : (3, ...) float
        Sphere centres.
    radius : (...) float
        Sphere radii (positive).
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Unit ray directions.
    t_min, t_max : (...) float or float
        Only roots with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The smallest root in range; ``inf`` where none.

    Examples
    --------
    >>> o = np.array([[0.0], [0.0], [5.0]])
    >>> d = np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    >>> intersect(np.zeros((3, 1, 1)), np.ones((1, 1)), o, d, 0.0, np.inf).tolist()
    [[4.0, inf]]
    """
    # f = o - c; a shared origin keeps f small (one value per sphere).
    f = [origins[i] - center[i] for i in range(3)]
    r2 = radius * radius

    # b = f.d, accumulated in place: these full-size arrays are the whole cost.
    b = f[0] * directions[0]
    tmp = np.empty_like(b)
    for i in (1, 2):
        b += np.multiply(f[i], directions[i], out=tmp)
    # disc = r^2 - |f - b d|^2: the squared distance of the line from the centre.
    disc = np.multiply(b, directions[0])
    np.subtract(f[0], disc, out=disc)
    disc *= disc
    for i in (1, 2):
        np.multiply(b, directions[i], out=tmp)
        np.subtract(f[i], tmp, out=tmp)
        tmp *= tmp
        disc += tmp
    np.subtract(r2, disc, out=disc)
    valid = disc >= 0
    # c = |f|^2 - r^2, from f itself: b^2 - disc is the same number in exact
    # arithmetic, but rounds to tiny non-zero values where |f| = r exactly (an eye
    # on a wall sphere of radius 1e5), which would turn into hits at t ~ 1e-11.
    # One formula for every broadcast form keeps the BVH and brute force equal.
    c = f[0] * f[0] + f[1] * f[1] + f[2] * f[2] - r2

    # q = -(b + sign(b) sqrt(disc)); lanes with disc < 0 are masked out below.
    q = np.sqrt(disc, out=disc, where=valid)
    np.copysign(q, b, out=q)
    q += b
    np.negative(q, out=q)
    return nearest_root(q, c, None, valid, t_min, t_max)


def surface(
    center: NDArray,
    radius: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
    band_of: NDArray | None = None,
) -> Surface:
    """Hit points, normals and error bands of rays on the spheres they hit.

    Parameters
    ----------
    center : (3, N) float
        Centre of the sphere each ray hit.
    radius : (N,) float
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.
    band_of : (N,) float or None
        :func:`band` of each hit's sphere, if it was computed in advance.

    Returns
    -------
    Surface

    Notes
    -----
    The raw point ``o + t d`` is re-projected onto the sphere,
    ``p = c + r (p_raw - c) / |p_raw - c|``, so it lies on the surface to a few
    ulps whatever the error of ``t``. The band is :func:`band` of the sphere.
    """
    normal, _ = vecmath.safe_normalize(origins + t * directions - center)
    point = center + radius * normal
    if band_of is None:
        band_of = band(center, radius)
    return Surface(point=point, normal=normal, band=band_of)


def band(center: NDArray, radius: NDArray) -> NDArray:
    """How far spawned rays leave a sphere's surface: a bound on its hit points' error.

    Parameters
    ----------
    center : (3, ...) float
    radius : (...) float

    Returns
    -------
    (...) float

    Notes
    -----
    A re-projected point's error per component is at most
    ``gamma_2 |p_i| + gamma_6 r |n_i|``; a spawned ray's test recomputes
    ``f = o - c`` (another ``gamma_1 (|p_i| + |c_i|)``) and compares ``|f|^2`` with
    ``r^2`` (about ``gamma_2 r``). Projected on the unit normal n, the sums
    ``sum_i |n_i| |p_i|`` and ``sum_i |n_i| |c_i|`` are at most ``|p| <= |c| + r``
    and ``|c|`` (Cauchy-Schwarz), so the bound is one number per sphere:
    ``(gamma_3 + gamma_1) |c| + (gamma_3 + gamma_8) r``, doubled to spare.
    """
    dtype = np.asarray(radius).dtype
    c = vecmath.norm(center)
    return 2.0 * (
        (gamma(3, dtype) + gamma(1, dtype)) * c + (gamma(3, dtype) + gamma(8, dtype)) * radius
    )

"""Ray-quadric intersection in object space, clipped to a box, robust to distance and tangency.

A quadric (docs/contract.md section 9) is the set where

    Q(x) = A x^2 + B y^2 + C z^2 + D xy + E xz + F yz + G x + H y + I z + J = 0

inside an axis-aligned box ``lo <= x <= hi`` (clipped, not capped: the box's faces
are not part of the surface). Written with the symmetric matrix S and the half
linear term g (the form every function below takes)::

    S = [[A, D/2, E/2], [D/2, B, F/2], [E/2, F/2, C]],   g = (G, H, I) / 2,
    Q(x) = x.S x + 2 g.x + J,   grad Q = 2 (S x + g).

The instance's affine map carries a world ray ``o + t d`` into the quadric's
frame as ``o' + t d'`` (the same t). The normal is the gradient, through the
inverse transpose: it points out of the region where Q < 0.

Method
------
Along the ray, ``Q(p + s d') = a s^2 + 2 beta s + c`` with ``a = d'.S d'``,
``beta = (S p + g).d'``, ``c = Q(p)``. The coefficients are taken about a point
p of the ray chosen so that they are well conditioned:

1. a ray that starts inside the box (a ray leaving the surface, or a camera in
   it) keeps its origin (its ``t_min`` point): the root it leaves is then
   computed from Q at that origin, which its hit's error band is a bound for;
2. a ray from outside the box is expanded about the vertex of its parabola,
   ``t = -beta(0) / a`` (``beta`` is linear in t), kept within the ray's
   segment inside the box (slab test). A far origin's coordinates then do not
   swamp the quadric's, ``beta`` there is nearly 0, and the discriminant
   ``beta^2 - a c`` is about ``-a Q(p)`` with Q evaluated directly at the ray's
   point nearest to tangency: the generalisation of Hearn and Baker's sphere
   discriminant (and of Mitsuba's shifted origin), so nearly tangent rays keep
   their digits. ``beta(0)`` itself may carry the rounding of a far origin;
   that only moves p a little along the ray, which costs nothing.
3. The roots are Press et al.'s ``q / a`` and ``c / q``,
   ``q = -(beta + sign(beta) sqrt(disc))``; with ``a = 0`` (a plane, a ray
   parallel to a cylinder's axis or along a cone's line) ``c / q`` is the root
   of the linear equation and ``q / a`` is infinite: nothing divides by a zero
   leading coefficient in a way that matters, and no case is special-cased.
4. Each root counts only if its point lies in the box (inclusive) and its t in
   ``(t_min, t_max)``: the nearer root if it passes, else the farther one.

Degenerate rays (``a = 0`` and ``beta = 0``; q = 0; zero direction components
in the slab test) produce infinities and NaNs that fail every comparison, so
they are misses, never NaN results.

Error bound
-----------
Coefficients are scaled by a power of two so the largest is in [1, 2) (exact).
Distances: the exact ray's ``|Q(o' + t d')|`` at a reported t is at most
``128 u E``, ``E = Q_abs(c) + |grad Q|_abs(c) . X``, with c the box's corner
farthest from the origin and X the size of the object-space coordinates added
up (``|O| |o| + |O_3| + t |O| |d|``); so t is within ``2 . 128 u E / |f'(t)|`` of
the exact root (``f'`` the slope of Q along the ray there), except within that
of a double root, of the box's faces or of ``t_min``, where either answer is
right (tests/shapes/quadric/test_robustness.py measures about 1% of the bound).
For a hit, :func:`surface` re-projects the object-space point onto the surface by
one Newton step along the gradient, and bounds its distance from the surface
along the normal, in world units, by

    (|Q(p)| + 2 gamma_12 Q_abs(p)) / |grad_world|  +  gamma_5 |grad Q|_abs . |O| |x_world|
    / |grad_world|  +  gamma_3 (|W| |p| + |w|) . |n|,

where ``Q_abs`` is Q evaluated on the absolute values of every term (the
evaluation's rounding error is at most ``gamma_12 Q_abs``), ``|grad_world|`` the
length of the world normal before normalising, and the second and third terms
the roundings of mapping a spawned origin back to object space and of mapping
the point to world space. The band is twice that. It scales with the gradient:
a quadric multiplied by any constant gets the same band. Where the gradient
vanishes (a cone's apex), the normal is undefined (zero) and the band is
clamped to stay finite.

One limit: a ray spawned so close to the clipping box that its origin rounds
to just outside it is expanded about its vertex, not its origin; should Q's
terms there be far larger than at the origin (an apex on a box face), the root
it leaves is computed to that larger rounding. Only such measure-zero points
are exposed; the tests have not met one.

Arrays broadcast as in :mod:`raytracer.shapes.ellipsoids`: maps ``(L, 1, 3, 4)``
with coefficients ``(K, L, 1)`` against rays ``(3, N)`` give ``(L, N)``; maps
``(M, 3, 4)`` with ``(K, M)`` against ``(3, M)`` give ``(M,)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma

# Off-diagonal entries of S, by the pair of axes: S[0, 1] is s[3], and so on.
_PAIR = {(0, 1): 3, (1, 0): 3, (0, 2): 4, (2, 0): 4, (1, 2): 5, (2, 1): 5}


def _s(s: NDArray, i: int, j: int) -> NDArray:
    """Entry ``(i, j)`` of the symmetric matrix stored as ``s = (S00, S11, S22, S01, S02, S12)``."""
    return s[i] if i == j else s[_PAIR[i, j]]


def half_gradient(s: NDArray, g: NDArray, p: list[NDArray]) -> list[NDArray]:
    """``S p + g``, component by component (half the gradient of Q at p).

    Parameters
    ----------
    s : (6, ...) float
        ``(A, B, C, D/2, E/2, F/2)``.
    g : (3, ...) float
        ``(G, H, I) / 2``.
    p : list of three (...) float

    Returns
    -------
    list of three (...) float
    """
    out = []
    for i in range(3):
        row = _s(s, i, 0) * p[0]
        row += _s(s, i, 1) * p[1]
        row += _s(s, i, 2) * p[2]
        row += g[i]
        out.append(row)
    return out


def value(h: list[NDArray], g: NDArray, j: NDArray, p: list[NDArray]) -> NDArray:
    """``Q(p) = (S p + g + g).p + J`` from ``h = S p + g``."""
    q = (h[0] + g[0]) * p[0]
    q += (h[1] + g[1]) * p[1]
    q += (h[2] + g[2]) * p[2]
    q += j
    return q


def _times(s: NDArray, d: list[NDArray]) -> list[NDArray]:
    """``S d``, component by component."""
    out = []
    for i in range(3):
        row = _s(s, i, 0) * d[0]
        row += _s(s, i, 1) * d[1]
        row += _s(s, i, 2) * d[2]
        out.append(row)
    return out


def _box_segment(lo, hi, o, d, t_min, t_max) -> tuple[NDArray, NDArray]:
    """The range of t where rays are inside the boxes and their own range (slab test).

    ``1/0 = inf`` is used on purpose; ``0 * inf = NaN`` (an origin on a slab plane of
    an axis the ray runs parallel to) leaves the range unchanged through ``fmax`` and
    ``fmin``, which ignore NaN: the point test decides those rays.
    """
    enter = np.broadcast_to(np.asarray(t_min, dtype=o[0].dtype), np.shape(o[0] * d[0]))
    leave = np.asarray(t_max, dtype=o[0].dtype)
    for i in range(3):
        inverse = 1.0 / d[i]
        t1 = (lo[i] - o[i]) * inverse
        t2 = (hi[i] - o[i]) * inverse
        enter = np.fmax(enter, np.minimum(t1, t2))
        leave = np.fmin(leave, np.maximum(t1, t2))
    return enter, leave


def _along(o: list[NDArray], d: list[NDArray], t: NDArray) -> list[NDArray]:
    return [oi + t * di for oi, di in zip(o, d, strict=True)]


def intersect(
    object_from_world: NDArray,
    s: NDArray,
    g: NDArray,
    j: NDArray,
    lo: NDArray,
    hi: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on clipped quadrics, for every broadcast combination.

    Parameters
    ----------
    object_from_world : (..., 3, 4) float
        Maps from world space to each quadric's frame.
    s : (6, ...) float
        ``(A, B, C, D/2, E/2, F/2)`` of each quadric.
    g : (3, ...) float
        ``(G, H, I) / 2``.
    j : (...) float
        ``J``.
    lo, hi : (3, ...) float
        The clipping boxes' corners.
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Ray directions, any length (zero: no hit).
    t_min, t_max : (...) float or float
        Only roots with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The smallest root in range whose point is in the box; ``inf`` where none.

    Examples
    --------
    The unit sphere seen from z = 5, and the plane z = 0.5 (A..F = 0, a linear equation):

    >>> unit = np.eye(3, 4)[None]
    >>> box = np.full((3, 1), -1.0), np.full((3, 1), 1.0)
    >>> o, d = np.array([[0.0], [0.0], [5.0]]), np.array([[0.0], [0.0], [-1.0]])
    >>> sphere = np.array([[1.0], [1.0], [1.0], [0.0], [0.0], [0.0]])
    >>> intersect(unit, sphere, np.zeros((3, 1)), np.array([-1.0]), *box, o, d, 0.0, np.inf)
    array([4.])
    >>> plane = np.zeros((6, 1)), np.array([[0.0], [0.0], [0.5]]), np.array([-0.5])
    >>> intersect(unit, *plane, *box, o, d, 0.0, np.inf)  # 2 (0.5 z) - 0.5 = 0
    array([4.5])
    """
    o = vecmath.affine_rows(object_from_world, origins, translate=True)
    d = vecmath.affine_rows(object_from_world, directions, translate=False)
    return intersect_object(o, d, s, g, j, lo, hi, t_min, t_max)


def intersect_object(o, d, s, g, j, lo, hi, t_min, t_max) -> NDArray:
    """:func:`intersect` on rays already in the quadrics' frames: ``o``, ``d`` three rows each."""
    # Infinities and NaNs of degenerate lanes (see the module notes) fail every
    # comparison below: those lanes are misses.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        enter, leave = _box_segment(lo, hi, o, d, t_min, t_max)
        # A finite place to start (a ray that misses the box has no roots in it).
        t_start = np.where(np.isfinite(enter), enter, 0.0)
        t_stop = np.where(np.isfinite(leave), leave, t_start)
        s_d = _times(s, d)
        a = vecmath.dot(d, s_d)

        # Coefficients about the box entry or, for rays from outside the box, about
        # the parabola's vertex, kept in the box. beta(t) = beta(0) + a t, so the
        # vertex is at -beta(0) / a; beta(0) = o.S d + g.d may carry the rounding
        # of a far origin, which only moves the point a little along the ray. A ray
        # from inside (a spawned ray leaving the surface) keeps its own origin,
        # where Q is evaluated to the rounding its hit's error band allows for.
        beta = vecmath.dot(o, s_d)
        beta += vecmath.dot(g, d)
        t_vertex = np.clip(-beta / a, t_start, t_stop)
        outside = enter > t_min
        t_vertex = np.where(outside & np.isfinite(t_vertex), t_vertex, t_start)
        p = _along(o, d, t_vertex)
        h = half_gradient(s, g, p)
        beta = vecmath.dot(h, d)
        c = value(h, g, j, p)

        disc = beta * beta - a * c
        valid = disc >= 0
        q = np.sqrt(np.maximum(disc, 0.0, out=disc), out=disc)
        np.copysign(q, beta, out=q)
        q += beta
        np.negative(q, out=q)
        near = c / q
        far = q / a
        t = np.full(np.shape(near), np.inf, dtype=near.dtype)
        # The farther root first, so the nearer one overwrites it where both count.
        for root in (np.maximum(near, far), np.minimum(near, far)):
            ok = valid & _in_box(lo, hi, _along(p, d, root))
            t_root = t_vertex + root
            ok &= t_root > t_min
            ok &= t_root < t_max
            np.copyto(t, t_root, where=ok)
    return t


def _in_box(lo: NDArray, hi: NDArray, p: list[NDArray]) -> NDArray:
    inside = lo[0] <= p[0]
    for i in range(3):
        if i:
            inside &= lo[i] <= p[i]
        inside &= p[i] <= hi[i]
    return inside


def surface(
    world_from_object: NDArray,
    object_from_world: NDArray,
    s: NDArray,
    g: NDArray,
    j: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
) -> Surface:
    """Hit points, normals and error bands of rays on the quadrics they hit.

    Parameters
    ----------
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the quadric each ray hit.
    s, g, j : (6, N), (3, N), (N,) float
        Its coefficients, as :func:`intersect` takes them.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.

    Returns
    -------
    Surface
    """
    o = vecmath.affine_rows(object_from_world, origins, translate=True)
    d = vecmath.affine_rows(object_from_world, directions, translate=False)
    return surface_object(world_from_object, object_from_world, s, g, j, o, d, t)


def surface_object(world_from_object, object_from_world, s, g, j, o, d, t) -> Surface:
    """:func:`surface` given the rays in the quadrics' frames, ``o``, ``d`` three rows each."""
    dtype = t.dtype
    p = _along(o, d, t)
    p = _reproject(s, g, j, p)
    h = half_gradient(s, g, p)
    residual = np.abs(value(h, g, j, p))

    point = vecmath.transform_points(world_from_object, np.stack(p))
    # A normal is a covector: the gradient through the transpose of
    # object_from_world's linear part.
    normal, normal_length = vecmath.safe_normalize(
        vecmath.transpose_vectors(object_from_world, np.stack(h))
    )

    g3, g5, g12 = gamma(3, dtype), gamma(5, dtype), gamma(12, dtype)
    abs_p = [np.abs(pi) for pi in p]
    abs_h = half_gradient(np.abs(s), np.abs(g), abs_p)
    q_abs = value(abs_h, np.abs(g), np.abs(j), abs_p)
    # Mapping the point to world space: gamma_3 of the map's terms, along the normal.
    world_error = g3 * vecmath.transform_points(np.abs(world_from_object), np.stack(abs_p))
    along_normal = vecmath.dot(np.abs(normal), world_error)
    # A spawned origin mapped back to object space (gamma_3, and two more roundings
    # for the test's shifts along the ray) changes Q by up to 2 |h| . error.
    back_error = g5 * vecmath.transform_points(np.abs(object_from_world), np.abs(point))
    gradient_error = vecmath.dot(np.stack(abs_h), back_error)
    # Q / (2 |L^T h|) is the world distance along the normal of a point where Q is
    # off by Q (first order), as L^T h is half the world gradient's length.
    length = np.maximum(normal_length, np.finfo(dtype).tiny)
    off = (0.5 * (residual + 2 * g12 * q_abs) + gradient_error) / length
    band = 2.0 * (along_normal + off)
    # Where the gradient vanishes (an apex) the bound means nothing; keep it finite.
    band = np.minimum(band, np.finfo(dtype).max / 4)
    return Surface(point=point, normal=normal, band=band)


def _reproject(s: NDArray, g: NDArray, j: NDArray, p: list[NDArray]) -> list[NDArray]:
    """One Newton step along the gradient onto ``Q = 0``: ``p - Q grad / |grad|^2``.

    ``o' + t d'`` is off the surface by the rounding of a far origin's
    coordinates; the step takes that error away along the normal (the
    tangential part is harmless). It is skipped where the gradient vanishes or
    the step would move the point by more than ``2^-20`` of its largest
    coordinate (near a cone's apex first order does not hold): there the point
    stays where the ray put it, and the band counts its whole residual.
    """
    h = half_gradient(s, g, p)
    q = value(h, g, j, p)
    h2 = vecmath.dot(h, h)
    scale = np.maximum.reduce([np.abs(pi) for pi in p])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        step = 0.5 * q / h2  # grad = 2 h: p - Q (2h) / (4 |h|^2)
        small = (h2 > 0) & (np.abs(step) * np.sqrt(h2) <= 2.0**-20 * scale)
    step = np.where(small, step, 0.0)
    return [pi - step * hi for pi, hi in zip(p, h, strict=True)]

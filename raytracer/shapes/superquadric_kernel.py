"""Ray-superquadric intersection: a certified first-root search, vectorised over pairs.

The surface (contract section 9, POV-Ray's superellipsoid) is, in object space,

    (|x|^(2/e) + |y|^(2/e))^(e/n) + |z|^(2/n) = 1,        0 < e, n <= 4.

With ``a = 2/e`` and ``c = 2/n`` its left side is ``G^c``, where

    q(x, y) = (|x|^a + |y|^a)^(1/a),        G(x, y, z) = (q^c + |z|^c)^(1/c),

and the function every test here evaluates is ``lG = log G``. ``G`` is the gauge of the
solid (``G(s p) = s G(p)`` for ``s > 0``), so ``lG`` is well scaled: it is ``log s``
along every line through the centre, about the distance to the surface over the
distance from the centre near it, and it needs no power of a coordinate (which under-
or overflows for ``a, c`` up to 20, exponents down to 0.1). It is computed from
``log |x|, log |y|, log |z|`` by two stable log-sum-exp steps (:func:`log_norm`) to
within ``ERROR_LOG_GAUGE`` of the exact ``log G`` of the floating-point point near the
surface. ``G >= max(|x|, |y|, |z|)``: the solid lies in the box ``[-1, 1]^3``.

Method, for every (primitive, ray) pair at once (Python loops only over steps):

1. The ray ``o' + t d'`` in object space (``d'`` not unit: ``t`` stays the world
   distance) is clipped by the slab test to the box (grown by ``BOX_MARGIN``) and to
   the ray's range; a line whose closest point to the centre lies beyond the
   support plane of the solid's convex hull there is dropped (:func:`misses_hull`).
2. The span is cut where the ray crosses the planes ``x = 0``, ``y = 0``, ``z = 0``:
   on each piece the ray stays in one octant, ``|x|, |y|, |z|`` are affine in ``t``,
   and ``G`` is non-decreasing in each of them. For the mixed classes (below) each
   octant piece is cut again at the extremum of ``q(t)`` (in closed form), so that
   ``q`` is monotone on every piece (:func:`pieces`: at most eight).
3. A depth-first search over dyadic halvings of the pieces, in ray order, finds the
   first interval ``[ta, tb]`` that certainly holds the first root, or proves there is
   none; a sign change means ``lG < 0`` (inside) at one end only. Certificates
   (:func:`_classify`):

   * monotone pieces (``|x|, |y|, |z|`` all rising, or all falling; or, in the mixed
     classes, ``q`` and ``|z|``): ``G`` is monotone, so a sign change holds exactly one
     root and no sign change none;
   * ``e, n <= 2``: ``G`` is convex (a nested norm): a sign change holds one root, two
     inside ends none, two outside ends none if the ends' tangents meet above 1 (and
     none on the rest of the line where ``G`` rises from an outside point);
     ``e, n >= 2``: ``G`` is concave on an octant (reverse Minkowski): the mirror
     rules. A sign change counts only if ``lG`` at ``tb`` is further from 0 than its
     rounding (:func:`_noise`): an end on the surface (where a ray leaves the solid
     through a plane crossing) has no sign, and the node may hold two roots;
   * the mixed exponents: for ``e > 2 > n`` ``q`` is concave on an octant and ``G``
     convex in ``(q, |z|)``, so ``G`` is at least that of ``(chord of q, |z|)``, a
     convex function of t bounded below by its tangents, and at most that of
     ``(min of q's end tangents, |z|)``, whose largest value is at an end or the
     kink (:func:`_kink_bound`); for ``e < 2 < n`` the same with the roles swapped;
   * for a sign change in the mixed classes, strict monotony: by Euler's identity
     ``d lG/dt = sum_i w_i s_i / |x_i|`` (weights ``w_i >= 0`` summing to 1, ``s_i`` the
     slopes of ``|x_i|``), each term bounded over the box of the node's logs
     (:func:`_certified_monotone`);
   * corners: ``G`` at the node's low corner ``(min |x|, min |y|, min |z|)`` at least 1
     means outside all along, at the high corner below 1 inside all along.

   Anything else is halved (split ``2^WIDE_BITS`` ways at once when few pairs are
   left, so the last steps of a search, which hold few pairs, are fewer), down to
   ``2^-LEVELS`` of a piece or the resolution of ``t``, where a sign change counts as
   the root's interval and none as no root: the rays that reach that depth graze the
   surface there, and a double root may count as either (the contract allows it).
4. The interval is narrowed by Newton's method on ``lG`` safeguarded by bisection
   (:func:`polish`), from the root of the cubic through both ends' values and
   slopes; a step must point into the interval from the side it starts on, land in
   it and halve the step before last, or the midpoint is taken. It stops when a step
   is below the resolution ``TOLERANCE_ULPS eps (|o'| / |d'| + |t|)`` or below the
   evaluation's noise over the slope, or when the last two steps converge fast enough
   (quadratically) that the next would be below a quarter of the resolution.

Guarantee and error bound: no pair is sampled with a fixed step, so no piece of the
surface, however thin (the spikes and creases of exponents above 2, the edges of small
ones), is stepped over. A reported ``t`` is within
``error = TOLERANCE_ULPS eps (|o'| / |d'| + |t|) + ERROR_LOG_GAUGE u / |d lG/dt|`` of a
root of the exact ``lG``, and no root of the computed ``lG`` comes before it, except
within ``2^-LEVELS`` of a piece where every certificate failed down to the leaves (a
ray tangent to the surface there); the point ``o' + t d'`` then has
``|lG| <= 2 ERROR_LOG_GAUGE u + 2 TOLERANCE_ULPS eps |d lG/dt| (|o'| / |d'| + |t|)``
(``tests/shapes/superquadric/test_robustness.py`` checks it with mpmath). A root counts only
if ``t_min < t - error`` and ``t + error < t_max``: one within its error of an end of
the range may lie on either side (a shadow ray cast from a light towards a point ends
within rounding of the point's own surface). ``MAX_STEPS`` bounds the search in any
case (a pair still open then is a miss).

Arrays: one entry per (primitive, ray) pair, flattened (``intersect`` reshapes);
floats in the inputs' dtype (float64 or float32) throughout.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma

# Bound on |computed log G - exact log G| near the surface, in units of u: the logs
# of the coordinates (1 ulp each of values below log 4 in size where they matter),
# two log-sum-exp steps (a few roundings each); the tests measure it below 8 u.
ERROR_LOG_GAUGE = 32
# Newton stops when its step is below this many ulps (of 1) of the point's size along t.
TOLERANCE_ULPS = 4
# The search halves a piece at most this many times (by dtype).
LEVELS = {np.dtype(np.float64): 40, np.dtype(np.float32): 20}
MAX_STEPS = 2000  # search steps; only pathological pairs come near it
MAX_NEWTON = 120  # Newton-or-bisection steps: twice the bisections to the tolerance
# The span is clipped to the box grown by this much: the solid touches the box's faces
# (exponents near 0 make it flat there), so the rounded entry point of a ray into
# [-1, 1]^3 may evaluate inside; at 1 + BOX_MARGIN every point is outside by far more
# than the rounding (G >= max |x_i|), and no root is lost (none lies beyond 1).
BOX_MARGIN = 2.0**-16
# Classes of exponents, by which certificates hold (see the module notes).
CONVEX, CONCAVE, Q_CONVEX, Q_CONCAVE = 0, 1, 2, 3


def exponents(e: NDArray, n: NDArray) -> tuple[NDArray, NDArray]:
    """The powers ``a = 2/e`` (on x and y) and ``c = 2/n`` (on z and q) of the surface."""
    return 2.0 / np.asarray(e), 2.0 / np.asarray(n)


def exponent_class(a: NDArray, c: NDArray) -> NDArray:
    """``CONVEX`` (e, n <= 2), ``CONCAVE`` (e, n >= 2), ``Q_CONVEX`` (e < 2 < n), ``Q_CONCAVE``.

    Examples
    --------
    >>> exponent_class(*exponents(np.array([1.0, 3.0, 1.0, 3.0]), np.array([1.0, 3.0, 3.0, 1.0])))
    array([0, 1, 2, 3])
    """
    both_up, both_down = (a >= 1) & (c >= 1), (a <= 1) & (c <= 1)
    mixed = np.where(a > 1, Q_CONVEX, Q_CONCAVE)
    return np.where(both_up, CONVEX, np.where(both_down, CONCAVE, mixed)).astype(np.int64)


# --------------------------------------------------------------------------------------
# log G and its pieces


def log_norm(l1: NDArray, l2: NDArray, p: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """``log ||(e^l1, e^l2)||_p`` by a stable log-sum-exp, and its two pieces.

    Returns
    -------
    value : array
        ``max(l1, l2) + log(1 + exp(-p |l1 - l2|)) / p``.
    diff : array
        ``l1 - l2``.
    share : array
        ``exp(-p |l1 - l2|)``, in ``[0, 1]``: the smaller term over the larger.

    Examples
    --------
    >>> v, _, _ = log_norm(np.log([3.0]), np.log([4.0]), np.array([2.0]))
    >>> round(float(np.exp(v)[0]), 12)
    5.0
    """
    diff = l1 - l2
    share = np.exp(-p * np.abs(diff))
    # log(1 + s) rather than log1p: s <= 1, and its absolute error (1 ulp of 1) is all
    # the value can use; log1p costs twice as much.
    return np.maximum(l1, l2) + np.log(1.0 + share) / p, diff, share


def log_gauge(lx, ly, lz, a, c):
    """``log q`` and ``log G`` from the logs of ``|x|, |y|, |z|``; see the module notes.

    Returns
    -------
    lq, lg : arrays
    parts : tuple
        ``(diff_xy, share_xy, diff_qz, share_qz)`` of the two log-sum-exp steps, from
        which the weights of the derivative follow.

    Examples
    --------
    The unit sphere (e = n = 1) at (0.6, 0, 0.8), with a log floor for the zero:

    >>> l = np.log([0.6, 1e-300, 0.8])
    >>> lq, lg, _ = log_gauge(l[0], l[1], l[2], 2.0, 2.0)
    >>> round(float(np.exp(lg)), 12)
    1.0
    """
    lq, dxy, sxy = log_norm(lx, ly, a)
    lg, dqz, sqz = log_norm(lq, lz, c)
    return lq, lg, (dxy, sxy, dqz, sqz)


def log_dual_norm(l1, l2, p):
    """``log ||(e^l1, e^l2)||_p*``, ``p*`` the Hoelder conjugate of ``max(p, 1)``.

    The support function of ``||(|x|, |y|)||_p <= 1`` is that norm of the direction
    (for ``p < 1`` the set is a star whose hull is the diamond: ``p* = inf``, the max).

    Examples
    --------
    >>> round(float(np.exp(log_dual_norm(np.log(3.0), np.log(4.0), 2.0))), 12)
    5.0
    """
    p = np.maximum(p, 1.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        conj = p / (p - 1.0)
        tail = np.log(1.0 + np.exp(-conj * np.abs(l1 - l2))) / conj
    return np.maximum(l1, l2) + np.where(p > 1.0, tail, 0.0)


def _abs_logs(o, d, t, floor):
    """Signed coordinates of ``o + t d`` and the logs of their sizes (floored at ``floor``)."""
    x = [oi + t * di for oi, di in zip(o, d, strict=True)]
    return x, [np.log(np.maximum(np.abs(xi), floor)) for xi in x]


def _evaluate(o, d, t, a, c, floor):
    """What the search and Newton's method use of the points ``o + t d``.

    Returns
    -------
    tuple
        The coordinates (3), the logs of their sizes (3), ``lG``, ``log q``, ``w_q``,
        ``(d lq / d|x|, d lq / d|y|)`` and ``d lG / d|z|``. With the slopes ``s_i`` of
        ``|x_i|``: ``d lq/dt = sum_xy (d lq / d|x_i|) s_i`` and
        ``d lG/dt = w_q d lq/dt + (d lG / d|z|) s_z``; the weights are Euler's
        ``w_q = (q/G)^c``, ``w_z = (|z|/G)^c`` (summing to 1), and within ``q``
        ``(|x|/q)^a``, ``(|y|/q)^a``.
    """
    x, logs = _abs_logs(o, d, t, floor)
    lq, lg, (dxy, sxy, dqz, sqz) = log_gauge(*logs, a, c)
    inv_xy, inv_qz = 1.0 / (1.0 + sxy), 1.0 / (1.0 + sqz)
    big_x, big_q = dxy >= 0, dqz >= 0
    share_x = np.where(big_x, inv_xy, sxy * inv_xy)
    share_y = np.where(big_x, sxy * inv_xy, inv_xy)
    wq = np.where(big_q, inv_qz, sqz * inv_qz)
    wz = np.where(big_q, sqz * inv_qz, inv_qz)
    size = [np.maximum(np.abs(v), floor) for v in x]
    dq = (share_x / size[0], share_y / size[1])
    return x, logs, lg, lq, wq, dq, wz / size[2]


def _end_slope(e, s):
    """``d lG/dt`` at points given by :func:`_evaluate`'s results ``e``, slopes ``s``."""
    return e[4] * (e[5][0] * s[0] + e[5][1] * s[1]) + e[6] * s[2]


# --------------------------------------------------------------------------------------
# Steps 1-2: the span in the box, and its pieces


def box_span(o, d, t_min, t_max):
    """The part of each ray's range in the (grown) box: ``(lo, hi)``, empty if ``lo >= hi``."""
    lo = np.array(t_min, dtype=d[0].dtype, copy=True)
    hi = np.array(t_max, dtype=d[0].dtype, copy=True)
    side = 1.0 + BOX_MARGIN
    with np.errstate(divide="ignore", invalid="ignore"):
        for oi, di in zip(o, d, strict=True):
            inv = 1.0 / di
            t1, t2 = (-side - oi) * inv, (side - oi) * inv
            near, far = np.minimum(t1, t2), np.maximum(t1, t2)
            # A ray parallel to a slab is in it all along or never: (0 * inf is NaN.)
            parallel = di == 0
            inside = np.abs(oi) <= side
            near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
            far = np.where(parallel, np.where(inside, np.inf, -np.inf), far)
            np.maximum(lo, near, out=lo)
            np.minimum(hi, far, out=hi)
    return lo, hi


def misses_hull(o, d, a, c) -> NDArray:
    """Whether each ray's line misses the solid's convex hull, by one separating plane.

    The plane through the line's closest point to the centre, ``w = o - (o.d / d.d) d``,
    normal to ``w``: every point of the line has ``w . x = |w|^2``, every point of the
    solid ``w . x <= h(w)``, its support function (:func:`log_dual_norm`, nested).
    Exact for the sphere; elsewhere it drops the rays that pass well clear.
    """
    dtype = d[0].dtype
    eps = float(np.finfo(dtype).eps)
    floor = np.finfo(dtype).tiny
    along = vecmath.dot(o, d) / vecmath.dot(d, d)
    w = [oi - along * di for oi, di in zip(o, d, strict=True)]
    logs = [np.log(np.maximum(np.abs(wi), floor)) for wi in w]
    h = np.exp(log_dual_norm(log_dual_norm(logs[0], logs[1], a), logs[2], c))
    # A margin well above the rounding of both sides.
    return vecmath.dot(w, w) > h * (1 + 64 * eps) + floor


def pieces(o, d, lo, hi, a, cls) -> NDArray:
    """``(9, M)`` piece boundaries, in order: ``lo``, the cuts, ``hi``.

    The cuts are the crossings of the planes ``x = 0``, ``y = 0``, ``z = 0`` and, for
    the mixed classes, the extremum of ``q`` in each octant the ray passes (where
    ``|x|, |y|`` move apart: ``d q/dt = 0`` at ``|x| / |y| = (-s_y / s_x)^(1 / (a - 1))``,
    ``s`` their slopes), so that ``q`` is monotone on every piece. Cuts outside
    ``(lo, hi)``, or of rays parallel to a plane, are put at ``hi``: the empty pieces
    come last.
    """
    planes = []
    for oi, di in zip(o, d, strict=True):
        tc = -oi / di
        planes.append(np.where((tc > lo) & (tc < hi), tc, hi))
    cuts = np.sort(np.stack(planes), axis=0)
    bounds = np.concatenate([lo[None], cuts, hi[None]])  # the octant pieces
    extrema = np.broadcast_to(hi, (4, hi.size)).copy()
    mixed = np.flatnonzero(cls >= Q_CONVEX)
    if mixed.size:
        ox, oy, dx, dy = o[0][mixed], o[1][mixed], d[0][mixed], d[1][mixed]
        power = a[mixed] - 1.0
        for j in range(4):
            p0, p1 = bounds[j, mixed], bounds[j + 1, mixed]
            mid = 0.5 * (p0 + p1)
            sx, sy = np.sign(ox + mid * dx), np.sign(oy + mid * dy)
            vx, vy = sx * dx, sy * dy  # slopes of |x|, |y|
            ratio = np.exp(np.log(-vy / vx) / power)
            t_star = (ratio * sy * oy - sx * ox) / (vx - ratio * vy)
            inside = (vx * vy < 0) & (t_star > p0) & (t_star < p1)
            extrema[j, mixed] = np.where(inside, t_star, hi[mixed])
    cuts = np.sort(np.concatenate([cuts, extrema]), axis=0)
    return np.concatenate([lo[None], cuts, hi[None]])


def _slopes(o, d, p0, p1):
    """Slopes of ``|x_i|`` on pieces ``[p0, p1]``: the octant's sign, from the middle."""
    mid = 0.5 * (p0 + p1)
    return [np.sign(oi + mid * di) * di for oi, di in zip(o, d, strict=True)]


# --------------------------------------------------------------------------------------
# Step 3: the certificates


def _tangent_bounds(fa, fb, da, db, width):
    """Bounds on a convex (``below``) or concave (``above``) function on a node.

    The function is ``exp`` of ``fa``, ``fb`` at the ends, with log-derivatives ``da``,
    ``db``. A convex one lies above its tangents: on the node it is at least their
    crossing's height where the slopes have opposite signs, else at least the lower
    end; a concave one is at most the same. NaN where the inputs say nothing.
    """
    ga, gb = np.exp(fa), np.exp(fb)
    sa, sb = ga * da, gb * db
    s = (gb - ga - sb * width) / (sa - sb)
    crossing = ga + sa * np.minimum(np.maximum(s, 0.0), width)
    below = np.where(sa >= 0, ga, np.where(sb <= 0, gb, crossing))
    above = np.where(sa <= 0, ga, np.where(sb >= 0, gb, crossing))
    return below, above


def _kink_bound(qa, qb, dlq_a, dlq_b, za, slope_z, width, c, convex_q):
    """``lG`` at the kink of ``max`` (convex ``q``) or ``min`` (concave) of q's end tangents.

    With ``q`` replaced by that piecewise affine function, ``G = ||(q, |z|)||_c`` is
    concave (``c <= 1``) or convex (``c >= 1``) on each of its two pieces, so its
    extreme on the node is at an end or at the kink: this value, with the ends', bounds
    ``G`` below (convex ``q``, ``c <= 1``) or above (concave ``q``, ``c >= 1``). NaN
    where the tangents say nothing (or cross below zero).
    """
    sa, sb = qa * dlq_a, qb * dlq_b
    s = np.minimum(np.maximum((qb - qa - sb * width) / (sa - sb), 0.0), width)
    left, right = qa + sa * s, qb + sb * (s - width)
    q = np.where(convex_q, np.maximum(left, right), np.minimum(left, right))
    z = np.abs(za) + slope_z * s
    floor = np.finfo(qa.dtype).tiny
    value = log_norm(np.log(np.maximum(q, floor)), np.log(np.maximum(z, floor)), c)[0]
    return np.where(q > 0, value, np.nan)


def _log_logistic(v):
    """``log(1 / (1 + exp(-v)))``, stably."""
    return -(np.maximum(-v, 0.0) + np.log(1.0 + np.exp(-np.abs(v))))


def _share_over_self(l_self, l_other, p):
    """``log((e^l_self / ||(e^l_self, e^l_other)||_p)^p / e^l_self)``: a weight over its x.

    ``= log sigma(p (l_self - l_other)) - l_self``, decreasing in ``l_other``; in
    ``l_self`` decreasing for ``p <= 1`` and concave for ``p > 1`` (its derivative is
    ``p (1 - sigma) - 1``), with its top at ``l_self = l_other + log(p - 1) / p``.
    """
    return _log_logistic(p * (l_self - l_other)) - l_self


def _share_bounds(lo_self, hi_self, lo_other, hi_other, p):
    """Bounds of :func:`_share_over_self` over a box of its two arguments."""
    low = np.minimum(_share_over_self(lo_self, hi_other, p), _share_over_self(hi_self, hi_other, p))
    top = lo_other + np.log(np.maximum(p - 1.0, 0.0)) / p
    top = np.minimum(np.maximum(np.where(p > 1.0, top, lo_self), lo_self), hi_self)
    return low, _share_over_self(top, lo_other, p)


def _certified_monotone(la, lb, slope, a, c):
    """Whether ``lG`` is strictly monotone on nodes, from bounds of its derivative.

    ``d lG/dt = sum_i T_i`` with ``T_i = s_i w_i / X_i`` (``X_i = |x_i|``, ``s_i`` its
    slope, ``w_i`` the Euler weights), and in logs
    ``log |T_x| = log |s_x| + log sigma(c (lq - lz)) + [log sigma(a (lx - ly)) - lx]``,
    ``log |T_z| = log |s_z| + [log sigma(c (lz - lq)) - lz]`` (``T_y`` as ``T_x``).
    Each bracket is bounded over the box of the logs on the node (the ends' logs bound
    them, the ``X_i`` being monotone) by :func:`_share_bounds`, which keeps the growth
    of ``X^(a - 1)`` near a crossing of a plane that a bound on ``w`` times one on
    ``1 / X`` would lose to 0 times infinity. The node is monotone where the rising
    terms' lower bounds outweigh the falling terms' upper bounds, or the reverse.

    Returns
    -------
    monotone : bool array
    lq_lo, lq_hi, lo, hi : arrays
        ``log q`` at the low and high corners, and the logs' bounds (for the corners).
    """
    lo = [np.minimum(u, v) for u, v in zip(la, lb, strict=True)]
    hi = [np.maximum(u, v) for u, v in zip(la, lb, strict=True)]
    lq_lo = log_norm(lo[0], lo[1], a)[0]
    lq_hi = log_norm(hi[0], hi[1], a)[0]
    q_lo, q_hi = _log_logistic(c * (lq_lo - hi[2])), _log_logistic(c * (lq_hi - lo[2]))
    x_lo, x_hi = _share_bounds(lo[0], hi[0], lo[1], hi[1], a)
    y_lo, y_hi = _share_bounds(lo[1], hi[1], lo[0], hi[0], a)
    z_lo, z_hi = _share_bounds(lo[2], hi[2], lq_lo, lq_hi, c)
    bounds = ((q_lo + x_lo, q_hi + x_hi), (q_lo + y_lo, q_hi + y_hi), (z_lo, z_hi))
    rise_lo = rise_hi = fall_lo = fall_hi = 0.0
    for s, (low, high) in zip(slope, bounds, strict=True):
        size = np.abs(s)
        t_lo, t_hi = size * np.exp(low), size * np.exp(high)
        rising = s > 0
        rise_lo = rise_lo + np.where(rising, t_lo, 0.0)
        rise_hi = rise_hi + np.where(rising, t_hi, 0.0)
        fall_lo = fall_lo + np.where(rising, 0.0, t_lo)
        fall_hi = fall_hi + np.where(rising, 0.0, t_hi)
    # NaN certifies nothing.
    monotone = (rise_lo > fall_hi) | (fall_lo > rise_hi)
    return monotone, lq_lo, lq_hi, lo, hi


# --------------------------------------------------------------------------------------
# Step 3: the search


def _noise(e, reach):
    """How far from 0 ``lG`` at points ``e`` (:func:`_evaluate`) may be by rounding alone.

    The evaluation's ``ERROR_LOG_GAUGE u``, and the point's own: each coordinate
    ``o_i + t d_i`` is two roundings of terms of size ``reach_i = |o_i| + |t d_i|``,
    which moves ``lG`` by at most ``sum_i |d lG / d x_i| 2 u reach_i``.
    """
    u = float(np.finfo(e[2].dtype).eps) / 2
    wq, dq, dz = e[4], e[5], e[6]
    moved = wq * (dq[0] * reach[0] + dq[1] * reach[1]) + dz * reach[2]
    return ERROR_LOG_GAUGE * u + 2 * u * moved


def _classify(ea, eb, ta, tb, s, qdir, cls, a, c, level, t_scale, leaf, reach):
    """Sort nodes ``[ta, tb]`` into those that hold the first root, none, or may.

    Parameters
    ----------
    ea, eb : tuple
        :func:`_evaluate`'s results at the two ends.
    ta, tb : (N,) float
    s : list of three (N,) float
        The slopes of ``|x_i|`` on each node's piece.
    reach : list of three (N,) float
        ``|o_i| + |tb d_i|``: the size of the terms of tb's coordinates (:func:`_noise`).
    qdir : (N,) float
        The sign of the slope of ``q`` on the piece (mixed classes, where it is one).
    cls, level : (N,) int
        The exponents' class; the node's depth.
    a, c, t_scale : (N,) float
        The powers; the size of t (for the leaves).
    leaf : (int, float)
        The deepest level, and the tolerance in units of ``t_scale``.

    Returns
    -------
    found, skip, gone : (N,) bool
        The node certainly holds the first root (if none comes before); certainly
        holds none; no root is left on the rest of the line. Neither: halve it.
    """
    fa, fb = ea[2], eb[2]
    inside = fa < 0
    change = inside != (fb < 0)
    mono = ((s[0] >= 0) & (s[1] >= 0) & (s[2] >= 0)) | ((s[0] <= 0) & (s[1] <= 0) & (s[2] <= 0))
    # On a piece of a mixed class q is monotone: where q and |z| go the same way, so G.
    same = ((qdir >= 0) & (s[2] >= 0)) | ((qdir <= 0) & (s[2] <= 0))
    mono |= (cls >= Q_CONVEX) & same
    # The rules that need nothing more: monotone pieces; a sign change of a convex or
    # concave G, if lG at tb is clear of its rounding (an end on the surface, as where
    # a ray leaves a convex solid through a plane crossing, has no sign: the node may
    # hold two roots); two ends inside a convex one, outside a concave one.
    found = change & (mono | ((cls <= CONCAVE) & (np.abs(fb) > _noise(eb, reach))))
    skip = ~change & (mono | ((cls == CONVEX) & inside) | ((cls == CONCAVE) & ~inside))
    gone = np.zeros_like(found)
    u = np.flatnonzero(~(found | skip))
    if u.size:

        def sub(v):
            return [w[u] for w in v] if isinstance(v, list | tuple) else v[u]

        found[u], skip[u], gone[u] = _bounds(
            [sub(v) for v in ea], [sub(v) for v in eb], ta[u], tb[u],
            sub(s), cls[u], a[u], c[u], level[u], t_scale[u], leaf,
        )  # fmt: skip
    return found, skip, gone


def _bounds(ea, eb, ta, tb, s, cls, a, c, level, t_scale, leaf):
    """:func:`_classify` for the nodes its plain rules left open: bounds, certificates."""
    xa, la, fa, lqa, wqa, dqa, dza = ea
    _, lb, fb, lqb, wqb, dqb, dzb = eb
    width = tb - ta
    inside = fa < 0
    change = inside != (fb < 0)
    mixed = cls >= Q_CONVEX
    # Slopes along t: of log q, and of log G (convex, concave) or of log G with q
    # replaced by its chord (mixed).
    dlq_a = dqa[0] * s[0] + dqa[1] * s[1]
    dlq_b = dqb[0] * s[0] + dqb[1] * s[1]
    # The chord's slope over q at each end: (q_b - q_a) / (width q_a), and at b.
    chord_a, chord_b = np.expm1(lqb - lqa) / width, -np.expm1(lqa - lqb) / width
    da = np.where(mixed, chord_a, dlq_a) * wqa + dza * s[2]
    db = np.where(mixed, chord_b, dlq_b) * wqb + dzb * s[2]
    below, above = _tangent_bounds(fa, fb, da, db, width)
    outside_both, inside_both = ~change & ~inside, ~change & inside
    clear = outside_both & ((cls == CONVEX) | (cls == Q_CONCAVE)) & (below >= 1)
    clear |= inside_both & ((cls == CONCAVE) | (cls == Q_CONVEX)) & (above < 1)
    k = np.flatnonzero((outside_both & (cls == Q_CONVEX)) | (inside_both & (cls == Q_CONCAVE)))
    if k.size:
        convex_q = cls[k] == Q_CONVEX
        qa, qb = np.exp(lqa[k]), np.exp(lqb[k])
        kink = _kink_bound(qa, qb, dlq_a[k], dlq_b[k], xa[2][k], s[2][k], width[k], c[k], convex_q)
        clear[k] |= np.where(convex_q, kink >= 0, kink < 0)
    # Convex and outside, going up: G can only grow from here on (the whole line).
    gone = outside_both & (cls == CONVEX) & (da >= 0)
    skip = clear & ~gone
    found = np.zeros_like(skip)
    o = np.flatnonzero(~(skip | gone))
    if o.size:
        monotone, lq_lo, lq_hi, lo, hi = _certified_monotone(
            [v[o] for v in la], [v[o] for v in lb], [v[o] for v in s], a[o], c[o]
        )
        out = ~inside[o]
        # The corner on the side of both ends: the low one when both are outside.
        corner = log_norm(np.where(out, lq_lo, lq_hi), np.where(out, lo[2], hi[2]), c[o])[0]
        flat = ~change[o] & np.where(out, corner >= 0, corner < 0)
        levels, tol = leaf
        bottom = (level[o] >= levels) | (width[o] <= tol * t_scale[o])
        found[o] = change[o] & (monotone | bottom)
        skip[o] = ~change[o] & (flat | monotone | bottom)
    return found, skip, gone


class _Lanes:
    """The open (pair, node) states of the search, compacted as pairs finish.

    ``f`` holds per-pair floats as rows: the ray (6), the powers (2), the pieces'
    bounds (9), the current piece's ends (2), the slopes of ``|x_i|`` on it (3) and the
    sign of the slope of ``q`` (1), the size of t (1), and what is known at the node's
    left end ``ta`` (:func:`_evaluate`'s results, 11 rows). ``n`` holds integers: the
    pair's index, the piece, the level ``k`` and the node's index ``i`` at that level
    (the node is ``[i, i + 1] 2^-k`` of the piece), and the exponents' class.
    """

    ORIGIN, DIR, A, C, P, PIECE, SLOPE, QDIR, SIZE = 0, 3, 6, 7, 8, 17, 19, 22, 23
    XA, LA, FA, QA, WA, DQA, DZA = 24, 27, 30, 31, 32, 33, 35
    ROWS = 36
    PIECES = 8
    # Where _evaluate's results go, in its order.
    POINT = (XA, LA, FA, QA, WA, DQA, DZA)
    PAIR, PIECE_NO, LEVEL, INDEX, CLASS = range(5)

    def __init__(self, f: NDArray, n: NDArray) -> None:
        self.f, self.n = f, n

    def rows(self, start: int, count: int = 3) -> list[NDArray]:
        return list(self.f[start : start + count])

    def end_a(self, which=slice(None)) -> tuple:
        """What is known at the nodes' left ends, in :func:`_evaluate`'s form."""
        f = self.f[:, which]
        return (
            list(f[self.XA : self.XA + 3]), list(f[self.LA : self.LA + 3]), f[self.FA],
            f[self.QA], f[self.WA], list(f[self.DQA : self.DQA + 2]), f[self.DZA],
        )  # fmt: skip

    def store(self, point, where=None, which=None) -> None:
        """Put an :func:`_evaluate` result in the ``ta`` rows (where ``where``, or at ``which``)."""
        for row, value in zip(self.POINT, point, strict=True):
            values = value if isinstance(value, list | tuple) else [value]
            for q, v in enumerate(values):
                if which is not None:
                    self.f[row + q, which] = v
                elif where is None:
                    self.f[row + q] = v
                else:
                    np.copyto(self.f[row + q], v, where=where)

    def enter_pieces(self, which: NDArray) -> None:
        """Set the current piece's ends and slopes from its number, for lanes ``which``."""
        f, j = self.f, self.n[self.PIECE_NO, which]
        p0 = f[self.P + j, which]
        p1 = f[self.P + 1 + j, which]
        f[self.PIECE, which], f[self.PIECE + 1, which] = p0, p1
        o = [f[self.ORIGIN + q, which] for q in range(3)]
        d = [f[self.DIR + q, which] for q in range(3)]
        for q, s in enumerate(_slopes(o, d, p0, p1)):
            f[self.SLOPE + q, which] = s

    def keep(self, which: NDArray) -> None:
        self.f, self.n = self.f[:, which], self.n[:, which]


def _t_at(p0, p1, numerator, level):
    """The point ``numerator 2^-level`` of the way along pieces ``[p0, p1]``.

    The one formula for every node end, so that a node's right end and the next one's
    left end are the same float, and what was computed at one is the other's.
    """
    # (numerator < 2^LEVELS is exact in the dtype; an int64 times a float32 would not
    # stay float32.)
    frac = numerator.astype(p0.dtype) * np.ldexp(np.ones((), p0.dtype), -level)
    return np.where(frac >= 1, p1, np.where(numerator == 0, p0, p0 + frac * (p1 - p0)))


def _node_ends(lanes: _Lanes):
    f, n = lanes.f, lanes.n
    p0, p1 = f[_Lanes.PIECE], f[_Lanes.PIECE + 1]
    k, i = n[_Lanes.LEVEL], n[_Lanes.INDEX]
    return _t_at(p0, p1, i, k), _t_at(p0, p1, i + 1, k)


def first_root_brackets(o, d, a, c, lo, hi):
    """The interval of each pair's first root on ``[lo, hi]``, by the certified search.

    Parameters
    ----------
    o, d : list of three (M,) float arrays
        The rays in object space.
    a, c : (M,) float
        The powers of each pair's surface.
    lo, hi : (M,) float
        The spans (``lo < hi``).

    Returns
    -------
    pair : (K,) intp
        The pairs that have a root.
    ta, tb, fa, fb, da, db : (K,) float
        Their intervals, ``lG`` at both ends (opposite signs as ``lG < 0`` says) and
        its slopes there.
    """
    dtype = d[0].dtype
    floor = np.finfo(dtype).tiny
    m = lo.size
    lanes = _Lanes(np.empty((_Lanes.ROWS, m), dtype=dtype), np.zeros((5, m), dtype=np.int64))
    f = lanes.f
    f[_Lanes.ORIGIN : _Lanes.ORIGIN + 3] = o
    f[_Lanes.DIR : _Lanes.DIR + 3] = d
    f[_Lanes.A], f[_Lanes.C] = a, c
    cls = exponent_class(a, c)
    f[_Lanes.P : _Lanes.P + _Lanes.PIECES + 1] = pieces(o, d, lo, hi, a, cls)
    # The resolution of t from the origin's own size: below it a node is a leaf.
    f[_Lanes.SIZE] = np.maximum.reduce([np.abs(v) for v in o]) / np.maximum.reduce(
        [np.abs(v) for v in d]
    )
    lanes.store(_evaluate(o, d, lo, a, c, floor))
    lanes.n[_Lanes.PAIR] = np.arange(m)
    lanes.n[_Lanes.CLASS] = cls
    lanes.enter_pieces(np.arange(m))
    levels = LEVELS[np.dtype(dtype)]
    leaf = (levels, TOLERANCE_ULPS * float(np.finfo(dtype).eps))

    out: list[tuple] = []
    for _ in range(MAX_STEPS):
        if lanes.n.shape[1] == 0:
            break
        f, n = lanes.f, lanes.n
        ta, tb = _node_ends(lanes)
        o_, d_, a_, c_ = lanes.rows(_Lanes.ORIGIN), lanes.rows(_Lanes.DIR), f[6], f[7]
        eb = _evaluate(o_, d_, tb, a_, c_, floor)
        ea = lanes.end_a()
        # The sign of q's slope on a piece, from its ends at its first node.
        np.copyto(f[_Lanes.QDIR], np.sign(eb[3] - ea[3]), where=n[_Lanes.LEVEL] == 0)
        t_scale = f[_Lanes.SIZE] + np.maximum(np.abs(ta), np.abs(tb))
        s = lanes.rows(_Lanes.SLOPE)
        cls, level = n[_Lanes.CLASS], n[_Lanes.LEVEL]
        reach = [np.abs(oi) + np.abs(tb * di) for oi, di in zip(o_, d_, strict=True)]
        found, skip, gone = _classify(
            ea, eb, ta, tb, s, f[_Lanes.QDIR], cls, a_, c_, level, t_scale, leaf, reach
        )
        descend = ~(found | skip | gone)
        fa, fb = ea[2], eb[2]
        if found.any():
            w = np.flatnonzero(found)
            sw = [v[w] for v in s]
            slopes = [_end_slope([_take(v, w) for v in e], sw) for e in (ea, eb)]
            out.append((n[_Lanes.PAIR, w], ta[w], tb[w], fa[w], fb[w], *slopes))
        wide = np.flatnonzero(descend & (level + WIDE_BITS <= levels))
        if 0 < wide.size <= WIDE_LANES:
            # Few lanes left to halve: look at 2^WIDE_BITS children at once instead.
            fw, sw, gw, into, bracket = _expand(lanes, wide, leaf, floor)
            found[wide], skip[wide], gone[wide], descend[wide] = fw, sw, gw, False
            if bracket is not None:
                out.append((n[_Lanes.PAIR, wide[fw]], *bracket))
            if into.size:
                descend[wide[into]] = False  # their node is already set
        lanes.store(eb, where=skip)
        _advance(lanes, skip, descend)
        ends = found | gone | (skip & (n[_Lanes.PIECE_NO] >= _Lanes.PIECES))
        last = f[_Lanes.P + _Lanes.PIECES]
        ends |= skip & (n[_Lanes.LEVEL] == 0) & (n[_Lanes.INDEX] == 0) & (tb >= last)
        keep = ~ends
        lanes.keep(keep)
        moved = np.flatnonzero(
            skip[keep] & (lanes.n[_Lanes.LEVEL] == 0) & (lanes.n[_Lanes.INDEX] == 0)
        )
        if moved.size:
            lanes.enter_pieces(moved)
    return _concat(out, dtype)


# Lanes still to halve when at most this many remain are expanded 2^WIDE_BITS-ary: the
# last steps of a search hold few pairs, and each costs the same fixed time.
WIDE_LANES = 256
WIDE_BITS = 3


def _expand(lanes: _Lanes, w: NDArray, leaf, floor):
    """Classify the ``2^WIDE_BITS`` children of the nodes of lanes ``w`` at once.

    The first child not skipped decides: it holds the first root (its bracket is
    returned), or none is left, or the lane goes down into it (its node and left end
    are set here). If every child is skipped, so is the node.

    Returns
    -------
    found, skip, gone, into : arrays
        Bool ``(W,)`` for the first three; ``into`` the indices (into ``w``) of the
        lanes that went down into a child.
    bracket : tuple or None
        ``(ta, tb, fa, fb, da, db)`` of the found lanes' children.
    """
    kids = 1 << WIDE_BITS
    size = w.size
    # Every lane's data repeated for the kids + 1 ends of its children, (rows, ends * W).
    repeat = np.tile(w, kids + 1)
    f, n = lanes.f[:, repeat], lanes.n[:, repeat]
    level = n[_Lanes.LEVEL] + WIDE_BITS
    end = np.repeat(np.arange(kids + 1), size)
    # The same formula as for every node end, so the first and last are ta and tb.
    t = _t_at(f[_Lanes.PIECE], f[_Lanes.PIECE + 1], n[_Lanes.INDEX] * kids + end, level)
    o, d = list(f[_Lanes.ORIGIN : _Lanes.ORIGIN + 3]), list(f[_Lanes.DIR : _Lanes.DIR + 3])
    ends = _evaluate(o, d, t, f[_Lanes.A], f[_Lanes.C], floor)
    k = kids * size  # the children: ends [0, k) on the left, [size, k + size) right

    def left(v):
        return [x[:k] for x in v] if isinstance(v, list | tuple) else v[:k]

    def right(v):
        return [x[size:] for x in v] if isinstance(v, list | tuple) else v[size:]

    ea, eb = [left(v) for v in ends], [right(v) for v in ends]
    t_left, t_right = t[:k], t[size:]
    s = list(f[_Lanes.SLOPE : _Lanes.SLOPE + 3, :k])
    t_scale = f[_Lanes.SIZE, :k] + np.maximum(np.abs(t_left), np.abs(t_right))
    reach = [np.abs(oi[:k]) + np.abs(t_right * di[:k]) for oi, di in zip(o, d, strict=True)]
    found, skip, gone = _classify(
        ea, eb, t_left, t_right, s, f[_Lanes.QDIR, :k], n[_Lanes.CLASS, :k],
        f[_Lanes.A, :k], f[_Lanes.C, :k], level[:k], t_scale, leaf, reach,
    )  # fmt: skip
    found, skip, gone = (v.reshape(kids, size) for v in (found, skip, gone))
    # The first child each lane does not skip (kids: none).
    first = np.where(~skip, np.arange(kids)[:, None], kids).min(axis=0)
    cols = np.arange(size)
    pick = np.minimum(first, kids - 1)
    at = pick * size + cols  # flat index of that child
    any_left = first < kids
    f_w = any_left & found[pick, cols]
    g_w = any_left & ~f_w & gone[pick, cols]
    into = np.flatnonzero(any_left & ~f_w & ~g_w)
    bracket = None
    if f_w.any():
        i = at[f_w]
        si = [v[i] for v in s]
        slopes = [_end_slope([_take(v, i) for v in e], si) for e in (ea, eb)]
        bracket = (t_left[i], t_right[i], ea[2][i], eb[2][i], *slopes)
    if into.size:
        i = at[into]
        lanes.n[_Lanes.LEVEL, w[into]] = level[i]
        lanes.n[_Lanes.INDEX, w[into]] = lanes.n[_Lanes.INDEX, w[into]] * kids + pick[into]
        lanes.store([_take(v, i) for v in ea], which=w[into])
    return f_w, ~any_left, g_w, into, bracket


def _advance(lanes: _Lanes, skip: NDArray, descend: NDArray) -> None:
    """The next node: a skipped one's successor in ray order, a halved one's first half."""
    n = lanes.n
    j, k, i = n[_Lanes.PIECE_NO], n[_Lanes.LEVEL], n[_Lanes.INDEX]
    nxt = i + 1
    # Climb while the node was a right child: as many levels as nxt's trailing zeros.
    low = nxt & -nxt
    up = np.minimum(np.frexp(low.astype(np.float64))[1] - 1, k)
    k_up, i_up = k - up, nxt >> up
    piece_done = skip & (k_up == 0)
    n[_Lanes.INDEX] = np.where(descend, 2 * i, np.where(piece_done, 0, np.where(skip, i_up, i)))
    n[_Lanes.LEVEL] = np.where(descend, k + 1, np.where(skip, k_up, k))
    n[_Lanes.PIECE_NO] = np.where(piece_done, j + 1, j)


def _take(v, i):
    """Entries ``i`` of an array, or of each array in a list."""
    return [w[i] for w in v] if isinstance(v, list | tuple) else v[i]


def _concat(out, dtype):
    if not out:
        e = np.zeros(0, dtype=dtype)
        return np.zeros(0, dtype=np.intp), e, e, e, e, e, e
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


# --------------------------------------------------------------------------------------
# Step 4: Newton's method in the bracket


def _lg_and_slope(o, d, t, a, c, floor):
    """``lG`` and ``d lG/dt`` at ``o + t d``: what Newton's method needs, no more."""
    x, logs = _abs_logs(o, d, t, floor)
    _, lg, (dxy, sxy, dqz, sqz) = log_gauge(*logs, a, c)
    big_x, big_q = dxy >= 0, dqz >= 0
    # d lG/dt = sum_i w_i (d x_i/dt) / x_i: the signs of x_i and d_i cancel.
    k = [di / np.where(xi == 0, floor, xi) for xi, di in zip(x, d, strict=True)]
    along_q = (np.where(big_x, k[0], k[1]) + sxy * np.where(big_x, k[1], k[0])) / (1.0 + sxy)
    slope = (np.where(big_q, along_q, k[2]) + sqz * np.where(big_q, k[2], along_q)) / (1.0 + sqz)
    return lg, slope


def _hermite_start(ta, tb, fa, fb, da, db):
    """A first guess at the root: one Newton step on the cubic Hermite interpolant.

    From the secant's point, on the cubic with ``lG`` and its slope at both ends; the
    secant's point where that fails (or leaves the bracket).
    """
    h = tb - ta
    u = fa / (fa - fb)
    u2, u3 = u * u, u * u * u
    ha, hb = h * da, h * db
    value = (2 * u3 - 3 * u2 + 1) * fa + (u3 - 2 * u2 + u) * ha
    value += (3 * u2 - 2 * u3) * fb + (u3 - u2) * hb
    slope = (6 * u2 - 6 * u) * (fa - fb) + (3 * u2 - 4 * u + 1) * ha + (3 * u2 - 2 * u) * hb
    better = u - value / slope
    u = np.where((better > 0) & (better < 1), better, u)
    t = ta + u * h
    return np.where((t > ta) & (t < tb), t, 0.5 * (ta + tb))


def polish(o, d, a, c, ta, tb, fa, fb, da, db):
    """Narrow each bracket ``[ta, tb]`` of a sign change of ``lG`` to its root.

    Newton's method safeguarded by bisection (the idea of Numerical Recipes'
    ``rtsafe``): a Newton step is taken only if it lands inside the bracket and is at
    most half the step before it, else the midpoint. It starts from the root of the
    cubic through both ends' values and slopes (``da``, ``db``), and stops when a step
    is below ``TOLERANCE_ULPS eps (|o'| / |d'| + |t|)`` or below the evaluation's noise,
    ``ERROR_LOG_GAUGE u / |d lG/dt|``, or when the last two Newton steps converge fast
    enough that the next would be below a quarter of that tolerance.

    Returns
    -------
    root : (K,) float
        The roots.
    error : (K,) float
        A bound on each root's error: the tolerance plus the noise.
    """
    dtype = ta.dtype
    floor = np.finfo(dtype).tiny
    eps = float(np.finfo(dtype).eps)
    size = np.maximum.reduce([np.abs(v) for v in o]) / np.maximum.reduce([np.abs(v) for v in d])
    root, error = np.empty_like(ta), np.empty_like(ta)
    live = np.arange(ta.size)
    lo, hi = ta.copy(), tb.copy()
    inside_lo = fa < 0
    t = _hermite_start(ta, tb, fa, fb, da, db)
    last = hi - lo
    newton_last = np.full_like(ta, np.inf)  # the step before, if it was Newton's
    for _ in range(MAX_NEWTON):
        o_, d_ = [v[live] for v in o], [v[live] for v in d]
        lg, slope = _lg_and_slope(o_, d_, t, a[live], c[live], floor)
        same = (lg < 0) == inside_lo  # t is on lo's side of the sign change
        lo = np.where(same, t, lo)
        hi = np.where(same, hi, t)
        step = -lg / slope
        newton = t + step
        # A step must point into the bracket from the side t is on, and land in it:
        # from an end of the bracket, Newton may aim at a root just outside it (a
        # ray's exit, where the bracket ends on the surface), not the one inside.
        aimed = np.where(same, step >= 0, step <= 0) & (newton >= lo) & (newton <= hi)
        ok = aimed & (newton > lo) & (newton < hi) & (2 * np.abs(step) <= np.abs(last))
        nxt = np.where(ok, newton, 0.5 * (lo + hi))
        last = nxt - t
        tol = TOLERANCE_ULPS * eps * (size[live] + np.abs(t))
        # Below this a step is the evaluation's noise: lG is known to ERROR_LOG_GAUGE u.
        noise = ERROR_LOG_GAUGE * (eps / 2) / np.abs(slope)
        # A step within the noise (or the tolerance) is the last: its end is the root.
        # (It may round to t itself, so it need only be in the closed bracket.)
        small = aimed & (np.abs(step) <= np.maximum(tol, noise))
        # Converging quadratically (the error after a step is about C step^2, with
        # C = step / step_before^2 from the last two), a step whose successor would be
        # a quarter of the tolerance is the last too: saves the confirming evaluation.
        size_step = np.abs(step)
        fast = ok & (4 * size_step <= newton_last) & np.isfinite(newton_last)
        small |= fast & (4 * size_step**3 <= tol * newton_last**2)
        newton_last = np.where(ok, size_step, np.inf)
        done = small | (hi - lo <= tol) | (lg == 0)
        root[live] = np.where(small, newton, np.where(lg == 0, t, nxt))
        error[live] = np.fmin(tol + noise, hi - lo + tol)
        keep = ~done
        if not keep.any():
            break
        state = (live, nxt, lo, hi, last, inside_lo, newton_last)
        live, t, lo, hi, last, inside_lo, newton_last = (v[keep] for v in state)
    return root, error


# --------------------------------------------------------------------------------------
# The kernel


def intersect(
    object_from_world: NDArray,
    a: NDArray,
    c: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on superquadrics, for every broadcast combination.

    Parameters
    ----------
    object_from_world : (..., 3, 4) float
        Maps from world space to each superquadric's frame; the leading axes broadcast
        against the rays' (``(P, 1, 3, 4)`` with ``(3, N)`` rays: every pair).
    a, c : (...) float
        The powers ``2/e`` and ``2/n`` (:func:`exponents`), broadcast like the maps.
    origins : (3, ...) float
        Ray origins (``(3, 1)``: shared).
    directions : (3, ...) float
        Ray directions, any non-zero length.
    t_min, t_max : (...) float or float
        Only roots certainly inside ``(t_min, t_max)`` count (module notes).

    Returns
    -------
    t : (...) float
        The first root in range (module notes for the bound); ``inf`` where none.

    Examples
    --------
    The unit sphere (e = n = 1) and the cube-like e = n = 0.1 from z = 5:

    >>> unit = np.eye(3, 4)[None, None]
    >>> a, c = exponents(np.array([[1.0], [0.1]]), np.array([[1.0], [0.1]]))
    >>> o, d = np.array([[0.3], [0.0], [5.0]]), np.array([[0.0], [0.0], [-1.0]])
    >>> t = intersect(np.concatenate([unit, unit]), a, c, o, d, 0.0, np.inf)
    >>> np.round(t.ravel(), 9).tolist()
    [4.046060799, 4.0]
    """
    o = vecmath.affine_rows(object_from_world, origins, translate=True)
    d = vecmath.affine_rows(object_from_world, directions, translate=False)
    return intersect_object(o, d, a, c, t_min, t_max)


def intersect_object(
    o: list[NDArray],
    d: list[NDArray],
    a: NDArray,
    c: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """:func:`intersect` on rays already in the solids' frames: three rows each."""
    dtype = d[0].dtype
    shape = np.broadcast_shapes(
        o[0].shape, d[0].shape, np.shape(a), np.shape(t_min), np.shape(t_max)
    )
    flat = [np.broadcast_to(v, shape).ravel() for v in (*o, *d)]
    o, d = flat[:3], flat[3:]
    a = np.broadcast_to(np.asarray(a, dtype), shape).ravel()
    c = np.broadcast_to(np.asarray(c, dtype), shape).ravel()
    t_min = np.broadcast_to(np.asarray(t_min, dtype), shape).ravel()
    t_max = np.broadcast_to(np.asarray(t_max, dtype), shape).ravel()
    t = np.full(t_min.size, np.inf, dtype=dtype)
    # Every division by zero and inf - inf in the search is expected: its NaN fails
    # the certificate it would have given (the comparisons are all written that way).
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        lo, hi = box_span(o, d, t_min, t_max)
        live = np.flatnonzero(lo < hi)  # NaN spans (zero directions) fail too
        if live.size:
            o, d = [v[live] for v in o], [v[live] for v in d]
            near = np.flatnonzero(~misses_hull(o, d, a[live], c[live]))
            live = live[near]
            o, d = [v[near] for v in o], [v[near] for v in d]
            a, c, lo, hi = a[live], c[live], lo[live], hi[live]
            pair, *bracket = first_root_brackets(o, d, a, c, lo, hi)
            if pair.size:
                ob, db = [v[pair] for v in o], [v[pair] for v in d]
                root, error = polish(ob, db, a[pair], c[pair], *bracket)
                # Only roots certainly in the open range count: one within its error
                # of an end may be on either side (a shadow ray cast from a light
                # towards a point ends within rounding of the point's own surface).
                ok = (root - error > t_min[live[pair]]) & (root + error < t_max[live[pair]])
                t[live[pair[ok]]] = root[ok]
    return t.reshape(shape)


# The hit surface


def _softplus_tail(v: NDArray, share: NDArray) -> NDArray:
    """``log(1 + exp(v))`` given ``share = exp(-|v|)``."""
    return np.maximum(v, 0.0) + np.log(1.0 + share)


def log_gradient(p: NDArray, a: NDArray, c: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The gradient of ``lG`` at points ``p``, scaled to keep every power finite.

    Parameters
    ----------
    p : (3, N) float
        Object-space points (not all three coordinates zero).
    a, c : (N,) float

    Returns
    -------
    g : (3, N) float
        ``grad lG / exp(scale)``: the largest component is +-1.
    scale : (N,) float
        The log of the gradient's largest component.
    lg : (N,) float
        ``lG`` at ``p``.

    Notes
    -----
    ``d lG / d x_i = w_i / x_i`` (the Euler weights of :func:`_evaluate`), computed as
    ``sign(x_i) exp(log w_i - log |x_i|)``. For exponents above 2 the powers
    ``|x_i|^(a - 1)`` are unbounded as ``x_i -> 0`` (the crease or spike of the solid
    there), so the three logs are shifted by their largest first. A coordinate that is
    exactly 0 has no side to point to: its component is 0 (on a crease, the normal is
    then the bisector of the two sides').
    """
    floor = np.finfo(p.dtype).tiny
    logs = np.log(np.maximum(np.abs(p), floor))
    lx, ly, lz = logs
    _, lg, (dxy, sxy, dqz, sqz) = log_gauge(lx, ly, lz, a, c)
    # log w_q = -log(1 + (|z|/q)^c), log (|x|/q)^a = -log(1 + (|y|/|x|)^a), ...
    log_wq = -_softplus_tail(-c * dqz, sqz)
    log_wz = -_softplus_tail(c * dqz, sqz)
    log_sx = -_softplus_tail(-a * dxy, sxy)
    log_sy = -_softplus_tail(a * dxy, sxy)
    comp = np.stack([log_wq + log_sx - lx, log_wq + log_sy - ly, log_wz - lz])
    comp = np.where(p == 0, -np.inf, comp)
    scale = comp.max(axis=0)
    g = np.sign(p) * np.exp(comp - scale)
    return g, scale, lg


def surface(
    world_from_object: NDArray,
    object_from_world: NDArray,
    a: NDArray,
    c: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
) -> Surface:
    """Hit points, normals and error bands of rays on the superquadrics they hit.

    Parameters
    ----------
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the superquadric each ray hit.
    a, c : (N,) float
        Its powers.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.

    Returns
    -------
    Surface

    Notes
    -----
    ``G`` is homogeneous of degree 1, so ``p / G(p)`` lies on ``G = 1`` (radial
    re-projection, as ``p / |p|`` for the sphere) to within the evaluation error of
    ``lG`` and a few roundings, whatever the rounding of ``t``. The band converts,
    through the gradient of ``lG`` and the map's linear part ``L`` (a world step ``s``
    along the normal changes ``lG`` by ``s |L^T grad lG|``), everything that can move
    the sign of ``lG`` at a spawned origin: the re-projected point's residual and the
    test's own evaluation error (``ERROR_LOG_GAUGE`` each), the rounding of the map to
    world space (pbrt's ``gamma_3`` rule, along the normal) and of the map back
    (``gamma_3`` of the terms of ``L x + l``, through ``|grad lG|``); then doubles it.
    """
    o = vecmath.transform_points(object_from_world, origins)
    d = vecmath.transform_vectors(object_from_world, directions)
    return surface_object(world_from_object, object_from_world, a, c, o, d, t)


def surface_object(
    world_from_object: NDArray,
    object_from_world: NDArray,
    a: NDArray,
    c: NDArray,
    o: NDArray,
    d: NDArray,
    t: NDArray,
) -> Surface:
    """:func:`surface` given the rays in the solids' frames, ``o``, ``d (3, N)``."""
    dtype = t.dtype
    u = float(np.finfo(dtype).eps) / 2
    p_obj = o + t * d
    g, scale, lg = log_gradient(p_obj, a, c)
    p_obj *= np.exp(-lg)  # onto G = 1; the gradient's direction is the same there
    scale = scale + lg  # grad lG scales as 1/G

    point = vecmath.transform_points(world_from_object, p_obj)
    normal_raw = vecmath.transpose_vectors(object_from_world, g)
    normal, normal_length = vecmath.safe_normalize(normal_raw)

    g3 = gamma(3, dtype)
    abs_world = np.abs(world_from_object[..., :3])
    world_error = g3 * vecmath.transform_vectors(abs_world, np.abs(p_obj))
    world_error += g3 * np.abs(np.moveaxis(world_from_object[..., 3], -1, 0))
    along_normal = vecmath.dot(np.abs(normal), world_error)
    back_error = g3 * vecmath.transform_points(np.abs(object_from_world), np.abs(point))
    residual = (2 * ERROR_LOG_GAUGE + 4) * u * np.exp(-scale)
    through = residual + vecmath.dot(np.abs(g), back_error)
    tiny = np.finfo(dtype).tiny
    band = 2.0 * (along_normal + through / np.maximum(normal_length, tiny))
    return Surface(point=point, normal=normal, band=band)

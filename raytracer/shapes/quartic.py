"""Real roots of cubics and quartics in closed form, vectorised, written against cancellation.

A ray meets a torus where a quartic in the ray's parameter vanishes
(:mod:`raytracer.shapes.torus_kernel`). This module solves such quartics for
whole arrays at once, with no Python loop over them, by the classical method
(Descartes' factorisation through the resolvent cubic), in the forms that keep
rounding errors small:

1. :func:`largest_cubic_root`: the largest real root of ``z^3 + a z^2 + b z + c``,
   by the trigonometric formula where the cubic has three real roots and by
   Cardano's with the larger cube root first where it has one (so that the two
   terms never cancel), then one Newton step on the cubic itself.
2. :func:`depressed_quartic_roots`: ``y^4 + p y^2 + q y + r`` (no cubic term)
   factored as ``(y^2 + alpha y + beta) (y^2 - alpha y + gamma)``. Matching
   coefficients gives ``alpha^2 = U``, a root of the resolvent cubic
   ``U^3 + 2p U^2 + (p^2 - 4r) U - q^2``, and ``beta + gamma = p + U``,
   ``gamma - beta = q / alpha``, ``beta gamma = r``. The larger of ``beta``,
   ``gamma`` is formed from the sum and the difference (same signs, no
   cancellation), the smaller from the product (Vieta); the larger is held to at
   least ``sqrt(|r|)``, as an exact split is, against an inexact ``U``. The
   difference has two formulas: ``q / alpha``, which fails as ``alpha -> 0`` (a
   quartic symmetric about 0), and ``sqrt((p + U)^2 - 4r)``, which cancels when the difference is
   small; both are tried and the factorisation whose coefficients reproduce
   ``p`` and ``q`` better (the smaller backward error) is kept.
3. :func:`quadratic_roots`: each quadratic factor by Press et al.'s stable
   formula (``h = -(b + sign(b) sqrt(b^2 - 4c)) / 2``; roots ``h`` and ``c / h``).

:func:`quartic_roots` solves a general monic quartic by first removing its cubic
term (``x = y - c3 / 4``). A caller that can choose its variable (the torus
kernel: the ray parameter measured from the foot of the perpendicular from the
torus's centre) gets the depressed form directly, without that step's rounding.

Accuracy: the roots are backward stable up to the conditioning of the
factorisation: a simple root of a quartic whose coefficients are O(1) comes out
to within a few hundred ulps (measured, ``tests/shapes/torus/test_quartic.py``); a
double root (a ray tangent to a surface) is only determined to about
``sqrt(eps)``, and a pair of nearly equal real roots may come out as a complex
pair (NaN). Callers that need full accuracy polish the roots by Newton's method
on their own, better conditioned, form of the function (the torus kernel does).

Complex roots are returned as NaN: every real root of the quartic is one of the
four values, in no particular order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["depressed_quartic_roots", "largest_cubic_root", "quadratic_roots", "quartic_roots"]


def largest_cubic_root(a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """The largest real root of ``z^3 + a z^2 + b z + c``, element by element.

    Parameters
    ----------
    a, b, c : (...) float
        Coefficients, broadcast against each other.

    Returns
    -------
    (...) float
        The largest real root (a cubic always has one), after one Newton step.

    Notes
    -----
    With ``z = v - a/3`` the cubic becomes ``v^3 + P v + Q`` with ``P = b - a^2/3``,
    ``Q = c + a (2 a^2 - 9 b) / 27``. Where ``(Q/2)^2 + (P/3)^3 <= 0`` it has three
    real roots and the largest is ``2 m cos(phi / 3)`` with ``m = sqrt(-P/3)``,
    ``cos(phi) = -Q / (2 m^3)`` (Vieta's trigonometric solution). Otherwise the
    one real root is ``A - P / (3A)`` with ``A = -sign(Q) cbrt(|Q|/2 + sqrt(disc))``:
    of Cardano's two cube roots this is the larger, and the other follows from
    their product ``-P/3`` instead of a second, cancelling, cube root. Where the two
    are equal to within ``1e-6`` of the roots' scale (the discriminant is rounding: a
    double root), the double root ``-v/2`` counts as real too.

    Examples
    --------
    >>> largest_cubic_root(np.array([-6.0]), np.array([11.0]), np.array([-6.0])).round(12)
    array([3.])
    >>> largest_cubic_root(np.array([0.0]), np.array([1.0]), np.array([0.0]))  # z (z^2 + 1)
    array([0.])
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, b, c)))
    shape = a.shape
    a, b, c = a.ravel(), b.ravel(), c.ravel()
    third_a = a / 3
    p = b - a * third_a
    q = c + third_a * (2 * third_a * third_a - b)
    half_q = q / 2
    third_p = p / 3
    disc = half_q * half_q + third_p * third_p * third_p
    m = np.sqrt(np.maximum(-third_p, 0.0))
    m3 = m * m * m  # may underflow to 0 for tiny P: then the Cardano branch
    three = (disc <= 0) & (m3 > 0)
    v = np.empty_like(disc)
    # Each branch only where it applies: the transcendental functions are the cost.
    k = np.flatnonzero(three)
    if k.size:
        cos_phi = np.clip(-half_q.take(k) / m3.take(k), -1.0, 1.0)
        v[k] = 2 * m.take(k) * np.cos(np.arccos(cos_phi) / 3)
    k = np.flatnonzero(~three)
    if k.size:
        hq, tp = half_q.take(k), third_p.take(k)
        big = -np.copysign(np.cbrt(np.abs(hq) + np.sqrt(np.maximum(disc.take(k), 0.0))), hq)
        with np.errstate(invalid="ignore", divide="ignore"):
            small = -np.where(big != 0, tp / big, 0.0)
        one = big + small
        scale = np.abs(big) + np.abs(small) + np.abs(third_a.take(k))
        pair = np.abs(big - small) <= 1e-6 * scale
        v[k] = np.where(pair, np.maximum(one, -0.5 * one), one)
    z = v - third_a
    return _newton_cubic(z, a, b, c).reshape(shape)


def _newton_cubic(z: NDArray, a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """One Newton step on ``z^3 + a z^2 + b z + c``, kept where it polishes ``z``.

    The step is kept only where it lowers ``|g|`` and is small against the roots'
    scale: at a double root the slope is nearly zero, and a full step could land
    on another root (a smaller one), which also has ``g = 0``.
    """
    g = ((z + a) * z + b) * z + c
    slope = (3 * z + 2 * a) * z + b
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(slope != 0, g / slope, 0.0)
    better = z - step
    g_better = ((better + a) * better + b) * better + c
    scale = np.abs(z) + np.abs(a) + np.sqrt(np.abs(b)) + np.cbrt(np.abs(c))
    polish = (np.abs(g_better) < np.abs(g)) & (np.abs(step) <= 1e-3 * scale)
    return np.where(polish, better, z)


def quadratic_roots(b: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """The two real roots of ``y^2 + b y + c``, NaN where they are complex.

    Parameters
    ----------
    b, c : (...) float

    Returns
    -------
    near, far : (...) float
        Press et al.'s pair: ``h = -(b + sign(b) sqrt(b^2 - 4c)) / 2`` and ``c / h``
        (not sorted); neither is a difference of nearly equal numbers.

    Examples
    --------
    >>> quadratic_roots(np.array([-3.0, 0.0]), np.array([2.0, 1.0]))
    (array([ 2., nan]), array([ 1., nan]))
    """
    disc = b * b - 4 * c
    with np.errstate(invalid="ignore", divide="ignore"):
        # sqrt of a negative discriminant is NaN, which is what a complex pair returns.
        h = -0.5 * (b + np.copysign(np.sqrt(disc), b))
        # h = 0 only when b = c = 0: the double root 0.
        other = np.where(h != 0, c / h, 0.0)
    other = np.where(disc >= 0, other, np.nan)
    return h, other


def depressed_quartic_roots(p: NDArray, q: NDArray, r: NDArray) -> NDArray:
    """The real roots of ``y^4 + p y^2 + q y + r``, NaN for complex ones.

    Parameters
    ----------
    p, q, r : (...) float
        Coefficients, broadcast against each other. The method is accurate for
        coefficients of order one; scale the variable first otherwise.

    Returns
    -------
    (4, ...) float
        The four roots of the two quadratic factors (see the module's notes),
        NaN where a factor's roots are complex; not sorted.

    Examples
    --------
    ``(y^2 - 1)(y^2 - 4) = y^4 - 5 y^2 + 4``, and ``y^4 + 1``, which has no real root:

    >>> roots = depressed_quartic_roots(np.array([-5.0, 0.0]), np.zeros(2), np.array([4.0, 1.0]))
    >>> np.sort(roots[:, 0]).round(12).tolist(), np.isnan(roots[:, 1]).all()
    ([-2.0, -1.0, 1.0, 2.0], np.True_)
    """
    p, q, r = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p, q, r)))
    # alpha^2 = U: the largest root of the resolvent is >= 0 (the cubic is -q^2 <= 0 at 0).
    u = np.maximum(largest_cubic_root(2 * p, p * p - 4 * r, -q * q), 0.0)
    alpha = np.sqrt(u)
    total = p + u  # beta + gamma

    # gamma - beta, two ways; keep the factorisation with the smaller backward error.
    with np.errstate(invalid="ignore", divide="ignore"):
        by_alpha = np.where(alpha > 0, q / alpha, 0.0)
    by_square = np.copysign(np.sqrt(np.maximum(total * total - 4 * r, 0.0)), q)
    beta1, gamma1 = _split(total, by_alpha, r)
    beta2, gamma2 = _split(total, by_square, r)
    error1 = _backward_error(alpha, beta1, gamma1, total, q, r)
    error2 = _backward_error(alpha, beta2, gamma2, total, q, r)
    first = error1 <= error2
    beta = np.where(first, beta1, beta2)
    gamma = np.where(first, gamma1, gamma2)

    y1, y2 = quadratic_roots(alpha, beta)
    y3, y4 = quadratic_roots(-alpha, gamma)
    return np.stack([y1, y2, y3, y4])


def _backward_error(alpha, beta, gamma, total, q, r) -> NDArray:
    """How far ``(y^2 + alpha y + beta)(y^2 - alpha y + gamma)`` is from the quartic.

    The sum of the absolute errors of its coefficients of ``y^2``, ``y`` and 1.
    """
    error = np.abs(beta + gamma - total)
    error += np.abs(alpha * (gamma - beta) - q)
    error += np.abs(beta * gamma - r)
    return error


def _split(total: NDArray, difference: NDArray, product: NDArray) -> tuple[NDArray, NDArray]:
    """``beta, gamma`` from their sum, difference ``gamma - beta`` and product.

    The one of larger magnitude is ``(total +- difference) / 2`` with both terms of
    the same sign; the other is ``product`` over it.

    Of two numbers whose product is ``product`` the larger in magnitude is at least
    ``sqrt(|product|)``, and the larger one is held to that. The exact split always
    meets it; a computed one misses it by a rounding where ``total^2`` is close to
    ``4 product`` (the floor then moves it by an ulp or so), and by far only where
    ``total`` carries the error of an inexact resolvent root (a near-double one,
    determined to about ``sqrt(eps)``) so that ``total^2 < 4 product`` and no real
    split exists: ``total / 2`` could then be far below ``sqrt(product)`` and
    ``product / large`` far above it, a factor with a spurious root. The nearest
    split that keeps the product, ``beta = gamma``, is the double one
    ``+-sqrt(product)`` (of ``total``'s sign), whose sum is then off by at most
    ``2 sqrt(product)``.
    """
    same = (total >= 0) == (difference >= 0)
    large = 0.5 * (total + np.where(same, difference, -difference))
    floor = np.sqrt(np.abs(product))
    large = np.where(np.abs(large) < floor, np.copysign(floor, large), large)
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.where(large != 0, product / large, 0.0)
    gamma = np.where(same, large, small)
    beta = np.where(same, small, large)
    return beta, gamma


def quartic_roots(c3: NDArray, c2: NDArray, c1: NDArray, c0: NDArray) -> NDArray:
    """The real roots of the monic ``x^4 + c3 x^3 + c2 x^2 + c1 x + c0``, NaN for complex ones.

    Parameters
    ----------
    c3, c2, c1, c0 : (...) float

    Returns
    -------
    (4, ...) float
        Unsorted; NaN for complex roots.

    Notes
    -----
    ``x = y - c3/4`` removes the cubic term: ``y^4 + p y^2 + q y + r`` with
    ``p = c2 - 3 c3^2 / 8``, ``q = c1 - c3 c2 / 2 + c3^3 / 8``,
    ``r = c0 - c3 c1 / 4 + c3^2 c2 / 16 - 3 c3^4 / 256``. These sums cancel when
    ``c3`` is large against the roots' spread; a caller that can, chooses its
    variable so that ``c3 = 0`` instead (see the module's notes).

    Examples
    --------
    ``(x - 1)(x - 2)(x - 3)(x - 4)``:

    >>> c = np.array([-10.0]), np.array([35.0]), np.array([-50.0]), np.array([24.0])
    >>> np.sort(quartic_roots(*c)[:, 0]).round(9).tolist()
    [1.0, 2.0, 3.0, 4.0]
    """
    c3, c2, c1, c0 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (c3, c2, c1, c0)))
    s = c3 / 4
    s2 = s * s
    p = c2 - 6 * s2
    q = c1 - 2 * s * c2 + 8 * s * s2
    r = c0 - s * c1 + s2 * c2 - 3 * s2 * s2
    return depressed_quartic_roots(p, q, r) - s

"""Tests of :mod:`raytracer.shapes.quartic`: real roots of cubics and quartics in closed form.

* :func:`largest_cubic_root` is the largest real root, for one or three real roots,
  double and triple roots included;
* :func:`quadratic_roots` gives both real roots without cancellation, NaN for a complex pair;
* :func:`depressed_quartic_roots` and :func:`quartic_roots` find every real root of
  quartics with four, two or no real roots (checked against the roots they were built
  from), including the symmetric quartics (``q = 0``) where Descartes' ``alpha``
  vanishes, and never warn on the way (warnings are errors here).

Accuracy targets are those the torus kernel relies on before its own Newton polish:
simple roots of O(1) quartics to ~1e-9 absolute when the roots are at least 1e-3 apart
(measured: ~1e-12), double roots to ~1e-7 and triple ones to ~1e-5 (``eps^(1/2)``, ``eps^(1/3)``).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from raytracer.shapes.quartic import (
    depressed_quartic_roots,
    largest_cubic_root,
    quadratic_roots,
    quartic_roots,
)

root_values = st.floats(-1.5, 1.5, allow_subnormal=False)


def sorted_real(roots: np.ndarray) -> np.ndarray:
    """The finite values of a ``(4,)`` root array, sorted."""
    return np.sort(roots[np.isfinite(roots)])


def monic(roots) -> np.ndarray:
    """Coefficients (highest first, leading 1) of the polynomial with these roots."""
    return np.real(np.poly(roots))


# --------------------------------------------------------------------------------------
# Cubics and quadratics


@settings(max_examples=200, deadline=None)
@given(st.lists(root_values, min_size=3, max_size=3))
def test_largest_cubic_root_with_three_real_roots(roots):
    _, a, b, c = monic(roots)
    found = largest_cubic_root(np.array([a]), np.array([b]), np.array([c]))[0]
    low, middle, top = sorted(roots)
    gap = top - middle
    # A double or triple largest root is only determined to about eps^(1/2) or eps^(1/3);
    # a simple one to the cubic's rounding over its slope there, (top - middle)(top - low).
    tolerance = max(1e-12, 4e-15 / (gap * (top - low))) if gap > 1e-2 else 2e-5
    assert found == pytest.approx(max(roots), abs=tolerance)


@settings(max_examples=200, deadline=None)
@given(root_values, root_values, st.floats(1e-3, 2.0))
def test_largest_cubic_root_with_one_real_root(real, re, im):
    _, a, b, c = monic([real, re + 1j * im, re - 1j * im])
    found = largest_cubic_root(np.array([a]), np.array([b]), np.array([c]))[0]
    # Three roots within 1e-2 of each other are a near-triple root: ill-conditioned.
    clustered = abs(real - re) < 1e-2 and im < 1e-2
    assert found == pytest.approx(real, abs=2e-5 if clustered else 1e-9)


def test_largest_cubic_root_of_special_cubics():
    a = np.array([0.0, 0.0, -3.0, 0.0])
    b = np.array([0.0, 1.0, 3.0, -1.0])
    c = np.array([0.0, 0.0, -1.0, 0.0])
    # z^3, z (z^2 + 1), (z - 1)^3, z (z - 1)(z + 1)
    np.testing.assert_allclose(largest_cubic_root(a, b, c), [0.0, 0.0, 1.0, 1.0], atol=1e-5)


def test_quadratic_roots_are_accurate_when_one_is_tiny():
    # y^2 - 1e8 y + 1: roots ~1e8 and 1e-8, the small one lost by the textbook formula.
    near, far = quadratic_roots(np.array([-1e8]), np.array([1.0]))
    assert sorted([near[0], far[0]]) == pytest.approx([1e-8, 1e8], rel=1e-15)


def test_quadratic_roots_of_a_complex_pair_are_nan():
    near, far = quadratic_roots(np.array([0.0, 1.0]), np.array([1.0, 1.0]))
    assert np.isnan(near).all() and np.isnan(far).all()


def test_quadratic_double_root_zero():
    near, far = quadratic_roots(np.array([0.0]), np.array([0.0]))
    assert near.tolist() == [0.0] and far.tolist() == [0.0]


# --------------------------------------------------------------------------------------
# Quartics


@settings(max_examples=300, deadline=None)
@given(st.lists(root_values, min_size=4, max_size=4))
def test_four_real_roots_are_found(roots):
    roots = np.array(roots) - np.mean(roots)  # depressed: the roots sum to zero
    _, _, p, q, r = monic(roots)
    found = sorted_real(depressed_quartic_roots(np.array([p]), np.array([q]), np.array([r]))[:, 0])
    gap = np.diff(np.sort(roots)).min()
    if gap > 1e-3:
        assert found.size == 4
        np.testing.assert_allclose(found, np.sort(roots), atol=1e-9)
    else:  # a (near) multiple root: real roots close to it, or a complex pair
        for x in found:
            assert np.abs(roots - x).min() < 2e-5  # eps^(1/3) for a triple root


@settings(max_examples=300, deadline=None)
@given(root_values, root_values, root_values, st.floats(1e-3, 2.0))
def test_two_real_roots_and_a_complex_pair(y1, y2, re, im):
    shift = (y1 + y2 + 2 * re) / 4
    roots = [y1 - shift, y2 - shift, complex(re - shift, im), complex(re - shift, -im)]
    _, _, p, q, r = monic(roots)
    found = sorted_real(depressed_quartic_roots(np.array([p]), np.array([q]), np.array([r]))[:, 0])
    real = np.sort([y1 - shift, y2 - shift])
    if real[1] - real[0] > 1e-3:
        np.testing.assert_allclose(found, real, atol=1e-9)
    else:
        for x in found:
            assert np.abs(real - x).min() < 2e-5


@settings(max_examples=200, deadline=None)
@given(root_values, st.floats(1e-3, 2.0), root_values, st.floats(1e-3, 2.0))
def test_no_real_roots(re1, im1, re2, im2):
    shift = (re1 + re2) / 2
    roots = [complex(re1 - shift, s * im1) for s in (1, -1)]
    roots += [complex(re2 - shift, s * im2) for s in (1, -1)]
    _, _, p, q, r = monic(roots)
    found = depressed_quartic_roots(np.array([p]), np.array([q]), np.array([r]))
    assert np.isnan(found).all()


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 1.5), st.floats(0.0, 1.5))
# A near-double root at 0: the resolvent's two largest roots (a +- b)^2 are 4ab apart,
# closer than it resolves them, so beta + gamma = p + U came out ~0 against 2ab, and
# beta gamma = r made the other factor's coefficient huge (a root at -0.0113).
@example(a=1.2680992671594598, b=1e-09)
def test_symmetric_quartics_where_alpha_vanishes(a, b):
    # (y^2 - a^2)(y^2 - b^2) = y^4 - (a^2 + b^2) y^2 + a^2 b^2: q = 0, and the
    # resolvent's largest root may be 0 (a = b), where q / alpha is 0 / 0.
    p, r = -(a * a + b * b), a * a * b * b
    found = sorted_real(depressed_quartic_roots(np.array([p]), np.zeros(1), np.array([r]))[:, 0])
    expected = np.sort([-a, a, -b, b])
    if min(a, b, abs(a - b)) > 1e-3:
        np.testing.assert_allclose(found, expected, atol=1e-9)
    for x in found:
        assert np.abs(expected - x).min() < 2e-5


def test_biquadratic_with_complex_roots_only():
    # y^4 + 2 y^2 + 5: q = 0, the resolvent's largest root is 4 a^2 with a = Re(y) != 0.
    found = depressed_quartic_roots(np.array([2.0]), np.zeros(1), np.array([5.0]))
    assert np.isnan(found).all()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4))
def test_general_quartic_matches_its_roots(roots):
    _, c3, c2, c1, c0 = monic(roots)
    found = sorted_real(quartic_roots(*(np.array([c]) for c in (c3, c2, c1, c0)))[:, 0])
    if np.diff(np.sort(roots)).min() > 1e-2:
        np.testing.assert_allclose(found, np.sort(roots), atol=1e-8)


def test_many_quartics_at_once_and_broadcasting():
    rng = np.random.default_rng(0)
    roots = rng.uniform(-1, 1, (1000, 4))
    roots -= roots.mean(axis=1, keepdims=True)
    coefficients = np.array([monic(r) for r in roots])
    found = depressed_quartic_roots(*coefficients[:, 2:].T)
    assert found.shape == (4, 1000)
    gap = np.diff(np.sort(roots, axis=1), axis=1).min(axis=1)
    good = gap > 1e-3
    err = np.abs(np.sort(found, axis=0).T - np.sort(roots, axis=1))[good]
    assert err.max() < 1e-9
    # Scalars broadcast: y^4 - 1 has the roots +-1 (and +-i).
    assert sorted_real(depressed_quartic_roots(0.0, 0.0, -1.0)).tolist() == [-1.0, 1.0]


def test_degenerate_inputs_never_warn():
    zeros = np.zeros(3)
    with np.errstate(all="raise"):
        found = depressed_quartic_roots(zeros, zeros, zeros)  # y^4: the root 0, four times
        np.testing.assert_allclose(found, 0.0, atol=1e-12)
        largest_cubic_root(zeros, zeros, zeros)
        quartic_roots(zeros, zeros, zeros, zeros)

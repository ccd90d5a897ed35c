"""raytracer.core.vecmath: the vector helpers, Snell's law among them."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.core import vecmath


def unit(v):
    return v / np.linalg.norm(v, axis=0)


def incidence(seed, n=64):
    """Unit directions ``u`` and normals ``n`` facing them (u . n < 0), ``(3, n)`` each."""
    rng = np.random.default_rng(seed)
    normal = unit(rng.normal(size=(3, n)))
    u = unit(rng.normal(size=(3, n)))
    u = np.where(np.sum(u * normal, axis=0) > 0, -u, u)
    return u, normal


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.2, 5.0))
def test_refraction_obeys_snells_law_and_total_reflection_is_a_mirror(seed, index):
    u, n = incidence(seed)
    eta = np.full(u.shape[1], index)
    d, total = vecmath.refract(u, n, eta)
    cos_i = -np.sum(u * n, axis=0)
    sin_i = np.sqrt(np.maximum(0.0, 1 - cos_i**2))
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0, atol=1e-12)
    # Total exactly where eta sin(i) > 1 (away from the boundary, where rounding decides).
    clear = np.abs(eta * sin_i - 1) > 1e-9
    assert np.array_equal(total[clear], (eta * sin_i > 1)[clear])
    # Refracted: on the far side, in the plane of u and n, with sin(t) = eta sin(i).
    r = ~total
    assert np.all(np.sum(d[:, r] * n[:, r], axis=0) < 0)
    sin_t = np.linalg.norm(np.cross(d[:, r].T, n[:, r].T), axis=1)
    np.testing.assert_allclose(sin_t, (eta * sin_i)[r], atol=1e-9)
    np.testing.assert_allclose(np.sum(np.cross(u.T, n.T) * d.T, axis=1), 0.0, atol=1e-12)
    # Total: the mirror direction.
    np.testing.assert_allclose(d[:, total], vecmath.reflect(u, n)[:, total], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1.01, 3.0))
def test_refraction_reverses(seed, index):
    # Into glass and back out along the reversed ray: the light path is reversible.
    u, n = incidence(seed)
    d, total = vecmath.refract(u, n, np.full(u.shape[1], 1 / index))
    assert not total.any()  # entering a denser medium never reflects totally
    back, total = vecmath.refract(-d, -n, np.full(u.shape[1], index))
    assert not total.any()
    np.testing.assert_allclose(back, -u, atol=1e-9)


def test_the_critical_angle_and_grazing_rays_stay_finite():
    n = np.array([[0.0], [0.0], [1.0]])
    index = 1.5
    critical = np.arcsin(1 / index)
    angles = np.array([critical - 1e-12, critical, critical + 1e-12, np.pi / 2, np.pi / 2 - 1e-15])
    u = np.stack([np.sin(angles), np.zeros_like(angles), -np.cos(angles)])
    d, total = vecmath.refract(u, np.repeat(n, len(angles), axis=1), np.full(len(angles), index))
    assert np.all(np.isfinite(d))
    assert total[2:].all()
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0, atol=1e-7)


def test_index_one_leaves_rays_unbent():
    u, n = incidence(7)
    d, total = vecmath.refract(u, n, np.ones(u.shape[1]))
    assert not total.any()
    np.testing.assert_allclose(d, u, atol=1e-12)

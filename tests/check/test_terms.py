"""The term fit of raytracer/check/terms.py: a sum of scaled terms gives back its scales."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.check.terms import fit_terms
from raytracer.integrator.loop import TERMS

scales = st.lists(st.floats(-3, 3, allow_nan=False), min_size=len(TERMS), max_size=len(TERMS))


@settings(max_examples=50, deadline=None)
@given(a=scales, seed=st.integers(0, 2**32 - 1))
def test_a_sum_of_scaled_terms_returns_its_scales(a, seed):
    rng = np.random.default_rng(seed)
    terms = {name: rng.random((6, 5, 3)) for name in TERMS}
    image = sum(k * terms[name] for k, name in zip(a, TERMS, strict=True))
    fit = fit_terms(terms, image)
    for k, name in zip(a, TERMS, strict=True):
        assert abs(fit.scales[name] - k) < 1e-8
    assert fit.explained is None or fit.explained > 1 - 1e-9


@settings(max_examples=25, deadline=None)
@given(a=scales, seed=st.integers(0, 2**32 - 1))
def test_clipped_channels_are_left_out_of_the_fit(a, seed):
    rng = np.random.default_rng(seed)
    terms = {name: rng.random((6, 5, 3)) for name in TERMS}
    image = sum(abs(k) * terms[name] for k, name in zip(a, TERMS, strict=True))
    clipped = image > 1.0
    fit = fit_terms(terms, np.minimum(image, 1.0), clipped=clipped)
    if (~clipped).sum() > 3 * len(TERMS):  # enough equations left for the five unknowns
        for k, name in zip(a, TERMS, strict=True):
            assert abs(fit.scales[name] - abs(k)) < 1e-6


def test_a_term_that_is_zero_everywhere_has_no_scale():
    terms = {name: np.zeros((2, 2, 3)) for name in TERMS}
    terms["diffuse"] = np.full((2, 2, 3), 0.5)
    fit = fit_terms(terms, np.full((2, 2, 3), 0.25))
    assert abs(fit.scales["diffuse"] - 0.5) < 1e-12
    assert fit.scales["specular"] is None
    assert fit.explained == 1.0

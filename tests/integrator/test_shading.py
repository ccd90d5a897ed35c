"""The Phong terms of SPEC.md section 3, each against values computed by hand.

    colour = ma C A  +  sum over lights [ ml C I max(n.l, 0)  +  ms S I max(-r.u, 0)^msp ]
    S = msm C + (1 - msm)(1, 1, 1),     r = -l + 2 (l.n) n

Vectors are component-major, ``(3, N)``; a ``(3, 1)`` column is shared by the batch.
The geometry is passed by position, the coefficients by name (they are keyword-only).
"""

import inspect
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.core import vecmath
from raytracer.core.hits import NO_HIT
from raytracer.integrator import shading
from raytracer.scene import parse_scene

C = np.array([0.2, 0.5, 0.8])
A = np.array([0.5, 0.6, 0.7])
I = np.array([1.0, 2.0, 0.5])  # noqa: E741 - the light intensity of SPEC.md


def col(v):
    """A (3, 1) column from three numbers."""
    return np.asarray(v, dtype=float).reshape(3, 1)


def flat(v):
    return np.asarray(v).ravel().tolist()


# A highlight seen straight along the mirror direction: n = +z, l tilted by
# acos(0.8), so r = (-0.6, 0, 0.8) and the view u = -r gives -r.u = 1.
N_UP = col([0.0, 0.0, 1.0])
L_TILT = col([0.6, 0.0, 0.8])
R_TILT = [-0.6, 0.0, 0.8]
U_PEAK = col([0.6, 0.0, -0.8])
# A view making -r.u = 1/2 exactly in exact arithmetic: half of -r plus sqrt(3)/2 of +y.
U_HALF = col([0.3, math.sqrt(3) / 2, -0.4])


# --------------------------------------------------------------------------------------
# Each term by hand


def test_ambient_is_ma_times_colour_times_ambient_light():
    # 0.3 * (0.2, 0.5, 0.8) * (0.5, 0.6, 0.7)
    got = shading.ambient(col(C), ma=np.array([0.3]), ambient_light=col(A))
    assert flat(got) == pytest.approx([0.03, 0.09, 0.168], rel=1e-15)


def test_lambert_is_ml_c_i_cosine():
    # 0.5 * (0.2, 0.5, 0.8) * (1, 2, 0.5) * 0.6
    got = shading.lambert(col(C), np.array([0.6]), ml=np.array([0.5]), intensity=col(I))
    assert flat(got) == pytest.approx([0.06, 0.3, 0.12], rel=1e-15)


def test_lambert_is_zero_below_the_horizon():
    got = shading.lambert(col(C), np.array([-0.3]), ml=np.array([0.5]), intensity=col(I))
    assert flat(got) == [0.0, 0.0, 0.0]


def test_specular_colour_mixes_object_colour_and_white():
    # S = 0.25 C + 0.75: metalness tints the highlight.
    got = shading.specular_color(col(C), msm=np.array([0.25]))
    assert flat(got) == pytest.approx([0.8, 0.875, 0.95], rel=1e-15)
    assert flat(shading.specular_color(col(C), msm=np.array([0.0]))) == [1.0, 1.0, 1.0]
    assert flat(shading.specular_color(col(C), msm=np.array([1.0]))) == flat(C)


def test_mirror_direction_reflects_l_about_n():
    assert flat(shading.mirror_direction(L_TILT, N_UP)) == pytest.approx(R_TILT, abs=1e-16)
    # Any l and n: r has the same length, the same n component, the opposite tangent one.
    light, n = col([0.48, 0.6, 0.64]), col([0.0, 0.6, 0.8])
    r = shading.mirror_direction(light, n).ravel()
    ln = 0.6 * 0.6 + 0.64 * 0.8
    assert r == pytest.approx(2 * ln * n.ravel() - light.ravel(), abs=1e-15)
    assert np.linalg.norm(r) == pytest.approx(1.0, abs=1e-15)


def test_specular_peak_is_ms_s_i_when_the_mirror_direction_meets_the_view():
    ms, msm = np.array([0.5]), np.array([0.25])
    for msp in (1.0, 50.0, 1e6):
        got = shading.specular(
            col(C), N_UP, L_TILT, U_PEAK, ms=ms, msm=msm, msp=np.array([msp]), intensity=col(I)
        )
        # ms S I = 0.5 * (0.8, 0.875, 0.95) * (1, 2, 0.5)
        assert flat(got) == pytest.approx([0.4, 0.875, 0.2375], rel=1e-12), msp


def test_specular_off_the_peak_is_the_cosine_to_the_power_msp():
    # -r.u = 1/2, so the highlight is 2^-msp of the peak.
    for msp in (1.0, 3.0, 10.0):
        shape = shading.highlight(N_UP, L_TILT, U_HALF, msp=np.array([msp]))
        assert shape[0] == pytest.approx(0.5**msp, rel=1e-14), msp
    got = shading.specular(
        col(C),
        N_UP,
        L_TILT,
        U_HALF,
        ms=np.array([0.5]),
        msm=np.array([0.25]),
        msp=np.array([3.0]),
        intensity=col(I),
    )
    assert flat(got) == pytest.approx([0.4 / 8, 0.875 / 8, 0.2375 / 8], rel=1e-14)


def test_msp_zero_gives_a_flat_highlight_over_the_lit_side():
    # 0^0 = 1 (SPEC.md): with msp = 0 the highlight is 1 wherever the light is above the
    # horizon, even where the view is far from (or opposite to) the mirror direction.
    away = col([-0.6, 0.0, 0.8])  # -r.u = -1: looking straight along r
    for view in (U_PEAK, U_HALF, away):
        assert shading.highlight(N_UP, L_TILT, view, msp=np.array([0.0]))[0] == 1.0
        got = shading.specular(
            col(C),
            N_UP,
            L_TILT,
            view,
            ms=np.array([0.5]),
            msm=np.array([0.0]),
            msp=np.array([0.0]),
            intensity=col(I),
        )
        assert flat(got) == pytest.approx(flat(0.5 * I), rel=1e-15)


def test_specular_is_zero_where_the_view_faces_away_from_the_mirror_direction():
    away = col([-0.6, 0.0, 0.8])
    assert shading.highlight(N_UP, L_TILT, away, msp=np.array([1.0]))[0] == 0.0


def test_terms_broadcast_a_shared_light_over_a_batch():
    colors = np.array([[0.1, 0.9], [0.2, 0.8], [0.3, 0.7]])
    got = shading.lambert(colors, np.array([1.0, 0.5]), ml=np.array([1.0, 0.5]), intensity=col(I))
    assert got.shape == (3, 2)
    assert got[:, 1] == pytest.approx(0.5 * colors[:, 1] * I * 0.5, rel=1e-15)


# --------------------------------------------------------------------------------------
# phong: the sum, and ambient alone below the horizon


# The material and lights of the phong tests, by name (msp varies per test).
COEFFICIENTS = {
    "ma": 0.1,
    "ml": 0.5,
    "ms": 0.4,
    "msm": 0.25,
    "ambient_light": col(A),
    "intensity": col(I),
}


def _phong(view, to_light, msp=20.0):
    return shading.phong(col(C), N_UP, to_light, view, msp=msp, **COEFFICIENTS).ravel()


def test_phong_is_the_sum_of_the_three_terms_on_the_lit_side():
    got = _phong(U_HALF, L_TILT)
    ambient = 0.1 * C * A
    lambert = 0.5 * C * I * 0.8  # n.l = 0.8
    specular = 0.4 * (0.25 * C + 0.75) * I * 0.5**20
    assert got == pytest.approx(ambient + lambert + specular, rel=1e-13)


def test_phong_is_ambient_alone_where_the_light_is_at_or_below_the_horizon():
    ambient = 0.1 * C * A
    below = col([0.6, 0.0, -0.8])
    grazing = col([1.0, 0.0, 0.0])  # n.l = 0 exactly
    for to_light in (below, grazing):
        # msp = 0 would give a full highlight if the term were added: it must not be.
        for msp in (0.0, 20.0):
            assert _phong(U_PEAK, to_light, msp) == pytest.approx(ambient, rel=1e-15)


# --------------------------------------------------------------------------------------
# Properties

MSP = st.sampled_from([0.0, 0.5, 1.0, 1e3, 1e6, 1e9])
UNIT = st.floats(0.0, 1.0)


@st.composite
def unit_vectors(draw):
    v = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)])
    length = np.linalg.norm(v)
    if length < 1e-3:
        v, length = np.array([0.0, 0.0, 1.0]), 1.0
    return col(v / length)


@st.composite
def colours(draw, high=1.0):
    return col([draw(st.floats(0.0, high)) for _ in range(3)])


@settings(max_examples=200, deadline=None)
@given(
    n=unit_vectors(),
    light=unit_vectors(),
    u=unit_vectors(),
    c=colours(),
    i=colours(high=10.0),
    ml=UNIT,
    ms=UNIT,
    msm=UNIT,
    msp=MSP,
)
def test_every_term_is_finite_and_between_zero_and_its_coefficient(
    n, light, u, c, i, ml, ms, msm, msp
):
    cos_nl = vecmath.dot(n, light)
    lam = shading.lambert(c, cos_nl, ml=ml, intensity=i)
    spec = shading.specular(c, n, light, u, ms=ms, msm=msm, msp=msp, intensity=i)
    shape = shading.highlight(n, light, u, msp=msp)
    for term in (lam, spec, shape):
        assert np.all(np.isfinite(term))
        assert np.all(term >= 0.0)
    assert np.all(shape <= 1.0)
    assert np.all(lam <= ml * c * i)
    assert np.all(spec <= ms * shading.specular_color(c, msm=msm) * i)


@settings(max_examples=100, deadline=None)
@given(
    n=unit_vectors(),
    light=unit_vectors(),
    excess=st.floats(0.0, 1e-12),
    msp=MSP,
)
def test_cosines_just_beyond_one_are_clamped(n, light, excess, msp):
    # Rounding can make a cosine exceed 1 (or fall below -1) slightly; without the clamp
    # (1 + 1e-12)^1e9 would be e^0.001 > 1, and a lambert term would exceed ml C I.
    r = shading.mirror_direction(light, n)
    r = r / np.linalg.norm(r)
    towards = -(1.0 + excess) * r  # -r.u = 1 + excess
    away = (1.0 + excess) * r  # -r.u = -(1 + excess)
    peak = shading.highlight(n, light, towards, msp=msp)
    assert np.all(np.isfinite(peak)) and 0.0 <= peak[0] <= 1.0
    opposite = shading.highlight(n, light, away, msp=msp)
    # x^0 = 1 for the clamped x = 0, otherwise 0.
    assert opposite[0] == (1.0 if msp == 0 else 0.0)
    lam = shading.lambert(col(C), np.array([1.0 + excess, -1.0 - excess]), ml=0.5, intensity=col(I))
    assert np.all(lam[:, 0] <= 0.5 * C * I) and np.all(lam[:, 1] == 0.0)


@settings(max_examples=100, deadline=None)
@given(n=unit_vectors(), light=unit_vectors(), u=unit_vectors())
def test_highlight_does_not_grow_with_msp_below_the_peak(n, light, u):
    cosine = -vecmath.dot(shading.mirror_direction(light, n), u)[0]
    if not cosine < 1.0:
        return  # at the peak itself every exponent gives 1
    exponents = [0.0, 0.5, 1.0, 1e3, 1e6, 1e9]
    shapes = [shading.highlight(n, light, u, msp=np.array([p]))[0] for p in exponents]
    assert all(a >= b for a, b in itertools.pairwise(shapes)), shapes


@settings(max_examples=100, deadline=None)
@given(n=unit_vectors(), light=unit_vectors(), u=unit_vectors(), msp=MSP)
def test_phong_is_ambient_plus_the_lit_terms(n, light, u, msp):
    cos_nl = vecmath.dot(n, light)
    ambient = shading.ambient(col(C), ma=0.1, ambient_light=col(A))
    direct = shading.lambert(col(C), cos_nl, ml=0.5, intensity=col(I)) + shading.specular(
        col(C), n, light, u, ms=0.4, msm=0.25, msp=msp, intensity=col(I)
    )
    got = shading.phong(col(C), n, light, u, msp=msp, **COEFFICIENTS)
    expected = ambient + direct if cos_nl[0] > 0 else ambient
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=0)


# --------------------------------------------------------------------------------------
# The renderer calls these very functions


def test_the_renderer_shades_with_these_functions(monkeypatch):
    calls = []
    for name in ("ambient", "lambert", "specular"):
        original = getattr(shading, name)

        def spy(*args, _original=original, _name=name, **kwargs):
            calls.append(_name)
            return _original(*args, **kwargs)

        monkeypatch.setattr(shading, name, spy)
    scene = parse_scene(
        "(Material m (color 1 1 1) (ma .2) (ml .5) (ms .5) (msp 10) (mr 0))"
        "(Sphere s (material m)) (Light a (type 0) (color 1 1 1))"
        "(Light d (type 1) (color 1 1 1)) (Camera c)"
        "(G g (I c1 c) (I a1 a) (I d1 d (R 180 0 1 0)) (I s1 s (T 0 0 5))) (Render g)"
    )
    image = raytracer.render(scene, size=(5, 5), spp=1)
    assert image[2, 2].max() > 0.2
    assert set(calls) == {"ambient", "lambert", "specular"}


# --------------------------------------------------------------------------------------
# The teaching API: coefficients by name, and cast_rays' output shaded as it is

COEFFICIENT_NAMES = {"ma", "ml", "ms", "msm", "msp", "intensity", "ambient_light"}
TERMS = {
    # function: (its geometry, by position; its coefficients, by name only)
    "ambient": (["color"], {"ma", "ambient_light"}),
    "lambert": (["color", "cos_nl"], {"ml", "intensity"}),
    "specular_color": (["color"], {"msm"}),
    "highlight": (["normal", "to_light", "view"], {"msp"}),
    "specular": (["color", "normal", "to_light", "view"], {"ms", "msm", "msp", "intensity"}),
    "phong": (["color", "normal", "to_light", "view"], COEFFICIENT_NAMES),
}


@pytest.mark.parametrize("name", sorted(TERMS))
def test_coefficients_are_keyword_only(name):
    geometry, coefficients = TERMS[name]
    parameters = inspect.signature(getattr(shading, name)).parameters.values()
    by_kind = {
        kind: [p.name for p in parameters if p.kind == kind]
        for kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    }
    assert by_kind[inspect.Parameter.POSITIONAL_OR_KEYWORD] == geometry
    assert set(by_kind[inspect.Parameter.KEYWORD_ONLY]) == coefficients
    # Whatever else the function takes, no coefficient can be passed by position.
    for p in parameters:
        if p.name in COEFFICIENT_NAMES:
            assert p.kind == inspect.Parameter.KEYWORD_ONLY, (name, p.name)


def test_the_old_positional_call_is_refused():
    # The pre-issue-12 order, lambert(color, ml, intensity, cos_nl), must not silently
    # compute something else.
    with pytest.raises(TypeError):
        shading.lambert(col(C), np.array([0.5]), col(I), np.array([0.6]))


def test_cast_rays_output_feeds_lambert_directly():
    # An image of rays (3, H, W), H != W, from the origin at a ball off the axis: the
    # hits come back with the same trailing shape and go into shading as they are.
    centre, radius = np.array([0.4, -0.3, -5.0]), 1.5
    world = raytracer.flatten(
        parse_scene(
            "(Material m (color .2 .5 .8) (ml 1)) (Sphere s (radius 1.5) (material m)) (Camera c)"
            "(G g (I c1 c) (I s1 s (T .4 -.3 -5))) (Render g)"
        )
    )
    height, width = 5, 7
    y, x = np.meshgrid(np.linspace(0.4, -0.4, height), np.linspace(-0.4, 0.4, width), indexing="ij")
    directions = np.stack([x, y, -np.ones_like(x)])  # (3, H, W)
    hit = raytracer.cast_rays(world, [0.0, 0.0, 0.0], directions)
    assert hit.t.shape == hit.prim.shape == (height, width)
    assert hit.normal.shape == hit.point.shape == (3, height, width)

    to_light = col([0.48, 0.6, 0.64])[..., None]  # (3, 1, 1): one light for the image
    cos_nl = vecmath.dot(hit.normal, to_light)
    got = shading.lambert(col(C)[..., None], cos_nl, ml=0.5, intensity=col(I)[..., None])
    assert got.shape == (3, height, width)

    # The same, worked out here: the near root of |t u - c| = r and n = (t u - c) / r.
    u = directions / np.linalg.norm(directions, axis=0)
    b = np.einsum("i,ihw->hw", centre, u)
    disc = b * b - (centre @ centre - radius * radius)
    found = disc > 0
    assert 0 < found.sum() < found.size, "the test wants hits and misses"
    np.testing.assert_array_equal(hit.prim >= 0, found)
    assert np.all(hit.prim[~found] == NO_HIT)
    t = b - np.sqrt(np.where(found, disc, 0.0))
    n = (t * u - centre[:, None, None]) / radius
    expected = 0.5 * C[:, None, None] * I[:, None, None] * np.maximum(0.0, vecmath.dot(n, to_light))
    np.testing.assert_allclose(got[:, found], expected[:, found], rtol=1e-12, atol=1e-15)
    # Seen from outside, the normal that faces the ray is the outward one.
    assert np.all(vecmath.dot(hit.normal, u)[found] < 0)
    assert np.all(hit.outward[found] == 1.0)

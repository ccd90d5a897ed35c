"""The penumbra test: points that see all of an area light, or none, settled without rays.

The test may only decide where every shadow ray would agree: checked against brute
force (every sample's segment against every sphere, in float64 with a margin far below
the test's own), and through whole renders that must not change by a bit when it is
switched off.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.lights import penumbra
from raytracer.lights.penumbra import Blockers, classify, min_along
from raytracer.scene import load_scene, parse_scene
from tests.helpers import SCENES, SHARED

COURSE = SHARED / "cs148" / "scenes"

# ---------------------------------------------------------------------------------------
# min_along: the closed form against a dense scan


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-10, 10), min_size=3, max_size=3),
    st.lists(st.floats(-10, 10), min_size=3, max_size=3),
    st.floats(-20, 20),
)
def test_min_along_is_the_minimum_over_the_segment(w, v, beta):
    w, v = np.array(w)[:, None], np.array(v)[:, None]
    s = np.linspace(0.0, 1.0, 20001)
    scan = np.linalg.norm(w - s * v, axis=0) + beta * s
    found = float(min_along(w, v, beta)[0])
    # Never above the true minimum (the scan's, up to its spacing), never below it.
    spacing = (np.linalg.norm(v) + abs(beta)) / 20000
    assert found <= scan.min() + 1e-9
    assert found >= scan.min() - spacing - 1e-9


def test_min_along_of_a_degenerate_axis_is_the_distance_to_the_apex():
    w, v = np.array([[3.0], [4.0], [0.0]]), np.zeros((3, 1))
    assert min_along(w, v, 0.5).tolist() == [5.0]


# ---------------------------------------------------------------------------------------
# classify: conservative against brute force


def _segment_meets_ball(a, b, c, r) -> np.ndarray:
    """Whether segments a -> b ``(3, K)`` meet the ball (c, r), in float64."""
    d = b - a
    dd = (d * d).sum(axis=0)
    t = np.clip(((c[:, None] - a) * d).sum(axis=0) / dd, 0.0, 1.0)
    return np.linalg.norm(a + t * d - c[:, None], axis=0) <= r


def _square_samples(q, u, v, rng, n=400):
    """Points all over the square (centre q, edges u, v), corners included."""
    a, b = rng.random((2, n)) - 0.5
    a[:4], b[:4] = [-0.5, -0.5, 0.5, 0.5], [-0.5, 0.5, -0.5, 0.5]
    return q[:, None] + a * u[:, None] + b * v[:, None]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.01, 3.0), st.floats(1e-3, 1e3))
def test_points_called_lit_or_dark_are_so_for_every_sample(seed, side, scale):
    rng = np.random.default_rng(seed)
    k, m = 6, 300
    center = rng.normal(size=(3, k)) * 2 * scale
    radius = rng.uniform(0.2, 1.5, k) * scale
    solid = rng.random(k) < 0.8
    blockers = Blockers(center, radius, solid)
    q = np.array([0.0, 6.0, 0.0]) * scale
    u, v = np.array([side, 0.0, 0.0]) * scale, np.array([0.0, 0.3 * side, side]) * scale
    reach = 0.5 * (np.linalg.norm(u) + np.linalg.norm(v))
    points = rng.normal(size=(3, m)) * 3 * scale
    band = np.full(m, 1e-12 * scale)
    exclude = np.full(m, -1)
    lit, dark = classify(blockers, points, band, exclude, q[:, None], reach)
    assert not (lit & dark).any()
    samples = _square_samples(q, u, v, rng)
    for j in np.flatnonzero(lit | dark):
        a = np.repeat(points[:, j : j + 1], samples.shape[1], axis=1)
        meets = np.stack(
            [_segment_meets_ball(a, samples, center[:, i], radius[i]) for i in range(k)]
        )
        if lit[j]:
            assert not meets.any(), f"point {j} called lit, but a sample is blocked"
        else:
            blocked = (meets & solid[:, None]).any(axis=0)
            assert blocked.all(), f"point {j} called dark, but a sample is seen"


def test_a_point_on_its_own_sphere_leaves_that_sphere_out():
    blockers = Blockers(np.zeros((3, 1)), np.ones(1), np.ones(1, dtype=bool))
    point = np.array([[0.0], [1.0], [0.0]])  # the top of the ball, the light above
    light = np.array([[0.0], [5.0], [0.0]])
    lit, dark = classify(blockers, point, np.full(1, 1e-15), np.array([0]), light, 0.5)
    assert lit.tolist() == [True] and dark.tolist() == [False]
    # Not excluded (its own rays would test it): undecided, so traced.
    lit, dark = classify(blockers, point, np.full(1, 1e-15), np.array([-1]), light, 0.5)
    assert lit.tolist() == [False] and dark.tolist() == [False]


def test_a_ball_between_point_and_light_makes_it_dark_only_if_it_covers_the_light():
    blockers = Blockers(np.array([[0.0], [2.5], [0.0]]), np.array([1.0]), np.ones(1, dtype=bool))
    point, light, band = np.zeros((3, 1)), np.array([[0.0], [5.0], [0.0]]), np.zeros(1)
    assert classify(blockers, point, band, np.array([-1]), light, 0.2)[1].tolist() == [True]
    # A light wider than the ball's shadow cone: part of it is seen.
    lit, dark = classify(blockers, point, band, np.array([-1]), light, 3.0)
    assert not lit[0] and not dark[0]
    # A transparent ball never makes a point dark.
    clear = Blockers(blockers.center, blockers.radius, np.zeros(1, dtype=bool))
    assert classify(clear, point, band, np.array([-1]), light, 0.2)[1].tolist() == [False]


# ---------------------------------------------------------------------------------------
# Renders: the same bits with and without the test


def _without_penumbra(monkeypatch):
    # More primitives than any block has: every point is traced, sample by sample.
    monkeypatch.setattr(penumbra, "MAX_PRIMITIVES", -1)


PANEL_GLASS = """
(Material floor (color .8 .8 .8) (ma .2) (ml .7) (ms .2) (msp 20))
(Material glass (color .9 .9 1) (ma .1) (ml .2) (ms .5) (msp 80) (mt .7) (mtn 1.4))
(Material ball (color .8 .3 .2) (ma .2) (ml .7) (ms .3) (msp 30) (mr .3))
(Light amb (type 0) (color .2 .2 .2))
(Light panel (type 3) (color 3 3 3) (falloff 1) (deaddistance .5) (size 2))
(Sphere wall (radius 50) (material floor))
(Sphere g (radius .8) (material glass))
(Sphere b (radius .6) (material ball))
(Camera c (l -.5) (r .5) (b -.5) (t .5) (n 1))
(G root (I c1 c (T 0 1 6)) (I a amb) (I p panel (R 25 1 0 0) (T 0 4 1))
        (I w wall (T 0 -51 0)) (I g1 g (T -.8 0 0)) (I b1 b (T .9 -.2 .5)))
(Render root)
"""


@pytest.mark.parametrize(("jitter", "dtype"), [(False, np.float64), (True, np.float32)])
def test_renders_are_the_same_without_the_test(monkeypatch, jitter, dtype):
    scene = parse_scene(PANEL_GLASS)
    options = {"size": (40, 40), "spp": 1, "depth": 2, "jitter": jitter, "seed": 3, "dtype": dtype}
    fast = raytracer.render_full(scene, **options)
    assert fast.stats.decided_by_light["area"] > 0 < fast.stats.shadow_by_light["area"]
    _without_penumbra(monkeypatch)
    slow = raytracer.render_full(scene, **options)
    np.testing.assert_array_equal(fast.image, slow.image)
    assert slow.stats.decided_by_light["area"] == 0


def test_our_panel_scene_renders_the_same_without_the_test(monkeypatch):
    scene = load_scene(SCENES / "panel.scd")
    fast = raytracer.render(scene, size=(48, 48), spp=1, depth=3)
    _without_penumbra(monkeypatch)
    np.testing.assert_array_equal(fast, raytracer.render(scene, size=(48, 48), spp=1, depth=3))


@pytest.mark.shared
def test_the_course_area_scene_renders_the_same_without_the_test(monkeypatch):
    if not (COURSE / "area_0.15.scd").exists():
        pytest.skip("the course files are not available")
    scene = load_scene(COURSE / "area_0.15.scd")
    options = {"size": (48, 48), "spp": 1, "depth": 3}
    fast = raytracer.render(scene, **options)
    _without_penumbra(monkeypatch)
    np.testing.assert_array_equal(fast, raytracer.render(scene, **options))

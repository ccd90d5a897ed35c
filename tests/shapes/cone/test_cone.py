"""Tests of :mod:`raytracer.shapes.cone`: the ``Cone`` command and its kernel.

* the command's defaults and errors (the reader is the cylinder's, tested in full in
  ``test_cylinder.py``);
* the kernel on analytic cases: the side and its normal, the base, the apex (a singular
  point with a finite normal, the axis), lines steeper than the side (which cross both
  nappes of the double cone: only the lower one is the solid), lines parallel to a
  side; an open cone seen from inside; ``intersect_all`` against ``intersect_pairs``;
  float32;
* renders against the reference tracer (``tests/shapes/cone/reference.py``), many cones in the
  BVH.

The numerical properties are in ``tests/shapes/cylinder/test_robustness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from raytracer.core.errors import SceneError
from raytracer.scene import parse_scene
from raytracer.shapes.cone import Cone, ConeSet
from raytracer.world.model import flatten
from tests.helpers import (
    assert_bvh_renders_as_brute_force,
    assert_matches_reference,
    cast,
    gallery,
    kind_set,
    lattice,
    one_kind_scene,
    unit,
)

# --------------------------------------------------------------------------------------
# The command


def test_defaults_are_a_unit_cone_up_the_y_axis():
    scene = parse_scene(one_kind_scene("(Cone k (material m))", "(I k1 k)"))
    k = scene.definitions["k"]
    assert isinstance(k, Cone)
    assert (k.radius, k.bottom, k.top, k.open) == (1.0, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), False)
    s = flatten(scene).of_kind("cone")
    assert isinstance(s, ConeSet) and s.count == 1
    lo, hi = s.bounds()
    np.testing.assert_allclose(lo, [[-1, 0, -1]], atol=1e-14)
    np.testing.assert_allclose(hi, [[1, 1, 1]], atol=1e-14)


@pytest.mark.parametrize(
    ("definition", "message"),
    [
        ("(Cone k (radius -1) (material m))", "a cone's radius must be positive"),
        ("(Cone k (top 0 0 0) (bottom 0 0 0) (material m))", "a cone's top and bottom"),
        ("(Cone k (radius 1))", "cone 'k' has no \\(material"),
    ],
)
def test_bad_definitions_are_located_scene_errors(definition, message):
    with pytest.raises(SceneError, match=message) as error:
        parse_scene(f"(Material m)\n{definition} (G g) (Render g)")
    assert error.value.where.line == 2


# --------------------------------------------------------------------------------------
# The kernel on analytic cases

# Apex at y = 1, base of radius 2 at y = -1: the side is at 45 degrees to the axis, and
# at height y the radius is 1 - y.
SPIKE = one_kind_scene("(Cone k (radius 2) (bottom 0 -1 0) (top 0 1 0) (material m))", "(I k1 k)")
OPEN_SPIKE = SPIKE.replace("(material m))", "(open 1) (material m))")


def test_side_base_and_apex_at_their_distances_with_their_normals():
    t, n, outward = cast(
        SPIKE,
        [(5, 0, 0), (0.5, -4, 0), (0, 6, 0), (0, 0, 0)],
        [(-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1)],
    )
    # At y = 0 the radius is 1; the side's outward normal is (1, 1, 0) / sqrt(2).
    np.testing.assert_allclose(t, [4, 3, 5, 1], rtol=1e-14)
    expected = [(1, 1, 0), (0, -1, 0), (0, 1, 0), (0, -1, -1)]
    expected = [np.array(v) / np.linalg.norm(v) for v in expected]
    np.testing.assert_allclose(n.T, expected, atol=1e-14)
    assert outward.tolist() == [1, 1, 1, -1]


def test_the_apex_normal_is_the_axis_through_the_inverse_transpose():
    # Stretched and sheared: the apex normal is the normal of the plane through the
    # apex perpendicular to the axis, as placed: finite and unit.
    text = one_kind_scene(
        "(Cone k (radius 1) (bottom 0 0 0) (top 0 0 1) (material m))",
        "(I k1 k (S 1 3 .5) (Xform 1 .4 0 0  0 1 0 0  0 0 1 0  0 0 0 1) (T 0 0 -3))",
    )
    t, n, outward = cast(text, [(0, 0, 5)], [(0, 0, -1)])
    assert t[0] == pytest.approx(7.5, rel=1e-14)
    assert np.isfinite(n).all() and np.linalg.norm(n[:, 0]) == pytest.approx(1, rel=1e-15)
    np.testing.assert_allclose(n[:, 0], [0, 0, 1], atol=1e-15)
    assert outward[0] == 1


def test_a_steep_line_meets_only_the_lower_nappe():
    # Steeper than the side (45 degrees): the line also crosses the mirror cone above
    # the apex, which is not part of the solid.
    # It crosses the mirror cone at (1/3, 4/3, 0), then the solid's side at (1, 0, 0).
    d = unit([0.5, -1, 0])
    t, _, _ = cast(OPEN_SPIKE, [(-1, 4, 0)], [d])
    np.testing.assert_allclose(np.array([-1, 4, 0]) + t[0] * d, [1, 0, 0], atol=1e-14)
    # From below the base, up the axis: the base, then (open) the apex from inside.
    t, _, outward = cast(OPEN_SPIKE, [(0, -3, 0)], [(0, 1, 0)])
    assert t.tolist() == [4.0] and outward.tolist() == [-1]


def test_a_line_parallel_to_the_side_crosses_it_once():
    # The side's direction is (2, -2, 0) / |.| (from the apex (0, 1) to the rim (2, -1)).
    d = unit([1, -1, 0])
    for shift in (-0.5, 0.3):
        origin = np.array([0.0, 1.0 + shift, 0.0]) - 3 * d  # a line parallel to the side
        t, _, _ = cast(OPEN_SPIKE, [origin], [d])
        if shift < 0:  # it enters through the far side, then runs inside to the open base
            assert np.isfinite(t[0])
            point = origin + t[0] * d
            assert np.hypot(point[0], point[2]) == pytest.approx(1 - point[1], abs=1e-12)
        else:  # above the apex's side: it meets only the mirror cone
            assert t[0] == np.inf


def test_an_open_cone_shows_its_inside():
    t, n, outward = cast(OPEN_SPIKE, [(0.2, -3, 0)], [unit([0.1, 1, 0])])
    assert np.isfinite(t[0]) and outward[0] == -1 and n[:, 0] @ unit([0.1, 1, 0]) < 0


def test_all_rays_against_all_and_pairs_agree_to_the_bit():
    rng = np.random.default_rng(3)
    text = one_kind_scene(
        "(Cone k (radius .7) (bottom 0 -1 0) (top .3 1 .2) (material m))"
        " (Cone o (radius .5) (open 1) (material m))",
        *(
            f"(I i{i} {'ko'[i % 2]} (S 1 {1 + i / 4} .8) (R {40 * i} 1 1 0) (T {i - 3} 0 -1))"
            for i in range(8)
        ),
    )
    for shape in kind_set(text, "cone").shapes(0):
        n, p = 500, len(shape.ids)
        o = rng.normal(size=(3, n)) * 4
        d = unit(rng.normal(size=(3, n)) - o / 4)
        t_min, t_max = np.zeros(n), np.full(n, np.inf)
        every = shape.intersect_all(o, d, t_min, t_max)
        assert np.isfinite(every).any()
        prims = np.repeat(np.arange(p), n)
        pairs = shape.intersect_pairs(
            prims, np.tile(o, p), np.tile(d, p), np.tile(t_min, p), np.tile(t_max, p)
        )
        assert np.array_equal(every.ravel(), pairs)


def test_float32_is_finite_and_close_to_float64():
    rng = np.random.default_rng(4)
    text = one_kind_scene(
        "(Cone k (radius .7) (bottom 0 -1 0) (top .3 1 .2) (material m))",
        *(f"(I i{i} k (S 1 {1 + i / 4} .8) (R {40 * i} 1 1 0) (T {i - 3} 0 -1))" for i in range(6)),
    )
    s64 = kind_set(text, "cone")
    (shape64,), (shape32,) = s64.shapes(0), s64.astype(np.float32).shapes(0)
    n = 2000
    o = rng.normal(size=(3, n)) * 4
    d = unit(rng.normal(size=(3, n)) - o / 4)
    t64 = shape64.intersect_all(o, d, np.zeros(n), np.full(n, np.inf))
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    t32 = shape32.intersect_all(o32, d32, np.zeros(n, np.float32), np.full(n, np.inf, np.float32))
    assert t32.dtype == np.float32 and not np.isnan(t32).any()
    both = np.isfinite(t64) & np.isfinite(t32)
    assert both.sum() > 0.98 * np.isfinite(t64).sum()
    np.testing.assert_allclose(t32[both], t64[both], rtol=1e-4, atol=1e-4)
    prim, ray = np.nonzero(np.isfinite(t32))
    s = shape32.surface(prim, o32[:, ray], d32[:, ray], t32[prim, ray])
    assert s.point.dtype == np.float32 and np.isfinite(s.normal).all()


# --------------------------------------------------------------------------------------
# Renders

CONES = """
(Cone spike (radius .45) (bottom 0 -1 0) (top 0 .9 0) (material red))
(Cone funnel (radius .6) (bottom 0 .7 0) (top 0 -.2 0) (material glass))
(Cone horn (radius .3) (bottom -.5 0 0) (top .5 .2 0) (open 1) (material floor))
"""
CONE_INSTANCES = """
(I k1 spike (S 1.4 1 .6) (R 25 0 1 0) (T -1.4 0 -1))
(I k2 spike (S -1 1 1) (Xform 1 .3 0 0  0 1 0 0  0 0 1 0  0 0 0 1) (T 1.5 0 -1.5))
(I f1 funnel (T .2 -.8 .3))
(I h1 horn (R 70 0 0 1) (S 1 1 -1.5) (T -.3 .2 -.5))
"""


@pytest.mark.parametrize("depth", [0, 3])
def test_cones_render_as_the_reference_tracer_says(depth):
    assert_matches_reference(gallery(CONES, CONE_INSTANCES), size=(32, 32), depth=depth)


def test_many_cones_go_into_the_bvh_and_render_the_same():
    text = gallery(CONES, lattice("spike", 20) + " " + lattice("horn", 6).replace("(I i", "(I h"))
    assert_bvh_renders_as_brute_force(text)

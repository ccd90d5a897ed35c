"""Tests of :mod:`raytracer.shapes.cylinder` and what it shares in :mod:`raytracer.shapes.axial`.

* the ``Cylinder`` command: defaults, located errors, ``(open k)``;
* the frame that folds a definition into the canonical cylinder, and the set's arrays
  (ids, the split into closed and open shapes, bounds that hold the surface);
* the kernel on analytic cases: sides, caps, a ray down the axis, an open cylinder seen
  from inside; ``intersect_all`` against ``intersect_pairs``; float32;
* renders against the reference tracer (``tests/shapes/cylinder/reference.py``) with cylinders
  stretched, sheared, mirrored, open and made of glass, and many of them in the BVH;
* the student's glass beakers (``Aakash1312+RayTracer/data/cylinder.scd``).

The numerical properties (error bands, nearest roots, spawned rays, hard cases) are in
``tests/shapes/cylinder/test_robustness.py``, for cylinders and cones alike.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.core.errors import SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene
from raytracer.shapes import axial
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.cylinder import Cylinder, CylinderSet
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

STUDENT = "cs148/students/Aakash1312+RayTracer/data/cylinder.scd"

# --------------------------------------------------------------------------------------
# Helpers (tests/shapes/cone/test_cone.py uses them too)


# --------------------------------------------------------------------------------------
# The command


def test_defaults_are_a_unit_cylinder_up_the_y_axis():
    scene = parse_scene(one_kind_scene("(Cylinder k (material m))", "(I k1 k)"))
    k = scene.definitions["k"]
    assert isinstance(k, Cylinder)
    assert (k.radius, k.bottom, k.top, k.open) == (1.0, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), False)
    s = flatten(scene).of_kind("cylinder")
    assert isinstance(s, CylinderSet) and isinstance(s, ShapeSet) and s.count == 1
    w = s.world_from_object[0]
    np.testing.assert_allclose(w @ [0, 0, 0, 1], [0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(w @ [0, 0, 1, 1], [0, 1, 0], atol=1e-15)
    # A rim point is at distance 1 from the axis, level with the bottom.
    rim = w @ [np.cos(0.3), np.sin(0.3), 0, 1]
    assert rim[1] == pytest.approx(0, abs=1e-15)
    assert np.hypot(rim[0], rim[2]) == pytest.approx(1, rel=1e-15)


@pytest.mark.parametrize(
    ("definition", "message", "at"),
    [
        ("(Cylinder k (radius 0) (material m))", "radius must be positive, got 0", "0)"),
        ("(Cylinder k (radius -2) (material m))", "radius must be positive, got -2", "-2"),
        ("(Cylinder k (top 1 2 3) (bottom 1 2 3) (material m))", "no height", "1 2 3) (b"),
        ("(Cylinder k (top 0 0 0) (material m))", "no height", "0 0 0"),
        ("(Cylinder k (radius 1e-30) (material m))", "too flat or too thin", "1e-30"),
        ("(Cylinder k (radius 2))", "cylinder 'k' has no \\(material", "(Cylinder"),
        ("(Cylinder k (top 1 2) (material m))", "missing number: \\(top x y z\\) needs 3", ") ("),
    ],
)
def test_bad_definitions_are_located_scene_errors(definition, message, at):
    text = f"(Material m (color 1 1 1))\n{definition} (G g) (Render g)"
    with pytest.raises(SceneError, match=message) as error:
        parse_scene(text)
    assert (error.value.where.line, error.value.where.col) == (2, definition.index(at) + 1)


def test_a_cylinder_is_not_a_material():
    with pytest.raises(SceneError, match="'k' is a cylinder, not a material"):
        parse_scene(
            "(Material q) (Cylinder k (material q)) (Sphere s (material k)) (G g) (Render g)"
        )


@pytest.mark.parametrize(
    ("k", "is_open", "warns"), [(0, False, False), (1, True, False), (2, False, True)]
)
def test_open_takes_0_or_1(k, is_open, warns):
    text = one_kind_scene(f"(Cylinder k (open {k}) (material m))", "(I k1 k)")
    if warns:
        with pytest.warns(SceneWarning, match=r"1:53: \(open k\) takes 0 or 1, got 2"):
            scene = parse_scene(text)
    else:
        scene = parse_scene(text)
    assert scene.definitions["k"].open is is_open


def test_unknown_sub_commands_warn():
    with pytest.warns(SceneWarning, match="unknown sub-command 'height' in Cylinder"):
        parse_scene(one_kind_scene("(Cylinder k (height 3) (material m))", "(I k1 k)"))


# --------------------------------------------------------------------------------------
# The frame and the set

points = st.tuples(*[st.floats(-50, 50)] * 3).map(np.array)


@settings(max_examples=100, deadline=None)
@given(points, points, st.floats(1e-3, 1e3))
def test_the_frame_maps_the_canonical_solid_onto_the_segment(bottom, top, radius):
    height = np.linalg.norm(top - bottom)
    if not height > 1e-6:
        return
    f = axial.frame(bottom, top, radius)
    scale = np.abs(bottom).max() + np.abs(top).max() + radius
    np.testing.assert_allclose(f[:3, 3], bottom, atol=1e-14 * scale)
    np.testing.assert_allclose(f[:3] @ [0, 0, 1, 1], top, atol=1e-14 * scale)
    across = f[:3, :2]
    # r e1, r e2: across the axis, of length r, at right angles, right-handed.
    np.testing.assert_allclose(across.T @ (top - bottom), 0, atol=1e-12 * radius * height)
    np.testing.assert_allclose(
        across.T @ across, radius**2 * np.eye(2), rtol=1e-13, atol=1e-13 * radius**2
    )
    assert np.linalg.det(f[:3, :3]) > 0


def test_closed_and_open_ones_become_two_shapes_and_keep_their_ids():
    text = one_kind_scene(
        "(Cylinder k (material m)) (Cylinder o (open 1) (material m))",
        "(I a k) (I b o (T 3 0 0)) (I c k (T 6 0 0)) (I d o (T 9 0 0))",
    )
    s = kind_set(text, "cylinder")
    assert s.open.tolist() == [False, True, False, True]
    shapes = s.shapes(first_id=7)
    assert all(isinstance(x, Shape) for x in shapes)
    assert [x.closed for x in shapes] == [True, False]
    assert [x.ids.tolist() for x in shapes] == [[7, 9], [8, 10]]
    assert all(x.convex is True for x in shapes)
    picked = shapes[0].select(np.array([1]))
    assert picked.ids.tolist() == [9] and picked.closed


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_bounds_hold_the_surface_and_are_tight(seed):
    rng = np.random.default_rng(seed)
    world = rng.normal(size=(3, 3, 4)) * 10.0 ** rng.uniform(-2, 2, (3, 3, 1))
    world[:, :, 3] = rng.uniform(-100, 100, (3, 3))
    for top_radius in (1.0, 0.0):  # a cylinder, a cone
        lo, hi = axial.end_disc_bounds(world, top_radius)
        # Points all over the surface: the two rims, the caps and the side.
        n = 1000
        angle = rng.uniform(0, 2 * np.pi, 5 * n)
        z = np.concatenate([np.zeros(2 * n), np.ones(2 * n), rng.random(n)])
        r0, r1 = rng.random(n), rng.random(n) * top_radius
        side = 1 - z[4 * n :] * (1 - top_radius)
        rho = np.concatenate([np.ones(n), r0, np.full(n, top_radius), r1, side])
        p = np.stack([rho * np.cos(angle), rho * np.sin(angle), z, np.ones_like(z)])
        on = world @ p  # (3 shapes, 3, points)
        assert (on >= lo[:, :, None]).all() and (on <= hi[:, :, None]).all()
        # Tight: the samples reach within 1% of every face of the box.
        size = hi - lo
        assert (on.min(axis=2) - lo <= 0.01 * size).all()
        assert (hi - on.max(axis=2) <= 0.01 * size).all()


# --------------------------------------------------------------------------------------
# The kernel on analytic cases

BEAKER = one_kind_scene(
    "(Cylinder k (radius 2) (bottom 0 -1 0) (top 0 1 0) (material m))", "(I k1 k)"
)
OPEN_BEAKER = BEAKER.replace("(material m))", "(open 1) (material m))")


def test_side_and_caps_at_their_distances_with_their_normals():
    t, n, outward = cast(
        BEAKER,
        [(5, 0.5, 0), (0, 5, 0), (1.5, -4, 0.5), (0, 0.5, 0), (-7, 0, 7)],
        [(-1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, 1), unit([1, 0, -1])],
    )
    s = np.sqrt(2)
    np.testing.assert_allclose(t, [3, 4, 3, 2, 7 * s - 2], rtol=1e-14)
    np.testing.assert_allclose(
        n.T, [(1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, -1), (-1 / s, 0, 1 / s)], atol=1e-14
    )
    assert outward.tolist() == [1, 1, 1, -1, 1]  # the fourth starts inside


def test_a_ray_down_the_axis_hits_the_cap_and_an_open_cylinder_lets_it_through():
    for dx in (0.0, 1.0, 1.999999):
        t, n, _ = cast(BEAKER, [(dx, 7, 0)], [(0, -1, 0)])
        assert t.tolist() == [6.0] and n[:, 0].tolist() == [0, 1, 0]
    t, _, _ = cast(OPEN_BEAKER, [(1.0, 7, 0)], [(0, -1, 0)])
    assert t.tolist() == [np.inf]


def test_an_open_cylinder_shows_its_inner_wall_facing_the_ray():
    # In through the open top, at a slant: the first hit is the far inner wall, at x = 2.
    d = unit([1, -0.5, 0])
    t, n, outward = cast(OPEN_BEAKER, [(-1, 1.5, 0)], [d])
    assert t[0] == pytest.approx(3 * np.sqrt(1.25), rel=1e-14)
    assert outward[0] == -1 and n[:, 0] @ d < 0  # flipped to face the ray
    np.testing.assert_allclose(n[:, 0], [-1, 0, 0], atol=1e-14)


def test_the_caps_rim_and_a_ray_in_a_caps_plane_stay_finite():
    t, n, _ = cast(
        BEAKER,
        [(-5, 1, 2), (-5, 1, 0), (-5, 1 + 1e-300, 0), (2, 5, 0)],
        [(1, 0, 0), (1, 0, 0), (1, 0, 0), (0, -1, 0)],
    )
    assert not np.isnan(t).any()
    assert np.isfinite(n[:, np.isfinite(t)]).all()
    assert t[3] == 4.0 or t[3] == np.inf  # down the side's line, on the rim


def test_all_rays_against_all_and_pairs_agree_to_the_bit():
    rng = np.random.default_rng(5)
    text = one_kind_scene(
        "(Cylinder k (radius .7) (bottom 0 -1 0) (top .3 1 .2) (material m))"
        " (Cylinder o (radius .5) (open 1) (material m))",
        *(
            f"(I i{i} {'ko'[i % 2]} (S 1 {1 + i / 4} .8) (R {40 * i} 1 1 0) (T {i - 3} 0 -1))"
            for i in range(8)
        ),
    )
    for shape in kind_set(text, "cylinder").shapes(0):
        n = 500
        o = rng.normal(size=(3, n)) * 4
        d = unit(rng.normal(size=(3, n)) - o / 4)
        t_min, t_max = np.zeros(n), np.full(n, np.inf)
        every = shape.intersect_all(o, d, t_min, t_max)
        assert every.shape == (len(shape.ids), n) and np.isfinite(every).any()
        prims = np.repeat(np.arange(len(shape.ids)), n)
        pairs = shape.intersect_pairs(
            prims,
            np.tile(o, len(shape.ids)),
            np.tile(d, len(shape.ids)),
            np.tile(t_min, len(shape.ids)),
            np.tile(t_max, len(shape.ids)),
        )
        assert np.array_equal(every.ravel(), pairs)
        shared = shape.intersect_all(o[:, :1], d, t_min, t_max)
        assert np.array_equal(shared[:, 0], every[:, 0])


def test_float32_is_finite_and_close_to_float64():
    rng = np.random.default_rng(9)
    text = one_kind_scene(
        "(Cylinder k (radius .7) (bottom 0 -1 0) (top .3 1 .2) (material m))",
        *(f"(I i{i} k (S 1 {1 + i / 4} .8) (R {40 * i} 1 1 0) (T {i - 3} 0 -1))" for i in range(6)),
    )
    s64 = kind_set(text, "cylinder")
    (shape64,), (shape32,) = s64.shapes(0), s64.astype(np.float32).shapes(0)
    o = rng.normal(size=(3, 2000)) * 4
    d = unit(rng.normal(size=(3, 2000)) - o / 4)
    t64 = shape64.intersect_all(o, d, np.zeros(2000), np.full(2000, np.inf))
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    t32 = shape32.intersect_all(
        o32, d32, np.zeros(2000, np.float32), np.full(2000, np.inf, np.float32)
    )
    assert t32.dtype == np.float32 and not np.isnan(t32).any()
    both = np.isfinite(t64) & np.isfinite(t32)
    assert both.sum() > 0.98 * np.isfinite(t64).sum()  # only grazing rays may differ
    np.testing.assert_allclose(t32[both], t64[both], rtol=1e-4, atol=1e-4)
    prim, ray = np.nonzero(np.isfinite(t32))
    s = shape32.surface(prim, o32[:, ray], d32[:, ray], t32[prim, ray])
    assert s.point.dtype == np.float32 and np.isfinite(s.normal).all() and np.isfinite(s.band).all()


# --------------------------------------------------------------------------------------
# Renders

CYLINDERS = """
(Cylinder tall (radius .35) (bottom 0 -1 0) (top 0 .8 0) (material red))
(Cylinder jar (radius .6) (bottom 0 0 0) (top 0 .7 0) (material glass))
(Cylinder pipe (radius .3) (bottom -.5 0 0) (top .5 .2 0) (open 1) (material floor))
"""
CYLINDER_INSTANCES = """
(I t1 tall (S 1.4 1 .6) (R 25 0 1 0) (T -1.4 0 -1))
(I t2 tall (S -1 1 1) (Xform 1 .3 0 0  0 1 0 0  0 0 1 0  0 0 0 1) (T 1.5 0 -1.5))
(I j1 jar (T .2 -1 .3))
(I p1 pipe (R 70 0 0 1) (S 1 1 -1.5) (T -.3 .2 -.5))
"""


@pytest.mark.parametrize("depth", [0, 3])
def test_cylinders_render_as_the_reference_tracer_says(depth):
    assert_matches_reference(gallery(CYLINDERS, CYLINDER_INSTANCES), size=(32, 32), depth=depth)


def test_many_cylinders_go_into_the_bvh_and_render_the_same():
    text = gallery(
        CYLINDERS, lattice("tall", 20) + " " + lattice("pipe", 6).replace("(I i", "(I p")
    )
    assert_bvh_renders_as_brute_force(text)


def test_the_students_glass_beakers(shared_dir):
    path = shared_dir / STUDENT
    if not path.is_file():
        pytest.skip(f"{STUDENT} is not available")
    with pytest.warns(SceneWarning, match="undefined 'dir'"):
        scene = load_scene(path)
    world = flatten(scene)
    assert world.primitive_counts()["cylinder"] == 4
    image = raytracer.render(scene, size=(32, 32), spp=1, depth=2)
    assert np.isfinite(image).all()
    # The big beaker (glass, lit from inside its base) stands in the lower right.
    assert image[22:28, 18:28].mean() > image[22:28, 4:10].mean() * 0.5

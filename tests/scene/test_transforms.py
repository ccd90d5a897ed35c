"""Instance transforms (SPEC.md section 1): T, S, R, Xform, their order and nesting.

Points are column vectors, ``M @ (x, y, z, 1)``. The first transform listed acts first;
nested groups compose parent x child.
"""

import math

import numpy as np
import pytest

from raytracer.core.errors import Location
from raytracer.scene import parse_scene, transforms
from raytracer.scene.model import Transform
from raytracer.world.model import flatten

AT = Location("t.scd", 1, 1)


def t(kind, *values):
    return Transform(kind, tuple(float(v) for v in values), AT)


def apply(m, p):
    return (m @ [*p, 1.0])[:3]


def test_translate_moves_points_and_leaves_vectors():
    m = transforms.matrix(t("T", 1, -2, 3))
    assert apply(m, (1, 1, 1)).tolist() == [2.0, -1.0, 4.0]
    assert (m @ [1.0, 1.0, 1.0, 0.0]).tolist() == [1.0, 1.0, 1.0, 0.0]
    assert m[3].tolist() == [0, 0, 0, 1]


def test_scale_scales_each_axis():
    m = transforms.matrix(t("S", 2, 3, -4))
    assert np.array_equal(m, np.diag([2.0, 3.0, -4.0, 1.0]))


@pytest.mark.parametrize(
    "axis, before, after",
    [
        # Counter-clockwise when the axis points at the viewer (right-hand rule):
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),  # x -> y about z
        ((1, 0, 0), (0, 1, 0), (0, 0, 1)),  # y -> z about x
        ((0, 1, 0), (0, 0, 1), (1, 0, 0)),  # z -> x about y
        ((0, 0, -1), (1, 0, 0), (0, -1, 0)),  # about -z: clockwise seen from +z
        ((0, 0, 7), (1, 0, 0), (0, 1, 0)),  # the axis is normalised
    ],
)
def test_rotation_is_counter_clockwise_about_its_axis(axis, before, after):
    m = transforms.matrix(t("R", 90, *axis))
    np.testing.assert_allclose(apply(m, before), after, rtol=0, atol=1e-15)


def test_rotation_by_an_arbitrary_angle():
    # 30 degrees about z: (1, 0, 0) -> (cos 30, sin 30, 0).
    m = transforms.matrix(t("R", 30, 0, 0, 1))
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    np.testing.assert_allclose(apply(m, (1, 0, 0)), (c, s, 0), rtol=0, atol=1e-15)
    # A third of a turn about (1, 1, 1) cycles the axes x -> y -> z -> x.
    third = transforms.matrix(t("R", 120, 1, 1, 1))
    np.testing.assert_allclose(apply(third, (1, 0, 0)), (0, 1, 0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(apply(third, (0, 0, 1)), (1, 0, 0), rtol=0, atol=1e-15)


def test_rotations_are_orthonormal_and_keep_the_axis():
    rng = np.random.default_rng(0)
    for _ in range(20):
        axis = rng.normal(size=3)
        m = transforms.rotate(rng.uniform(-720, 720), axis)
        np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), rtol=0, atol=1e-14)
        assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(m[:3, :3] @ axis, axis, rtol=0, atol=1e-14)


def test_a_zero_rotation_axis_is_refused():
    with pytest.raises(ValueError, match="axis"):
        transforms.rotate(30, (0, 0, 0))


def test_xform_is_row_major():
    m = transforms.matrix(t("Xform", *range(16)))
    assert m[0].tolist() == [0, 1, 2, 3]
    assert m[1, 3] == 7 and m[3, 0] == 12
    # So the translation is the last column: (Xform 1 0 0 5 0 1 0 6 0 0 1 7 0 0 0 1).
    move = transforms.matrix(t("Xform", 1, 0, 0, 5, 0, 1, 0, 6, 0, 0, 1, 7, 0, 0, 0, 1))
    assert apply(move, (0, 0, 0)).tolist() == [5.0, 6.0, 7.0]


def test_the_first_listed_transform_acts_first():
    scale_then_move = transforms.compose([t("S", 2, 2, 2), t("T", 1, 0, 0)])
    move_then_scale = transforms.compose([t("T", 1, 0, 0), t("S", 2, 2, 2)])
    assert apply(scale_then_move, (1, 0, 0)).tolist() == [3.0, 0.0, 0.0]
    assert apply(move_then_scale, (1, 0, 0)).tolist() == [4.0, 0.0, 0.0]
    # Rotate then move vs move then rotate (90 degrees about z).
    rm = transforms.compose([t("R", 90, 0, 0, 1), t("T", 1, 0, 0)])
    mr = transforms.compose([t("T", 1, 0, 0), t("R", 90, 0, 0, 1)])
    np.testing.assert_allclose(apply(rm, (1, 0, 0)), (1, 1, 0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(apply(mr, (1, 0, 0)), (0, 2, 0), rtol=0, atol=1e-15)


def test_compose_of_nothing_is_the_identity():
    assert np.array_equal(transforms.compose([]), np.eye(4))


def _sphere_matrices(group_text):
    scene = parse_scene(
        "(Material m (color 1 1 1) (ml 1)) (Sphere s (material m)) (Camera c)\n" + group_text,
        path="t.scd",
    )
    return flatten(scene).of_kind("sphere").world_from_object


def test_nested_groups_compose_parent_times_child():
    # The child moves the sphere by (1, 0, 0); the parent then turns it 90 degrees
    # about z and moves it by (0, 0, 5): the centre ends at R (1, 0, 0) + (0, 0, 5).
    (m,) = _sphere_matrices(
        "(G inner (I s1 s (T 1 0 0)))"
        "(G outer (I c1 c) (I i1 inner (R 90 0 0 1) (T 0 0 5)))"
        "(Render outer)"
    )
    np.testing.assert_allclose(m[:, 3], (0, 1, 5), rtol=0, atol=1e-15)
    # The child's scale happens in the child's frame, before the parent's rotation:
    (m,) = _sphere_matrices(
        "(G inner (I s1 s (S 3 1 1)))(G outer (I c1 c) (I i1 inner (R 90 0 0 1)))(Render outer)"
    )
    # The stretched x axis now lies along y: half extents (1, 3, 1).
    np.testing.assert_allclose(np.abs(m[:, :3]), [[0, 1, 0], [3, 0, 0], [0, 0, 1]], atol=1e-15)


def test_three_levels_of_nesting():
    (m,) = _sphere_matrices(
        "(G a (I s1 s (T 0 0 1)))"
        "(G b (I a1 a (S 2 2 2)))"
        "(G c3 (I c1 c) (I b1 b (T 10 0 0)))"
        "(Render c3)"
    )
    # T(10) S(2) T(0,0,1): the centre at (10, 0, 2), radius 2.
    np.testing.assert_allclose(m, [[2, 0, 0, 10], [0, 2, 0, 0], [0, 0, 2, 2]], atol=1e-15)


# --------------------------------------------------------------------------------------
# Axes of any finite size (issue 18 item 1)


def _old_rotate(degrees, axis):
    """The matrix as it was before axes were scaled: k / |k| straight away."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    m = np.eye(4)
    m[:3, :3] = c * np.eye(3) + s * cross + (1.0 - c) * np.outer(k, k)
    return m


@pytest.mark.parametrize(
    ("odd", "plain"),
    [
        ((1e-200, 0, 0), (1, 0, 0)),
        ((0, 1e-320, 0), (0, 1, 0)),  # subnormal
        ((1e200, 1e200, 0), (1, 1, 0)),
        ((1e308, -1e308, 1e308), (1, -1, 1)),
        ((math.ldexp(3, -990), math.ldexp(4, -990), 0), (3, 4, 0)),  # exactly (3, 4, 0) 2^-990
        ((math.ldexp(-5, 1000), math.ldexp(2, 1000), 1e300), (-5, 2, 1e300 / 2.0**1000)),
    ],
)
def test_a_huge_or_tiny_axis_gives_the_rotation_of_its_direction(odd, plain):
    m = transforms.rotate(30, odd)
    np.testing.assert_array_equal(m, transforms.rotate(30, plain))
    # A rotation, not a scaling by cos 30 (what an axis of 1e200 used to give).
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-15)
    assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0)


def test_ordinary_axes_give_the_very_same_bits_as_before():
    # The axis is scaled by a power of two before it is normalised: exact, so every
    # existing scene's rotations (and images) are unchanged.
    rng = np.random.default_rng(18)
    for _ in range(2000):
        axis = rng.normal(size=3) * 10.0 ** rng.uniform(-8, 8)
        degrees = rng.uniform(-720, 720)
        np.testing.assert_array_equal(transforms.rotate(degrees, axis), _old_rotate(degrees, axis))


def test_an_axis_that_is_not_finite_is_refused():
    with pytest.raises(ValueError, match="rotation axis is not finite"):
        transforms.rotate(30, (np.inf, 0, 0))
    with pytest.raises(ValueError, match="rotation axis is zero"):
        transforms.rotate(30, (0.0, -0.0, 0.0))


def test_a_scene_rotating_about_a_tiny_axis_places_its_sphere_as_about_a_unit_one():
    text = """(Material m (color 1 1 1))\n(Sphere s (material m))\n(Camera c)
    (G g (I c1 c) (I a s (S 1 2 3) (R 40 {ax} 0 0) (T 0 0 -5)))\n(Render g)"""
    worlds = [flatten(parse_scene(text.format(ax=ax))) for ax in ("1e-200", "1e200", "1")]
    maps = [w.of_kind("sphere").world_from_object for w in worlds]
    np.testing.assert_array_equal(maps[0], maps[2])
    np.testing.assert_array_equal(maps[1], maps[2])

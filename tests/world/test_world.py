"""Flattening a scene into world arrays: placement (SPEC.md section 1), errors, warnings."""

import math
import time

import numpy as np
import pytest

from raytracer.core import limits
from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene
from raytracer.world import model as world_module
from raytracer.world.model import flatten

HEAD = "(Material m (color 1 1 1) (ml 1))\n(Sphere s (material m))\n(Camera c)\n"


def flat(text, path="t.scd"):
    """Parse and flatten; the text must give no warning (warnings are errors here)."""
    return flatten(parse_scene(text, path=path))


def flatten_error(text):
    scene = parse_scene(text, path="t.scd")
    with pytest.raises(SceneError) as info:
        flatten(scene)
    return info.value


def affine(m):
    """A (3, 4) affine map as a 4x4 matrix."""
    return np.vstack([m, [0, 0, 0, 1]])


# --------------------------------------------------------------------------------------
# Spheres


def test_a_sphere_is_the_unit_sphere_with_the_radius_folded_in():
    w = flat(
        "(Material m (color 1 1 1)) (Sphere s (radius 2) (material m)) (Camera c)"
        "(G g (I c1 c) (I s1 s (T 1 2 3))) (Render g)"
    )
    assert w.of_kind("sphere").count == 1
    np.testing.assert_array_equal(
        w.of_kind("sphere").world_from_object[0], [[2, 0, 0, 1], [0, 2, 0, 2], [0, 0, 2, 3]]
    )
    np.testing.assert_allclose(
        affine(w.of_kind("sphere").object_from_world[0])
        @ affine(w.of_kind("sphere").world_from_object[0]),
        np.eye(4),
        atol=1e-15,
    )


def test_an_ellipsoid_from_a_scale_and_a_rotation():
    w = flat(
        "(Material m (color 1 1 1)) (Sphere s (radius 2) (material m)) (Camera c)"
        "(G g (I c1 c) (I s1 s (S 1 2 3) (R 90 0 0 1) (T 0 0 -5))) (Render g)"
    )
    m = w.of_kind("sphere").world_from_object[0]
    # Radius 2 then S: semi-axes 2, 4, 6; the rotation turns x onto y and y onto -x.
    np.testing.assert_allclose(m, [[0, -4, 0, 0], [2, 0, 0, 0], [0, 0, 6, -5]], atol=1e-15)
    lo, hi = w.of_kind("sphere").bounds()
    np.testing.assert_allclose(lo[0], [-4, -2, -11], atol=1e-15)
    np.testing.assert_allclose(hi[0], [4, 2, 1], atol=1e-15)


def test_materials_are_indexed_by_the_sphere():
    w = flat(
        "(Material a (color 1 0 0) (ma .1)) (Material b (color 0 1 0) (ml .7) (ms .2))"
        "(Sphere sa (material a)) (Sphere sb (material b)) (Camera c)"
        "(G g (I c1 c) (I x sb) (I y sa) (I z sb)) (Render g)"
    )
    names = w.materials.names
    assert [names[i] for i in w.of_kind("sphere").material] == ["b", "a", "b"]
    b = names.index("b")
    assert w.materials.color[b].tolist() == [0, 1, 0]
    assert (w.materials.ml[b], w.materials.ms[b], w.materials.mr[b]) == (0.7, 0.2, 0.2)


# --------------------------------------------------------------------------------------
# Lights


def test_a_point_light_sits_at_the_image_of_the_origin():
    w = flat(
        HEAD + "(Light p (type 2) (color .1 .2 .3) (falloff 2) (deaddistance .5))"
        "(G g (I c1 c) (I p1 p (S 5 5 5) (R 30 1 0 0) (T 1 2 3))) (Render g)"
    )
    lights = w.lights
    assert lights.of_kind("point").position.tolist() == [[1.0, 2.0, 3.0]]
    assert lights.of_kind("point").color.tolist() == [[0.1, 0.2, 0.3]]
    assert lights.of_kind("point").falloff.tolist() == [2.0]
    assert lights.of_kind("point").deaddistance.tolist() == [0.5]


def test_a_directional_light_travels_along_the_transformed_minus_z():
    w = flat(
        HEAD + "(Light d (type 1) (color 1 1 1))"
        "(G g (I c1 c) (I d1 d (S 3 3 3) (R 90 1 0 0) (T 7 7 7))) (Render g)"
    )
    # R_x(90) takes (0, 0, -1) to (0, 1, 0); the scale is normalised away and the
    # translation does not act on a direction.
    np.testing.assert_allclose(w.lights.of_kind("directional").direction, [[0, 1, 0]], atol=1e-15)
    w = flat(HEAD + "(Light d (type 1) (color 1 1 1)) (G g (I c1 c) (I d1 d)) (Render g)")
    assert w.lights.of_kind("directional").direction.tolist() == [[0.0, 0.0, -1.0]]


def test_a_directional_light_under_a_non_uniform_scale_is_normalised():
    w = flat(
        HEAD + "(Light d (type 1) (color 1 1 1))"
        "(G g (I c1 c) (I d1 d (R 45 0 1 0) (S 1 1 4))) (Render g)"
    )
    # R_y(45) (0, 0, -1) = (-s, 0, -s) with s = 1/sqrt(2); S then gives (-s, 0, -4 s).
    expected = np.array([-1.0, 0.0, -4.0]) / math.sqrt(17)
    np.testing.assert_allclose(w.lights.of_kind("directional").direction[0], expected, atol=1e-15)


def test_ambient_colours_add_up():
    w = flat(
        HEAD + "(Light a (type 0) (color .1 .2 .3)) (Light b (type 0) (color .4 0 0))"
        "(G g (I c1 c) (I a1 a) (I b1 b) (I a2 a (T 5 5 5))) (Render g)"
    )
    np.testing.assert_allclose(w.lights.ambient, [0.6, 0.4, 0.6], rtol=1e-15)
    assert w.lights.of_kind("point") is None and w.lights.of_kind("directional") is None


def test_course_scene1_directional_light_uses_a_singular_xform(course_scene):
    # Its Xform has the bottom row 0 0 0 0; "points toward (.5,.5,-.5)" says the file.
    w = flatten(load_scene(course_scene("scene1.scd")))
    np.testing.assert_allclose(
        w.lights.of_kind("directional").direction, [np.array([1, 1, -1]) / math.sqrt(3)], atol=1e-15
    )
    assert w.lights.of_kind("point").position.tolist() == [[0.0, 0.0, -14.0]]
    assert w.lights.ambient.tolist() == [0.5, 0.2, 0.2]


def test_berkeley_spot_lights_are_placed_and_aimed_by_their_instance():
    # docs/contract.md section 10: at M(origin), along M(0, 0, -1) normalised.
    text = (
        "(Material m (kd 1))\n(Sphere s (material m))\n(Camera c)\n"
        "(Light sp (type 2) (color 1 .5 1) (falloff 1) (deaddistance .2) (angularfalloff 25))"
        "\n(G g (I c1 c) (I a sp) (I b sp (S 1 1 4) (R 90 1 0 0) (T 0 5 0)))\n(Render g)"
    )
    lights = flatten(parse_scene(text, path="t.scd")).lights
    assert lights.of_kind("spot").position.tolist() == [[0, 0, 0], [0, 5, 0]]
    np.testing.assert_allclose(lights.of_kind("spot").axis, [[0, 0, -1], [0, 1, 0]], atol=1e-15)
    assert lights.of_kind("spot").exponent.tolist() == [25, 25]
    assert lights.of_kind("spot").falloff.tolist() == [1, 1]
    assert lights.of_kind("spot").deaddistance.tolist() == [0.2, 0.2]
    assert lights.of_kind("spot").color.tolist() == [[1, 0.5, 1]] * 2
    assert lights.of_kind("point") is lights.of_kind("area") is None


def test_type_3_lights_are_area_lights_placed_by_their_instance():
    text = HEAD + (
        "(Light a (type 3) (color 1 1 1) (size 2))\n(Light b (type 3) (offset .25))\n"
        "(Light c3 (type 3))\n"
        "(G g (I c1 c) (I x a (S 1 1 3) (R 90 1 0 0) (T 0 5 0)) (I y b) (I z c3))\n(Render g)"
    )
    w = flatten(parse_scene(text, path="t.scd"))
    lights = w.lights
    assert lights.of_kind("area").position.tolist()[0] == [0.0, 5.0, 0.0]
    np.testing.assert_allclose(lights.of_kind("area").u[0], [2, 0, 0], atol=1e-12)
    # (0, 0, s) scaled by 3 along z, then turned 90 degrees about x: onto -y.
    np.testing.assert_allclose(lights.of_kind("area").v[0], [0, -6, 0], atol=1e-12)
    np.testing.assert_allclose(
        np.abs(lights.of_kind("area").u[1:, 0]), [0.5, 0.3]
    )  # offset h: side 2h
    assert lights.of_kind("point") is None


# --------------------------------------------------------------------------------------
# The camera


def test_the_camera_eye_and_corners_are_mapped_by_the_instance_matrix():
    w = flat(
        "(Material m (color 1 1 1)) (Sphere s (material m))"
        "(Camera c (l -1) (r 2) (b -3) (t 4) (n 5))"
        "(G g (I c1 c (R 90 0 1 0) (T 1 2 3))) (Render g)"
    )
    # R_y(90) maps (x, y, z) to (z, y, -x); the corners are (l|r, b|t, -n) first.
    cam = w.camera
    np.testing.assert_allclose(cam.eye, [1, 2, 3], atol=1e-15)
    np.testing.assert_allclose(cam.lower_left, [-5 + 1, -3 + 2, 1 + 3], atol=1e-14)
    np.testing.assert_allclose(cam.lower_right, [-5 + 1, -3 + 2, -2 + 3], atol=1e-14)
    np.testing.assert_allclose(cam.upper_left, [-5 + 1, 4 + 2, 1 + 3], atol=1e-14)
    np.testing.assert_allclose(cam.upper_right, [-5 + 1, 4 + 2, -2 + 3], atol=1e-14)


def test_camera_defaults():
    # l = b = -0.33, r = t = 0.33, n = -1: the viewport is at z = +1.
    w = flat(HEAD + "(G g (I c1 c)) (Render g)")
    cam = w.camera
    assert cam.eye.tolist() == [0, 0, 0]
    assert cam.lower_left.tolist() == [-0.33, -0.33, 1.0]
    assert cam.upper_right.tolist() == [0.33, 0.33, 1.0]


def test_the_last_camera_met_wins():
    w = flat(
        HEAD + "(G sub (I c2 c (T 0 0 7)))"
        "(G g (I c1 c (T 0 0 1)) (I s1 sub) (I c3 c (T 0 0 3)) (I s2 sub)) (Render g)"
    )
    # Depth first in file order: c1, c2, c3, c2 again: the last is c2 at z = 7.
    assert w.camera.eye.tolist() == [0, 0, 7]
    w = flat(HEAD + "(G sub (I c2 c (T 0 0 7))) (G g (I s1 sub) (I c3 c (T 0 0 3))) (Render g)")
    assert w.camera.eye.tolist() == [0, 0, 3]


# --------------------------------------------------------------------------------------
# Errors, each with its file:line:col


def test_a_singular_transform_on_a_sphere_names_the_transform():
    err = flatten_error(HEAD + "(G g (I c1 c)\n  (I s1 s (T 1 0 0) (S 0 1 1)))\n(Render g)")
    assert err.where == Location("t.scd", 5, 21)  # the '(' of (S 0 1 1)
    assert str(err).startswith("t.scd:5:21: singular transform")
    assert "'s1'" in err.message


def test_a_transform_singular_to_rounding_is_refused_too():
    err = flatten_error(HEAD + "(G g (I c1 c) (I s1 s (S 1 1 1e-15)))\n(Render g)")
    assert str(err).startswith("t.scd:4:15: singular transform")


def test_no_camera_in_the_rendered_group():
    text = HEAD + "(G other (I c1 c))\n(G g (I s1 s))\n(Render g)"
    err = flatten_error(text)
    assert err.where == Location("t.scd", 6, 1)  # the Render command
    assert "no camera" in err.message and "'g'" in err.message


def test_a_directional_light_whose_transform_kills_its_direction():
    err = flatten_error(
        HEAD + "(Light d (type 1) (color 1 1 1))\n(G g (I c1 c) (I d1 d (S 1 1 0)))\n(Render g)"
    )
    assert err.where == Location("t.scd", 5, 15)  # the instance
    assert "direction" in err.message and "'d1'" in err.message


def test_a_nearly_singular_transform_warns_with_its_location():
    scene = parse_scene(HEAD + "(G g (I c1 c) (I s1 s (S 1 1 1e-11)))\n(Render g)", path="t.scd")
    with pytest.warns(SceneWarning, match=r"^t\.scd:4:15: nearly singular transform") as record:
        w = flatten(scene)
    assert len(record) == 1 and "1e+11" in str(record[0].message)
    assert w.of_kind("sphere").count == 1


def test_a_thin_but_well_conditioned_ellipsoid_gives_no_warning():
    # Condition number 1e6, like the course's floor (S 1000 .001 1000): fine in float64.
    w = flat(HEAD + "(G g (I c1 c) (I s1 s (S 1000 .001 1000)))\n(Render g)")
    assert w.of_kind("sphere").count == 1


def test_a_group_beyond_the_primitive_limit_is_refused_quickly():
    lines = [HEAD, "(G g0 " + " ".join(f"(I i{j} s)" for j in range(10)) + ")"]
    for k in range(1, 9):
        lines.append(f"(G g{k} " + " ".join(f"(I i{j} g{k - 1})" for j in range(10)) + ")")
    lines.append("(G root (I c1 c) (I top g8))\n(Render root)")
    scene = parse_scene("\n".join(lines), path="t.scd")
    started = time.perf_counter()
    with pytest.raises(SceneError, match="expands to") as info:
        flatten(scene)
    assert time.perf_counter() - started < 1.0
    # 10^7 > MAX_PRIMITIVES = 10^6 (the documented default) is first reached by g6 (line 11).
    assert world_module.MAX_PRIMITIVES == limits.DEFAULT_MAX_PRIMITIVES == 10**6
    assert str(info.value).startswith("t.scd:11:1: group 'g6' expands to 10,000,000 objects")
    assert "--max-primitives" in str(info.value)


def test_the_primitive_limit_is_inclusive(monkeypatch):
    # Every instanced object counts, the camera too: 1 camera + 4 spheres = 5 objects.
    monkeypatch.setattr(world_module, "MAX_PRIMITIVES", 5)
    four = " ".join(f"(I i{j} s)" for j in range(4))
    assert flat(HEAD + f"(G g (I c1 c) {four})(Render g)").of_kind("sphere").count == 4
    with pytest.raises(SceneError, match="expands to 6 objects"):
        flatten(parse_scene(HEAD + f"(G g (I c1 c) {four} (I i4 s))(Render g)", path="t.scd"))


def test_five_thousand_nested_groups_flatten_without_recursion_error():
    lines = [HEAD, "(G g0 (I s0 s (T 0 0 -5)))"]
    lines += [f"(G g{k} (I i g{k - 1} (T 0 0 .001)))" for k in range(1, 5000)]
    lines.append("(G root (I c1 c) (I top g4999))\n(Render root)")
    w = flat("\n".join(lines))
    assert w.of_kind("sphere").count == 1
    # -5 + 4999 * 0.001, up to the rounding of 5000 matrix products.
    assert w.of_kind("sphere").world_from_object[0, :, 3] == pytest.approx([0, 0, -0.001], abs=1e-9)


# --------------------------------------------------------------------------------------
# Counting after instancing, before anything is built (issue 18 item 4)

TWO_TRIANGLES = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"


def mesh_scene(tmp_path, group: str):
    (tmp_path / "quad.obj").write_text(TWO_TRIANGLES)
    text = HEAD + '(Include q "quad.obj" (material m))\n' + group + "\n(Render g)"
    return parse_scene(text, path=tmp_path / "t.scd")


def test_a_mesh_instance_counts_its_triangles(tmp_path):
    # 3 instances x 2 triangles + 1 sphere + 1 camera = 8 objects.
    scene = mesh_scene(tmp_path, "(G g (I c1 c) (I s1 s) (I a q) (I b q) (I d q (T 0 0 1)))")
    assert flatten(scene, max_primitives=8).primitive_counts() == {"sphere": 1, "triangle": 6}
    with pytest.raises(SceneError) as info:
        flatten(scene, max_primitives=7)
    assert str(info.value).startswith(
        f"{tmp_path / 't.scd'}:5:1: group 'g' expands to 8 objects after instancing"
    )
    assert "more than the limit of 7; --max-primitives sets the limit" in str(info.value)


def test_the_count_is_known_before_any_vertex_is_placed(tmp_path, monkeypatch):
    from raytracer.shapes import mesh_set

    added = []
    real_add = mesh_set._Collector.add
    monkeypatch.setattr(mesh_set._Collector, "add", lambda *a: added.append(1) or real_add(*a))
    scene = mesh_scene(tmp_path, "(G h (I a q) (I b q))\n(G g (I c1 c) (I x h) (I y h) (I z h))")
    with pytest.raises(SceneError, match="expands to 13 objects"):
        flatten(scene, max_primitives=12)
    assert added == []


def test_each_mesh_is_read_once_for_counting_and_placing(tmp_path, monkeypatch):
    from raytracer.scene import obj

    reads = []
    real = obj.read_obj
    monkeypatch.setattr(obj, "read_obj", lambda *a, **k: reads.append(a[0]) or real(*a, **k))
    scene = mesh_scene(tmp_path, "(G g (I c1 c) (I a q) (I b q))")
    assert flatten(scene).of_kind("triangle").count == 4
    assert reads == [tmp_path / "quad.obj"]


def test_what_the_rendered_group_does_not_reach_is_neither_counted_nor_read(tmp_path):
    (tmp_path / "broken.obj").write_text("v 0 0\n")  # would be an error if read
    lines = [HEAD, '(Include bad "broken.obj" (material m))']
    lines.append("(G big0 " + " ".join(f"(I i{j} s)" for j in range(100)) + ")")
    lines.append("(G big1 " + " ".join(f"(I i{j} big0)" for j in range(100)) + ")")
    lines.append("(G unused (I x big1) (I y bad))\n(G g (I c1 c) (I s1 s))\n(Render g)")
    scene = parse_scene("\n".join(lines), path=tmp_path / "t.scd")
    assert flatten(scene, max_primitives=2).primitive_count == 1


# --------------------------------------------------------------------------------------
# The supported range after instancing (issue 18 item 2)


def test_a_composed_transform_beyond_the_range_names_the_instance():
    text = HEAD + "(G h (I a s (S 1e30 1e30 1e30)))\n(G g (I c1 c) (I b h (S 1e30 1 1)))"
    err = flatten_error(text + "\n(Render g)")
    assert str(err).startswith("t.scd:4:6: instance 'a' places its sphere beyond the supported")
    assert "entries up to 1e+60" in str(err)


def test_mesh_coordinates_beyond_the_range_name_the_instance_that_put_them_there(tmp_path):
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1e40 0 0\nv 0 1 0\nf 1 2 3\n")
    text = HEAD + '(Include f "far.obj" (material m))\n'
    text += "(G g (I c1 c) (I near f) (I far f (S 1e11 1e11 1e11)) (I near2 f))\n(Render g)"
    with pytest.raises(SceneError) as info:
        flatten(parse_scene(text, path=tmp_path / "t.scd"))
    assert info.value.where.col == 26  # the instance 'far', not the first one
    assert "instance 'far' places its mesh beyond the supported range" in info.value.message
    assert "world coordinates reach 1e+51" in info.value.message


def test_spheres_and_viewports_below_the_smallest_size_are_refused():
    err = flatten_error(
        HEAD + "(G g (I c1 c) (I a s (S 1e-30 1e-30 1e-30) (S 1e-30 1e-30 1e-30)))(Render g)"
    )
    assert "instance 'a' makes its sphere 1e-60 across at its thinnest" in str(err)
    err = flatten_error(
        HEAD + "(G g (I c1 c (S 1e-30 1e-30 1e-30) (S 1e-30 1e-30 1e-30)))(Render g)"
    )
    assert "instance 'c1' makes its camera's viewport 6.6e-61 across (l to r)" in str(err)


def test_an_area_light_reaching_beyond_the_range_is_refused():
    text = HEAD + "(Light l (type 3) (color 1 1 1) (size 1e30))\n"
    err = flatten_error(text + "(G g (I c1 c) (I l1 l (S 1e30 1e30 1e30)))(Render g)")
    assert "instance 'l1' places its area light beyond the supported range" in str(err)

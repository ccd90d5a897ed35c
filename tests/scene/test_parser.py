"""Tests of the scene-file parser: commands, defaults, dialects, errors and warnings."""

import re
import warnings
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene
from raytracer.scene.model import (
    Camera,
    Group,
    Instance,
    Light,
    LightKind,
    Material,
    Mesh,
    Scene,
    Sphere,
    Transform,
)

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "cs148"
SCENES = SHARED / "scenes"

# Appended to a snippet so that it is a complete scene; it comes after the
# snippet, so the snippet's line and column numbers are those of the file.
TAIL = "\n(G zz_root)\n(Render zz_root)\n"


def parse(text, **kwargs):
    """Parse a snippet that must give no warning (pytest makes warnings errors)."""
    return parse_scene(text + TAIL, path="t.scd", **kwargs)


def defs(text, **kwargs):
    return parse(text, **kwargs).definitions


def error(text, tail=TAIL, **kwargs):
    with pytest.raises(SceneError) as info:
        parse_scene(text + tail, path="t.scd", **kwargs)
    return info.value


def assert_error(text, message, line, col, tail=TAIL):
    err = error(text, tail)
    assert re.match(message, err.message), err.message
    assert err.where == Location("t.scd", line, col), str(err)
    return err


def warned(text, message, count=1, **kwargs):
    """Parse a snippet that must give ``count`` warnings, the first matching ``message``."""
    # No match= here: pytest.warns re-raises the warnings that do not match.
    with pytest.warns(SceneWarning) as record:
        scene = parse_scene(text + TAIL, path="t.scd", **kwargs)
    assert len(record) == count, [str(w.message) for w in record]
    assert re.search(message, str(record[0].message)), str(record[0].message)
    assert list(scene.warnings) == [str(w.message) for w in record]
    return scene


MAT = "(Material m (color 1 1 1))\n"


# --------------------------------------------------------------------------
# The scene as a whole


def test_minimal_scene():
    scene = parse_scene("(G g)\n(Render g)", path="dir/a.scd", time=0.5)
    assert isinstance(scene, Scene)
    assert scene.path == Path("dir/a.scd")
    assert scene.render == "g"
    assert scene.render_where == Location("dir/a.scd", 2, 1)
    assert scene.dialect == "stanford"
    assert scene.time == 0.5
    assert scene.warnings == ()
    assert scene.definitions == {"g": Group("g", (), Location("dir/a.scd", 1, 1))}


def test_path_may_be_a_path_object():
    scene = parse_scene("(G g)(Render g)", path=Path("x") / "y.scd")
    assert scene.render_where.file == str(Path("x") / "y.scd")


def test_default_path():
    scene = parse_scene("(G g)(Render g)")
    assert scene.render_where.file == "<string>"
    assert scene.path == Path("<string>")


def test_definitions_keep_file_order():
    names = list(defs(MAT + "(Light b)\n(Camera a)\n(Sphere c (material m))"))
    assert names == ["m", "b", "a", "c", "zz_root"]


def test_time_must_be_finite():
    with pytest.raises(ValueError, match="time must be finite"):
        parse_scene("(G g)(Render g)", time=float("inf"))


def test_re_exported_from_the_package():
    import raytracer.scene as package
    import raytracer.scene.parser as parser

    assert package.load_scene is parser.load_scene
    assert package.parse_scene is parser.parse_scene


# --------------------------------------------------------------------------
# Material


def test_material_all_values():
    (m, *_) = defs(
        "(Material m (color .1 .2 .3) (ma 1) (ml 2) (ms 3) (msp 4) (msm 5) (mr 6) (mt 7) (mtn 8))"
    ).values()
    assert m == Material(
        "m", (0.1, 0.2, 0.3), 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, Location("t.scd", 1, 1)
    )


def test_material_defaults():
    m = defs("(Material m)")["m"]
    assert m.color == (0.0, 0.0, 0.0)
    assert (m.ma, m.ml, m.ms, m.msp, m.msm, m.mr, m.mt, m.mtn) == (0.0,) * 8


def test_mr_defaults_to_ms():
    assert defs("(Material m (ms .7))")["m"].mr == 0.7
    assert defs("(Material m (mr .2) (ms .7))")["m"].mr == 0.2
    assert defs("(Material m (ms .7) (mr 0))")["m"].mr == 0.0


def test_material_values_are_floats():
    m = defs("(Material m (color 1 0 1) (ma 1))")["m"]
    assert all(type(x) is float for x in (*m.color, m.ma))


def test_negative_msp_is_an_error():
    assert_error("(Material m\n  (msp -1))", "msp must not be negative", 2, 8)


def test_negative_msp_from_an_expression():
    assert_error("(Material m (msp {1 - 2}))", "msp must not be negative", 1, 18)


def test_zero_msp_is_fine():
    assert defs("(Material m (msp 0))")["m"].msp == 0.0


def test_color_needs_three_numbers():
    assert_error(
        "(Material m (color 1 2))", r"missing number: \(color r g b\) needs 3, got 2", 1, 23
    )
    assert_error("(Material m (ma))", r"missing number: \(ma x\) needs 1, got 0", 1, 16)


def test_too_many_values_warn_and_extras_are_ignored():
    scene = warned(
        "(Material m (color 1 2 3 4 five) (ma .1 .2))",
        r"t.scd:1:26: too many values in \(color r g b\): expected 3, got 5;"
        " extras ignored",
        count=2,
    )
    assert scene.definitions["m"].color == (1.0, 2.0, 3.0)
    assert scene.definitions["m"].ma == 0.1
    assert scene.warnings[1].startswith("t.scd:1:41: too many values in (ma x)")


def test_repeated_sub_command_warns_and_the_last_wins():
    scene = warned(
        "(Material m (ma .1)\n (ma .2))",
        r"t.scd:2:2: repeated sub-command 'ma' in Material \(first at 1:13\); the last one wins",
    )
    assert scene.definitions["m"].ma == 0.2


def test_unknown_sub_command_warns_and_is_skipped_with_its_nesting():
    scene = warned(
        "(Material m (foo (bar (baz 1)) x) (ma .5))",
        r"t.scd:1:13: unknown sub-command 'foo' in Material; skipped",
    )
    assert scene.definitions["m"].ma == 0.5


def test_keywords_are_case_sensitive_inside_commands():
    warned("(Material m (MA .5))", "unknown sub-command 'MA' in Material")


def test_bare_value_where_a_sub_command_is_expected():
    assert_error(
        "(Material m .5)",
        r"expected a sub-command in parentheses inside Material, got '.5'",
        1,
        13,
    )


def test_empty_sub_command():
    assert_error("(Material m ())", "empty parentheses: expected a sub-command", 1, 13)


def test_sub_command_must_start_with_a_word():
    assert_error(
        "(Material m ((ma 1)))", r"expected a sub-command name after '\(', got '\('", 1, 14
    )
    assert_error('(Material m ("ma" 1))', "expected a sub-command name", 1, 14)
    assert_error("(Material m ({1} 1))", "expected a sub-command name", 1, 14)


# --------------------------------------------------------------------------
# Dialects


BERKELEY_MAT = (
    "(Material m (color 1 1 1) (ka .1) (kd .2) (ks .3) (ksp 4) (ksm .5) (kt .6) (ktn 1.5))"
)


def test_berkeley_keywords():
    scene = parse(BERKELEY_MAT)
    m = scene.definitions["m"]
    assert scene.dialect == "berkeley"
    assert (m.ma, m.ml, m.ms, m.msp, m.msm, m.mt, m.mtn) == (0.1, 0.2, 0.3, 4.0, 0.5, 0.6, 1.5)
    assert m.mr == 0.3  # mr = ms, here from ks


def test_berkeley_negative_ksp_names_ksp():
    assert_error("(Material m (ksp -2))", "ksp must not be negative", 1, 18)


def test_berkeley_messages_use_the_keyword_as_written():
    assert_error("(Material m (kd))", r"missing number: \(kd x\) needs 1, got 0", 1, 16)


@pytest.mark.parametrize(
    ("k", "kind"),
    [
        (0, LightKind.AMBIENT),
        (1, LightKind.DIRECTIONAL),
        (2, LightKind.POINT),
        (3, LightKind.AREA),
    ],
)
def test_stanford_light_types(k, kind):
    scene = parse(f"(Material m (ma 1))\n(Light l (type {k}))")
    assert scene.dialect == "stanford"
    assert scene.definitions["l"].kind is kind


@pytest.mark.parametrize(
    ("k", "kind"),
    [
        (0, LightKind.DIRECTIONAL),
        (1, LightKind.POINT),
        (2, LightKind.SPOT),
        (3, LightKind.AMBIENT),
    ],
)
def test_berkeley_light_types(k, kind):
    scene = parse(f"(Material m (ka 1))\n(Light l (type {k}))")
    assert scene.definitions["l"].kind is kind


def test_dialect_is_decided_before_lights_are_read():
    # The light comes first, the material that makes the file Berkeley later.
    scene = parse("(Light l (type 3))\n(Light d)\n(Material m (kd 1))")
    assert scene.dialect == "berkeley"
    assert scene.definitions["l"].kind is LightKind.AMBIENT
    assert scene.definitions["d"].kind is LightKind.DIRECTIONAL  # default type 0


def test_a_file_without_materials_is_stanford():
    scene = parse("(Light l (type 1))")
    assert scene.dialect == "stanford"
    assert scene.definitions["l"].kind is LightKind.DIRECTIONAL


def test_color_alone_does_not_decide_the_dialect():
    assert parse("(Material m (color 1 1 1))").dialect == "stanford"


def test_mixed_dialects_warn_and_read_as_berkeley():
    scene = warned(
        "(Material a (ma .1))\n(Material b (kd .2))\n(Light l (type 3))",
        r"t.scd:2:13: materials mix the keywords of both dialects",
    )
    assert scene.dialect == "berkeley"
    assert scene.definitions["l"].kind is LightKind.AMBIENT
    assert scene.definitions["a"].ma == 0.1
    assert scene.definitions["b"].ml == 0.2


def test_mixing_within_one_material_counts_as_repeating():
    scene = warned(
        "(Material m (ka .1) (ma .2))",
        "materials mix the keywords",
        count=2,
    )
    assert scene.warnings[1] == (
        "t.scd:1:21: repeated sub-command 'ma' in Material (first at 1:13 as 'ka');"
        " the last one wins"
    )
    assert scene.definitions["m"].ma == 0.2


# --------------------------------------------------------------------------
# Sphere


def test_sphere():
    s = defs(MAT + "(Sphere s (radius 2.5) (material m))")["s"]
    assert s == Sphere("s", 2.5, "m", Location("t.scd", 2, 1))


def test_sphere_default_radius():
    assert defs(MAT + "(Sphere s (material m))")["s"].radius == 1.0


def test_negative_radius_is_its_absolute_value():
    assert defs(MAT + "(Sphere s (radius -3) (material m))")["s"].radius == 3.0


def test_zero_radius_is_an_error():
    assert_error(MAT + "(Sphere s (radius 0) (material m))", "radius must not be zero", 2, 19)
    assert_error(MAT + "(Sphere s (radius -0.0) (material m))", "radius must not be zero", 2, 19)


def test_sphere_without_material():
    assert_error(MAT + "(Sphere s (radius 2))", r"sphere 's' has no \(material \.\.\.\)", 2, 1)


def test_sphere_with_undefined_material():
    assert_error("(Sphere s (material m))", "undefined material 'm'", 1, 21)


def test_material_must_be_defined_before_use():
    assert_error("(Sphere s (material m))\n" + MAT, "undefined material 'm'", 1, 21)


def test_sphere_material_that_is_not_a_material():
    assert_error("(Light m)\n(Sphere s (material m))", "'m' is a light, not a material", 2, 21)


def test_material_name_must_be_a_name():
    assert_error("(Sphere s (material 1.5))", r"expected a name", 1, 21)
    assert_error('(Sphere s (material "m"))', r"expected a name .*got '\"m\"'", 1, 21)
    assert_error("(Sphere s (material))", r"missing name: \(material m\) needs 1, got 0", 1, 20)


def test_sphere_unknown_sub_command():
    warned(MAT + "(Sphere s (material m) (center 0 0 0))", "unknown sub-command 'center' in Sphere")


# --------------------------------------------------------------------------
# Light


def test_light_defaults():
    light = defs("(Light l)")["l"]
    assert light == Light(
        "l", LightKind.AMBIENT, (0.0, 0.0, 0.0), 0.0, 0.1, Location("t.scd", 1, 1)
    )


def test_light_values():
    light = defs("(Light l (type 2) (color 1 .5 .25) (falloff 2) (deaddistance 0))")["l"]
    assert light.kind is LightKind.POINT
    assert light.color == (1.0, 0.5, 0.25)
    assert (light.falloff, light.deaddistance) == (2.0, 0.0)


def test_light_type_may_be_written_as_a_float_or_expression():
    assert defs("(Light l (type 2.0))")["l"].kind is LightKind.POINT
    assert defs("(Light l (type {1+1}))")["l"].kind is LightKind.POINT


@pytest.mark.parametrize("k", ["4", "-1", "1.5", "100"])
def test_unknown_light_type(k):
    assert_error(
        f"(Light l\n (type {k}))", r"unknown light type .* \(expected 0, 1, 2 or 3\)", 2, 8
    )


def test_negative_deaddistance():
    assert_error("(Light l (deaddistance -.1))", "deaddistance must not be negative", 1, 24)


def test_light_color_needs_three_numbers():
    assert_error("(Light l (color 1))", "missing number", 1, 18)


# --------------------------------------------------------------------------
# Camera


def test_camera_defaults():
    cam = defs("(Camera c)")["c"]
    assert cam == Camera("c", -0.33, 0.33, -0.33, 0.33, -1.0, Location("t.scd", 1, 1))


def test_camera_values_and_ignored_keys():
    cam = defs("(Camera c (perspective 1) (l -1) (r 2) (b -3) (t 4) (n 5) (f 100))")["c"]
    assert (cam.l, cam.r, cam.b, cam.t, cam.n) == (-1.0, 2.0, -3.0, 4.0, 5.0)


def test_camera_ignored_keys_still_need_a_number():
    assert_error("(Camera c (perspective yes))", "expected a number, got 'yes'", 1, 24)


# --------------------------------------------------------------------------
# Include


def test_include_relative_to_the_scene_folder(tmp_path):
    (tmp_path / "mesh.obj").write_text("v 0 0 0\n")
    scene = parse_scene(
        MAT + '(Include mesh "mesh.obj" (material m))' + TAIL, path=tmp_path / "a.scd"
    )
    mesh = scene.definitions["mesh"]
    assert mesh == Mesh("mesh", tmp_path / "mesh.obj", "m", Location(str(tmp_path / "a.scd"), 2, 1))


def test_include_no_longer_falls_back_on_the_working_directory(tmp_path, monkeypatch):
    # Issue 16 item 7: the scene's folder, then each --include-path; never the cwd.
    (tmp_path / "scenes").mkdir()
    (tmp_path / "junc.obj").write_text("v 0 0 0\n")
    monkeypatch.chdir(tmp_path)
    text = MAT + '(Include mesh "junc.obj" (material m))' + TAIL
    with pytest.raises(SceneError, match=r"mesh file 'junc\.obj' not found; looked in ") as info:
        parse_scene(text, path=tmp_path / "scenes" / "a.scd")
    assert info.value.where.line == 2 and info.value.where.col == 15
    scene = parse_scene(text, path=tmp_path / "scenes" / "a.scd", include_path=[tmp_path])
    assert scene.definitions["mesh"].path == tmp_path / "junc.obj"


def test_include_prefers_the_scene_folder(tmp_path, monkeypatch):
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "junc.obj").write_text("v 0 0 0\n")
    (tmp_path / "junc.obj").write_text("v 0 0 0\n")
    monkeypatch.chdir(tmp_path)
    scene = parse_scene(
        MAT + '(Include mesh "junc.obj" (material m))' + TAIL, path=tmp_path / "scenes" / "a.scd"
    )
    assert scene.definitions["mesh"].path == tmp_path / "scenes" / "junc.obj"


def test_include_of_a_missing_file_is_an_error_naming_the_folders_tried(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "inc").mkdir()
    with pytest.raises(SceneError) as info:
        parse_scene(
            MAT + '(Include mesh "no.obj" (material m))' + TAIL,
            path="sub/a.scd",
            include_path=["inc"],
        )
    assert str(info.value) == (
        "sub/a.scd:2:15: mesh file 'no.obj' not found; looked in sub (the scene's folder),"
        " inc (--include-path)"
    )


def test_include_missing_string():
    assert_error(MAT + "(Include mesh)", "expected a file name in double quotes", 2, 14)
    assert_error(
        MAT + "(Include mesh mesh.obj (material m))",
        "expected a file name in double quotes, e.g. \"mesh.obj\", got 'mesh.obj'",
        2,
        15,
    )
    assert_error(
        MAT + '(Include mesh (material m) "mesh.obj")',
        "expected a file name in double quotes",
        2,
        15,
    )


def test_include_with_an_unusable_file_name():
    name = "x" * 5000  # too long for any file system: said so, shortened, not an OSError
    assert_error(MAT + f'(Include mesh "{name}" (material m))', "mesh file name 'xxx", 2, 15)


def test_include_empty_string():
    assert_error(MAT + '(Include mesh "" (material m))', "empty file name", 2, 15)


def test_include_material_rules():
    assert_error(MAT + '(Include mesh "a.obj")', r"include 'mesh' has no \(material \.\.\.\)", 2, 1)
    assert_error('(Include mesh "a.obj" (material q))', "undefined material 'q'", 1, 33)


# --------------------------------------------------------------------------
# Groups, instances and transforms

SPH = MAT + "(Sphere s (material m))\n"


def instance(text, **kwargs):
    """The only instance of group g in ``SPH + text``."""
    group = defs(SPH + text, **kwargs)["g"]
    (inst,) = group.instances
    return inst


def test_group_with_instances():
    group = defs(SPH + "(Light l)\n(G g\n (I a s)\n (I b l (T 1 2 3)))")["g"]
    assert group == Group(
        "g",
        (
            Instance("a", "s", (), Location("t.scd", 5, 2)),
            Instance(
                "b",
                "l",
                (Transform("T", (1.0, 2.0, 3.0), Location("t.scd", 6, 9)),),
                Location("t.scd", 6, 2),
            ),
        ),
        Location("t.scd", 4, 1),
    )


def test_empty_group():
    assert defs("(G g)")["g"].instances == ()


def test_nested_groups():
    d = defs(SPH + "(G inner (I a s))\n(G outer (I x inner (S 2 2 2)))")
    assert d["outer"].instances[0].target == "inner"


@pytest.mark.parametrize(
    ("text", "kind", "values"),
    [
        ("(T 1 2 3)", "T", (1, 2, 3)),
        ("(T 1 2)", "T", (1, 2, 0)),
        ("(S 1 2 3)", "S", (1, 2, 3)),
        ("(S 1 2)", "S", (1, 2, 1)),
        ("(R 30 1 0 0)", "R", (30, 1, 0, 0)),
        ("(R 30)", "R", (30, 0, 0, 1)),
        ("(Xform " + " ".join(str(i) for i in range(16)) + ")", "Xform", tuple(range(16))),
        ("(T {1+1} -.5 +.25)", "T", (2, -0.5, 0.25)),
    ],
)
def test_transforms_are_completed_to_their_full_form(text, kind, values):
    (transform,) = instance(f"(G g (I a s {text}))").transforms
    assert transform.kind == kind
    assert transform.values == tuple(float(v) for v in values)
    assert all(type(v) is float for v in transform.values)
    assert transform.where == Location("t.scd", 3, 13)


def test_transforms_keep_file_order():
    inst = instance("(G g (I a s (S 2 2 2) (T 1 0 0) (R 90) (T 0 1 0)))")
    assert [t.kind for t in inst.transforms] == ["S", "T", "R", "T"]


@pytest.mark.parametrize("text", ["(R 30 1)", "(R 30 1 0)"])
def test_rotation_with_a_partial_axis_warns_and_uses_z(text):
    scene = warned(SPH + f"(G g (I a s {text}))", r"t.scd:3:13: \(R deg ax ay az\) needs all three")
    (transform,) = scene.definitions["g"].instances[0].transforms
    assert transform.values == (30.0, 0.0, 0.0, 1.0)


def test_rotation_about_a_zero_axis():
    assert_error(SPH + "(G g (I a s (R 30 0 0 0)))", "rotation axis is zero", 3, 13)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("(T 1)", r"missing number: \(T x y z\) needs at least 2, got 1"),
        ("(S)", r"missing number: \(S x y z\) needs at least 2, got 0"),
        ("(R)", r"missing number: \(R deg ax ay az\) needs at least 1, got 0"),
        ("(Xform 1 2 3)", r"missing number: \(Xform m00 m01 \.\.\. m33\) needs 16, got 3"),
    ],
)
def test_transforms_with_too_few_numbers(text, message):
    assert_error(SPH + f"(G g (I a s {text}))", message, 3, 12 + len(text))


@pytest.mark.parametrize(
    ("text", "kept"),
    [
        ("(T 1 2 3 4)", (1, 2, 3)),
        ("(S 1 2 3 4)", (1, 2, 3)),
        ("(R 1 2 3 4 5)", (1, 2, 3, 4)),
        ("(Xform " + " ".join(["1"] * 17) + ")", (1,) * 16),
    ],
)
def test_transforms_with_too_many_numbers(text, kept):
    scene = warned(SPH + f"(G g (I a s {text}))", "too many values")
    assert scene.definitions["g"].instances[0].transforms[0].values == tuple(map(float, kept))


def test_instance_color_and_lod_are_ignored_silently():
    inst = instance("(G g (I a s (color 1 0 0) (lod whatever 3 (x)) (T 1 2 3)))")
    assert [t.kind for t in inst.transforms] == ["T"]


def test_unknown_instance_sub_command_warns():
    scene = warned(
        SPH + "(G g (I a s (Q 1) (T 1 2 3)))", r"t.scd:3:13: unknown sub-command 'Q' in I"
    )
    assert [t.kind for t in scene.definitions["g"].instances[0].transforms] == ["T"]


def test_instance_of_undefined_target_warns_and_is_dropped():
    scene = warned(
        SPH + "(G g\n (I dir1 dir (T 1 2 3))\n (I a s))",
        r"t.scd:4:10: instance 'dir1' of undefined 'dir'; skipped",
    )
    assert [i.name for i in scene.definitions["g"].instances] == ["a"]


def test_instance_of_a_group_defined_later_is_undefined():
    scene = warned(
        SPH + "(G g (I x later))\n(G later (I a s))", "instance 'x' of undefined 'later'"
    )
    assert scene.definitions["g"].instances == ()


def test_group_cannot_hold_itself():
    scene = warned("(G g (I x g))", "instance 'x' of undefined 'g'")
    assert scene.definitions["g"].instances == ()


def test_undefined_target_transforms_are_still_checked():
    assert_error("(G g (I a nothing (T 1)))", "missing number", 1, 23)


def test_instance_of_a_material_is_an_error():
    assert_error(MAT + "(G g (I a m))", "'m' is a material; an instance places", 2, 11)


def test_instance_names_may_repeat_and_are_not_global():
    d = defs(SPH + "(G g (I s s) (I s s))\n(G h (I s s))")
    assert [i.name for i in d["g"].instances] == ["s", "s"]


def test_instance_names_must_be_names():
    assert_error(SPH + "(G g (I))", r"expected a name after 'I' \(the instance's name\)", 3, 8)
    assert_error(SPH + "(G g (I a))", r"expected a name after the instance name 'a'", 3, 10)
    assert_error(
        SPH + "(G g (I a-b s))", r"expected a name \(letters, digits and '_'\), got 'a-b'", 3, 9
    )
    assert_error(SPH + "(G g (I a {1}))", r"expected a name", 3, 11)


def test_group_sub_commands_other_than_instances_warn():
    scene = warned(
        SPH + "(G g (X a s) (I a s))", r"t.scd:3:6: unknown sub-command 'X' in G; skipped"
    )
    assert len(scene.definitions["g"].instances) == 1


def test_bare_value_in_group_or_instance():
    assert_error(SPH + "(G g I)", "expected a sub-command in parentheses inside G, got 'I'", 3, 6)
    assert_error(
        SPH + "(G g (I a s T 1 2 3))", "expected a sub-command in parentheses inside I", 3, 13
    )


# --------------------------------------------------------------------------
# Render


def test_the_last_render_wins():
    scene = parse_scene("(G a)\n(G b)\n(Render a)\n(Render b)\n", path="t.scd")
    assert scene.render == "b"
    assert scene.render_where == Location("t.scd", 4, 1)


def test_render_of_an_undefined_group():
    assert_error("(Render nothing)", "undefined group 'nothing'", 1, 9, tail="")


def test_render_before_the_group_is_defined():
    assert_error("(Render g)\n(G g)", "undefined group 'g'", 1, 9, tail="")


def test_render_of_something_that_is_not_a_group():
    assert_error(MAT + "(Render m)", r"'m' is a material, not a group \(G \.\.\.\)", 2, 9, tail="")


def test_render_needs_a_name():
    assert_error("(G g)(Render)", r"expected a name after 'Render'", 1, 13, tail="")
    assert_error("(G g)(Render (g))", "expected a name", 1, 14, tail="")


def test_render_extra_values_warn():
    with pytest.warns(SceneWarning, match=r"t.scd:1:16: too many values in \(Render name\)"):
        scene = parse_scene("(G g)(Render g h)", path="t.scd")
    assert scene.render == "g"


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("", 1),
        ("# only a comment", 1),
        ("# only a comment\n", 1),
        ("# one\n# two\n", 2),
        ("# one\r\n# two\r\n", 2),
        ("# one\n# two\n\n", 3),
        ("# one\n# two", 2),
        ("(G g)\n", 1),
        ("\n\n(G g)\n  ", 4),
        ("   ", 1),
    ],
)
def test_no_render_command(text, line):
    assert_error(text, "no Render command", line, 1, tail="")


# --------------------------------------------------------------------------
# Names, numbers and expressions


def test_one_namespace_for_all_definitions():
    assert_error(
        MAT + "(Light m)",
        r"duplicate name 'm' \(first defined at t.scd:1:1\)",
        2,
        8,
    )
    assert_error("(G g)\n(G g)", r"duplicate name 'g'", 2, 4)
    assert_error('(Camera c)\n(Include c "x.obj")', "duplicate name 'c'", 2, 10)


def test_names_are_case_sensitive():
    d = defs("(Material m)\n(Material M)")
    assert set(d) >= {"m", "M"}


@pytest.mark.parametrize("name", ["a-b", "a.b", "é", "a+", "-1x"])
def test_invalid_names(name):
    assert_error(f"(Material {name})", r"expected a name \(letters, digits and '_'\)", 1, 11)


def test_digit_names_are_names():
    assert "123" in defs("(Material 123)")


def test_definition_needs_a_name():
    assert_error("(Material)", r"expected a name after 'Material'", 1, 10)
    assert_error("(Sphere (radius 1))", r"expected a name \(letters", 1, 9)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1", 1.0),
        (".5", 0.5),
        ("-.5", -0.5),
        ("+.33", 0.33),
        ("3.", 3.0),
        ("1.8e-15", 1.8e-15),
        ("1E+3", 1000.0),
        ("-0", -0.0),
        ("00.50", 0.5),
        ("1e-400", 0.0),
        ("{2^-1}", 0.5),
        ("{ -pi }", -3.141592653589793),
    ],
)
def test_numbers(text, value):
    # mtn, which takes any value (a coefficient such as ma warns outside 0..10).
    assert defs(f"(Material m (mtn {text}))")["m"].mtn == value


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("inf", "expected a number, got 'inf'"),
        ("nan", "expected a number, got 'nan'"),
        ("-inf", "expected a number, got '-inf'"),
        ("0x10", "expected a number, got '0x10'"),
        ("1,5", "expected a number, got '1,5'"),
        ("1.2.3", "expected a number"),
        ("--1", "expected a number"),
        ("+", "expected a number"),
        (".", "expected a number"),
        ("e5", "expected a number"),
        ("1e", "expected a number"),
        ("١", "expected a number"),  # an Arabic-Indic digit: only ASCII digits count
        ("1_000", "expected a number"),
        ('"1"', "expected a number, got '\"1\"'"),
        ("1e999", "number out of range: '1e999'"),
        ("-1e309", "number out of range"),
    ],
)
def test_not_numbers(text, message):
    assert_error(f"(Material m\n (ma {text}))", re.escape(message), 2, 6)


def test_list_in_number_position():
    assert_error("(Material m (color 1 (2) 3))", r"expected a number, got '\('", 1, 22)


def test_expression_values_use_the_time():
    scene = parse("(Camera c (n {2*t}))", time=1.5)
    assert scene.definitions["c"].n == 3.0
    assert scene.time == 1.5


def test_expression_errors_are_located_inside_the_braces():
    assert_error("(Camera c (n {1 +\n   2 * foo}))", "unknown name 'foo'", 2, 8)
    assert_error("(Camera c\r\n (n {1/0}))", "division by zero", 2, 7)


@pytest.mark.parametrize(
    ("text", "col"),
    [
        ("{__import__('os')}", 15),
        ("{().__class__}", 16),
        ("{open('/etc/passwd')}", 15),
        ("{1; import os}", 16),
        ("{lambda: 1}", 15),
    ],
)
def test_hostile_expressions(text, col):
    err = error(f"(Camera c (n {text}))")
    assert err.where.line == 1
    assert err.where.col == col, str(err)


def test_expression_nesting_is_guarded():
    err = error("(Camera c (n {" + "(" * 10_000 + "1" + ")" * 10_000 + "}))")
    assert err.message.startswith("expression nested too deeply")


# --------------------------------------------------------------------------
# Structure


def test_unknown_command():
    assert_error("(Plane p)", "unknown command 'Plane'; the commands are Material, Sphere", 1, 2)


def test_commands_are_case_sensitive():
    assert_error("(material m)", r"unknown command 'material' \(did you mean 'Material'\?", 1, 2)
    assert_error("(RENDER g)", r"unknown command 'RENDER' \(did you mean 'Render'", 1, 2)


@pytest.mark.parametrize(
    ("text", "col"),
    [("Material m", 1), ("1", 1), ('"x"', 1), ("{1}", 1), ("  m", 3)],
)
def test_anything_but_a_command_at_top_level(text, col):
    assert_error(text, r"expected '\(' to start a command, got", 1, col)


def test_empty_command():
    assert_error("(G g)\n()", r"empty command '\(\)'", 2, 1)


def test_command_must_start_with_a_word():
    assert_error("((G g))", r"expected a command name after '\(', got '\('", 1, 2)
    assert_error('("G" g)', r"expected a command name after '\('", 1, 2)


def test_extra_closing_paren():
    assert_error("(G g))\n(Render g)", r"unmatched '\)': no '\(' is open here", 1, 6, tail="")


def test_unclosed_paren_at_the_end():
    assert_error("(G g)\n(Render g", r"unclosed '\(' opened here", 2, 1, tail="")
    assert_error("(G g (I a", r"unclosed '\(' opened here", 1, 6, tail="")


def test_unclosed_paren_that_swallowed_the_next_command():
    # The Material's ')' is missing: the Sphere lands inside it, and the error
    # points at the Material, not at some later '('.
    text = "(Material m (color 1 1 1)\n(Sphere s (material m))\n(G g (I a s))\n(Render g)\n"
    assert_error(text, r"unclosed '\(' opened here", 1, 1, tail="")


def test_balanced_sub_command_named_like_a_command_is_only_unknown():
    warned(MAT + "(Sphere s (material m) (Material q))", "unknown sub-command 'Material' in Sphere")


def test_unclosed_instance_inside_a_group():
    text = SPH + "(G g (I a s (T 1 2 3)\n (I b s))\n(Render g)\n"
    assert_error(text, r"unclosed '\(' opened here", 3, 1, tail="")


def test_unclosed_string_and_expression():
    assert_error('(Include m "mesh.obj)', "unclosed string", 1, 12, tail="")
    assert_error("(Camera c (n {1 + 2))", r"unclosed '\{' opened here", 1, 14, tail="")


def test_stray_closing_brace():
    assert_error("(Camera c (n 1}))", r"unexpected '\}' without a matching '\{'", 1, 15)


# --------------------------------------------------------------------------
# Hostile and pathological input


def test_deeply_nested_parentheses_do_not_recurse():
    depth = 50_000
    assert_error("(" * depth + ")" * depth, r"expected a command name after '\('", 1, 2, tail="")
    assert_error("(" * depth, r"unclosed '\(' opened here", 1, depth, tail="")


def test_deeply_nested_unknown_sub_command_is_skipped():
    depth = 50_000
    text = "(G g (deep " + "(" * depth + ")" * depth + "))\n(Render g)"
    with pytest.warns(SceneWarning, match="unknown sub-command 'deep' in G; skipped"):
        scene = parse_scene(text)
    assert scene.render == "g"


def test_many_instances():
    text = SPH + "(G g\n" + "(I a s (T 1 2 3))\n" * 5000 + ")\n(Render g)"
    scene = parse_scene(text)
    assert len(scene.definitions["g"].instances) == 5000


def test_garbage_bytes(tmp_path):
    path = tmp_path / "garbage.scd"
    path.write_bytes(b"(G g)\n(Render g)\n\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert info.value.where == Location(str(path), 3, 1)
    assert info.value.message.startswith("invalid UTF-8 byte 0x89")


def test_control_character():
    assert_error("(G g)\x00", r"unexpected control character U\+0000", 1, 6)


_soup = st.lists(
    st.sampled_from(
        [
            "(",
            ")",
            "(",
            ")",
            " ",
            "\n",
            "\r\n",
            "Material",
            "Sphere",
            "Light",
            "Camera",
            "Include",
            "G",
            "Render",
            "I",
            "T",
            "S",
            "R",
            "Xform",
            "color",
            "ma",
            "ka",
            "radius",
            "material",
            "type",
            "m",
            "g",
            "s",
            "1",
            "-2.5",
            "0",
            "{1/0}",
            "{t}",
            '"a.obj"',
            "#c\n",
            "}",
            "{",
            '"',
            "x y",
            "1e999",
            "\x00",
            "é",
        ]
    ),
    max_size=40,
).map(" ".join)


@settings(max_examples=300, deadline=None)
@given(st.one_of(_soup, st.text(max_size=60)))
def test_any_input_gives_a_scene_or_a_scene_error(text):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        try:
            scene = parse_scene(text, path="fuzz.scd")
        except SceneError as err:
            assert err.where is not None
            assert err.where.file == "fuzz.scd"
            assert err.where.line >= 1
            assert err.where.col >= 1
            assert err.message
        else:
            assert isinstance(scene.definitions[scene.render], Group)


# --------------------------------------------------------------------------
# Warnings


def test_warnings_are_formatted_and_issued_at_the_caller():
    with pytest.warns(SceneWarning) as record:
        scene = parse_scene("(Material m (foo))\n(G g)(Render g)", path="w.scd")
    assert scene.warnings == ("w.scd:1:13: unknown sub-command 'foo' in Material; skipped",)
    assert [str(w.message) for w in record] == list(scene.warnings)
    assert record[0].filename == __file__


def test_warnings_come_in_file_order():
    scene = warned(
        "(Material m (a))\n(Material n (b))\n(Material o (c))",
        "sub-command 'a'",
        count=3,
    )
    assert [w.split(":")[1] for w in scene.warnings] == ["1", "2", "3"]


def test_no_warnings_when_parsing_fails():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        with pytest.raises(SceneError):
            parse_scene("(Material m (foo))\n(Render nothing)")
    assert record == []


# --------------------------------------------------------------------------
# load_scene


def test_load_scene_reads_a_file(tmp_path):
    path = tmp_path / "a.scd"
    path.write_bytes(b"(G g)\r\n(Render g)\r\n")
    scene = load_scene(path, time=2.0)
    assert scene.path == path
    assert scene.render_where == Location(str(path), 2, 1)
    assert scene.time == 2.0


def test_load_scene_accepts_a_str_path(tmp_path):
    path = tmp_path / "a.scd"
    path.write_text("(G g)(Render g)")
    assert load_scene(str(path)).render_where.file == str(path)


def test_load_scene_skips_a_byte_order_mark(tmp_path):
    path = tmp_path / "a.scd"
    path.write_bytes(b"\xef\xbb\xbf(G g)(Render g)")
    assert load_scene(path).render_where == Location(str(path), 1, 6)


def test_load_scene_missing_file(tmp_path):
    path = tmp_path / "missing.scd"
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert info.value.where is None
    assert str(path) in str(info.value)
    assert str(info.value).startswith("cannot read scene file")


def test_load_scene_directory(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file") as info:
        load_scene(tmp_path)
    assert info.value.where is None


def test_load_scene_warnings(tmp_path):
    path = tmp_path / "w.scd"
    path.write_text("(G g (I a b))\n(Render g)\n")
    with pytest.warns(SceneWarning, match="instance 'a' of undefined 'b'; skipped") as record:
        scene = load_scene(path)
    assert scene.warnings == (f"{path}:1:11: instance 'a' of undefined 'b'; skipped",)
    assert record[0].filename == __file__


# --------------------------------------------------------------------------
# The course's own scene files

_ALL_SCENES = sorted(SCENES.glob("**/*.scd")) if SCENES.is_dir() else []
# The course's scene3-5 place a light 'dir' that they never define.
_UNDEFINED_DIR = {"scene3.scd", "scene4.scd", "scene5.scd"}


def _shared():
    if not SHARED.is_dir():
        pytest.skip("the course files (../shared/cs148) are not available")


@pytest.mark.shared
def test_course_scenes_are_present():
    _shared()
    assert len(_ALL_SCENES) >= 12


@pytest.mark.shared
@pytest.mark.parametrize("path", _ALL_SCENES, ids=lambda p: p.relative_to(SCENES).as_posix())
def test_course_scene_parses(path):
    _shared()
    if path.name in _UNDEFINED_DIR:
        with pytest.warns(SceneWarning, match="instance 'dir1' of undefined 'dir'; skipped"):
            scene = load_scene(path)
        assert len(scene.warnings) == 1
    else:
        scene = load_scene(path)
        assert scene.warnings == ()
    assert isinstance(scene.definitions[scene.render], Group)
    assert scene.dialect == ("berkeley" if path.parent.name == "berkeley" else "stanford")


@pytest.mark.shared
def test_course_scene1_values():
    _shared()
    scene = load_scene(SCENES / "scene1.scd")
    d = scene.definitions
    where = d["sphere1mat"].where
    assert d["sphere1mat"] == Material(
        "sphere1mat", (0.4, 0.5, 0.9), 0.1, 0.5, 0.5, 150.0, 1.0, 0.5, 0.0, 1.0, where
    )
    assert where == Location(str(SCENES / "scene1.scd"), 1, 1)
    assert d["sphere3mat"].msm == 0.5
    assert d["sph2"] == Sphere("sph2", 2.5, "sphere2mat", d["sph2"].where)
    assert [d[n].kind for n in ("amb", "dir", "pt")] == [
        LightKind.AMBIENT,
        LightKind.DIRECTIONAL,
        LightKind.POINT,
    ]
    assert (d["pt"].falloff, d["pt"].deaddistance) == (1.0, 1.0)
    assert (d["dir"].falloff, d["dir"].deaddistance) == (0.0, 0.1)
    cam = d["cam"]
    assert (cam.l, cam.r, cam.b, cam.t, cam.n) == (-1.0, 1.0, -1.0, 1.0, 3.0)
    group = d[scene.render]
    assert scene.render == "threespheres"
    (dir1,) = [i for i in group.instances if i.name == "dir1"]
    (xform,) = dir1.transforms
    assert xform.kind == "Xform"
    assert xform.values == (0, 0, -0.5, 0, 0, 0, -0.5, 0, 0, 0, 0.5, 0, 0, 0, 0, 0)
    assert xform.where.line == 39  # the Xform spans lines 39-42 (CRLF file)
    (s1,) = [i for i in group.instances if i.name == "s1"]
    assert s1.transforms == (Transform("T", (-2.5, -1.5, -17.0), s1.transforms[0].where),)
    assert [i.name for i in group.instances] == ["cam1", "dir1", "amb1", "pt1", "s1", "s2", "s3"]


@pytest.mark.shared
def test_course_ellipsoids_values():
    _shared()
    scene = load_scene(SCENES / "berkeley" / "ellipsoids.scd")
    d = scene.definitions
    assert scene.dialect == "berkeley"
    assert [d[n].kind for n in ("amb", "dir", "pt", "sunlt")] == [
        LightKind.AMBIENT,
        LightKind.DIRECTIONAL,
        LightKind.POINT,
        LightKind.POINT,
    ]
    pink = d["pinkmat"]
    assert (pink.ma, pink.ml, pink.ms, pink.msp, pink.msm, pink.mt, pink.mtn) == (
        0.1,
        0.7,
        0.5,
        20.0,
        0.0,
        0.0,
        1.0,
    )
    assert pink.mr == pink.ms
    assert d["cam"].n == 1.0
    ear = d["ear"].instances[0]
    assert [(t.kind, t.values) for t in ear.transforms] == [
        ("S", (0.1, 1.0, 0.05)),
        ("R", (-2.5, 1.0, 0.0, 0.0)),
        ("T", (0.0, 0.0, 0.27)),
    ]
    assert scene.render == "scene"
    assert len(d["scene"].instances) == 9


@pytest.mark.parametrize(
    ("keys", "side"),
    [("", 0.3), ("(size 2)", 2.0), ("(side 1.5)", 1.5), ("(offset .25)", 0.5), ("(size 0)", 0.0)],
)
def test_area_light_sides(keys, side):
    scene = parse(f"(Material m (ma 1))\n(Light l (type 3) {keys})")
    assert scene.definitions["l"].kind is LightKind.AREA
    assert scene.definitions["l"].size == side


def test_an_area_light_side_must_not_be_negative():
    with pytest.raises(SceneError, match=r"\(offset \.\.\.\) must not be negative"):
        parse("(Material m (ma 1))\n(Light l (type 3) (offset -1))")


def test_two_ways_of_giving_the_side_warn_and_size_wins():
    scene = warned(
        "(Material m (ma 1))\n(Light l (type 3) (offset 2) (size 1))",
        r"light 'l' gives \(size \.\.\.\) and \(offset \.\.\.\); \(size \.\.\.\) is used",
    )
    assert scene.definitions["l"].size == 1.0

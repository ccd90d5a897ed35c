"""Students' habits in scene files (issue 16 items 4, 5 and 6).

* ``md`` is ``ml``; ``(TRI name (material m) (V x1 y1 z1 x2 y2 z2 x3 y3 z3))`` inside a
  group is a one-triangle instance that renders as a mesh triangle does; the bump-map keys
  ``TextureBumpMap`` and ``PerlinBumpMap`` warn once each; a coefficient far outside
  [0, 1] warns once, saying what its pixels will do.
* ``--dialect {auto,stanford,berkeley}`` (``dialect=`` in the API): in auto mode a
  Berkeley choice is said once, with the rule and the flag that overrides it.
* Unknown top-level commands stay errors that offer ``--skip-unknown``
  (``skip_unknown=True``), which skips each with a warning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import raytracer
from raytracer.cli.main import main
from raytracer.core.errors import SceneError
from raytracer.scene import load_scene, parse_scene
from raytracer.scene.model import Mesh
from raytracer.world.model import flatten
from tests.helpers import check_against_reference
from tests.reference_tracer import render_reference

TAIL = "\n(G zz)\n(Render zz)\n"


def read(text, **kwargs):
    """Parse; return the scene and its warnings (kept, not raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = parse_scene(text, path="t.scd", **kwargs)
    return scene, [str(w.message) for w in caught]


def run(capsys, *args):
    """The CLI in-process, one worker: (exit status, stderr)."""
    code = main([*map(str, args), "--workers", "1", "--quiet"])
    return code, capsys.readouterr().err


# --------------------------------------------------------------------------------------
# md


def test_md_is_ml():
    scene, given = read("(Material m (ma .1) (md .3) (ms .7))" + TAIL)
    assert given == [] and scene.definitions["m"].ml == 0.3
    assert scene.dialect == "stanford"


def test_md_with_ml_warns_where_the_later_is_and_the_later_wins():
    scene, given = read("(Material m (ml .5)\n  (md .3))" + TAIL)
    assert given == [
        "t.scd:2:3: repeated sub-command 'md' in Material (first at 1:13 as 'ml');"
        " the last one wins"
    ]
    assert scene.definitions["m"].ml == 0.3
    assert read("(Material m (md .3) (ml .5))" + TAIL)[0].definitions["m"].ml == 0.5


def test_md_messages_name_md():
    with pytest.raises(SceneError, match=r"missing number: \(md x\) needs 1"):
        parse_scene("(Material m (md))" + TAIL)


# --------------------------------------------------------------------------------------
# TRI

CAMERA = "(Camera cam (l -1) (r 1) (b -1) (t 1) (n 1))"
LIT = (
    "(Material blue (color .25 .3 .9) (ma .3) (ml .7) (ms .4) (msp 20) (mr 0))"
    "(Material floor (color .8 .8 .7) (ma .3) (ml .6) (ms 0) (mr .3))"
    "(Light amb (type 0) (color .3 .3 .3)) (Light sun (type 1) (color .8 .8 .8))"
    "(Light lamp (type 2) (color 3 3 3) (falloff 1))"
    "(Sphere ball (material floor))"
)
# One triangle in the plane z = 0 (a right triangle, counter-clockwise seen from +z), the
# same as an OBJ file's face.
CORNERS = "-1.5 -1 0  1.5 -1 0  0 1.5 0"
OBJ = "v -1.5 -1 0\nv 1.5 -1 0\nv 0 1.5 0\nf 1 2 3\n"


def tri_scene(tmp_path, as_tri: bool, placement="(T 0 0 -4)"):
    if as_tri:
        shape = ""
        part = f"(G part (TRI t1 (material blue) (V {CORNERS})))"
    else:
        (tmp_path / "tri.obj").write_text(OBJ)
        shape = '(Include tri "tri.obj" (material blue))'
        part = "(G part (I t1 tri))"
    text = (
        f"{LIT}{CAMERA}{shape}{part}"
        "(G g (I c cam) (I a amb) (I s sun (R -30 1 0 0)) (I l lamp (T 1 1 -1))"
        f" (I b ball (S 20 20 20) (T 0 -21.2 -4)) (I p part (R 20 0 1 0) {placement}))"
        "(Render g)"
    )
    path = tmp_path / ("tri.scd" if as_tri else "obj.scd")
    path.write_text(text)
    return load_scene(path)


def test_tri_is_a_one_triangle_mesh_in_the_group_frame(tmp_path):
    scene = tri_scene(tmp_path, as_tri=True)
    meshes = [d for d in scene.definitions.values() if isinstance(d, Mesh)]
    assert len(meshes) == 1
    assert meshes[0].corners == ((-1.5, -1.0, 0.0), (1.5, -1.0, 0.0), (0.0, 1.5, 0.0))
    assert meshes[0].material == "blue"
    (instance,) = scene.definitions["part"].instances
    assert instance.name == "t1" and instance.target == meshes[0].name
    assert instance.transforms == ()


@pytest.mark.parametrize("placement", ["(T 0 0 -4)", "(S 1 2 1) (R 30 0 0 1) (T .5 0 -5)"])
def test_tri_renders_exactly_as_the_same_triangle_of_an_obj(tmp_path, placement):
    tri = raytracer.render(tri_scene(tmp_path, True, placement), size=(24, 24), spp=1)
    obj = raytracer.render(tri_scene(tmp_path, False, placement), size=(24, 24), spp=1)
    np.testing.assert_array_equal(tri, obj)
    assert (tri[:, :, 2] > 0.5).sum() > 20  # the blue triangle is in view


def test_tri_matches_the_reference(tmp_path):
    scene = tri_scene(tmp_path, True)
    size = (16, 16)
    reference = render_reference(scene, size=size, spp=4, depth=2)
    check_against_reference(raytracer.render(scene, size=size, spp=4, depth=2), reference, size)


def test_the_students_second_name_is_read_and_ignored():
    text = f"(Material m (ma 1))(G g (TRI tri_I tri (material m ) (V {CORNERS}) ) )(Render g)"
    scene, given = read(text)
    assert given == [] and scene.definitions["g"].instances[0].name == "tri_I"


@pytest.mark.parametrize(
    ("body", "message", "col"),
    [
        ("(TRI t (material m))", r"TRI 't' has no \(V x1 y1 z1 x2 y2 z2 x3 y3 z3\)", 25),
        (f"(TRI t (V {CORNERS}))", r"TRI 't' has no \(material", 6),
        (
            f"(TRI t (material m) (V {CORNERS[:-2]}))",
            r"missing number: \(V x1 .* needs 9, got 8",
            55,
        ),
        (f"(TRI t (material q) (V {CORNERS}))", "undefined material 'q'", 23),
        ("(TRI)", r"expected a name after 'TRI'", 10),
    ],
)
def test_tri_errors_are_located(body, message, col):
    with pytest.raises(SceneError, match=message) as info:
        parse_scene(f"(Material m (ma 1))\n(G g {body})\n(Render g)", path="t.scd")
    assert str(info.value.where) == f"t.scd:2:{col}"


def test_the_student_triangle_file_renders_its_triangle(shared_dir):
    path = shared_dir / "cs148/students/Aakash1312+CS421_Project/data/triangle.scd"
    if not path.is_file():
        pytest.skip("triangle.scd is not available")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    # Only the file's instance of an undefined light is warned about.
    assert [str(w.message).split(": ", 1)[1] for w in caught] == [
        "instance 'dir1' of undefined 'dir'; skipped"
    ]
    assert flatten(scene).primitive_counts()["triangle"] == 1
    image = raytracer.render(scene, size=(8, 8), spp=1, depth=0)
    assert np.isfinite(image).all() and image.max() > 0


# --------------------------------------------------------------------------------------
# Bump maps and coefficients far out of range


def test_bump_map_keys_warn_once_each_naming_the_feature():
    text = (
        '(Material a (color 1 0 0) (TextureBumpMap "noise2.png") (ma .1))\n'
        "(Material b (PerlinBumpMap 0.1 500 1 1 122424) (ml .2))\n"
        "(Material c (PerlinBumpMap 0.1 50 5 1 122424) (ml .5))" + TAIL
    )
    scene, given = read(text)
    assert given == [
        "t.scd:1:27: TextureBumpMap (bump mapping from an image) is not rendered: materials"
        " that use it shade as smooth surfaces; skipped in Material here and wherever else"
        " it is used",
        "t.scd:2:13: PerlinBumpMap (bump mapping from Perlin noise) is not rendered:"
        " materials that use it shade as smooth surfaces; skipped in Material here and"
        " wherever else it is used",
    ]
    assert scene.definitions["a"].ma == 0.1 and scene.definitions["c"].ml == 0.5


@pytest.mark.parametrize(
    ("sub", "says"),
    [
        ("(ms 1000) (mr 0)", "its highlights are up to 1000 times each light: they will clip"),
        ("(ma 50)", "its ambient term is 50 times the ambient light: it will clip"),
        ("(ml 12)", "its diffuse term is up to 12 times each light: its lit side will clip"),
        ("(mr 11)", "each reflection in it is 11 times what it mirrors"),
        ("(mt 20)", "what shows through it is 20 times as bright"),
        ("(kd -2)", "a negative coefficient takes light away: where it acts, pixels go darker"),
    ],
)
def test_a_coefficient_far_outside_0_1_warns_once_saying_what_the_pixels_do(sub, says):
    _, given = read(f"(Material m (color 1 1 1) {sub})" + TAIL)
    assert len(given) == 1, given
    key, value = sub.split(")")[0][1:].split()
    assert given[0].startswith(
        f"t.scd:1:{29 + len(key)}: ({key} {value}) in material 'm' is far outside 0..1"
    )
    assert says in given[0]


def test_ms_far_out_says_that_mr_follows_it():
    _, given = read("(Material m (ms 1000))" + TAIL)
    assert given[0].endswith("and mr, which defaults to ms, makes reflections clip too")


@pytest.mark.parametrize(
    "sub", ["(ms 10)", "(ma 0)", "(ml 1.5)", "(msp 1000)", "(mtn 40)", "(ka 3)"]
)
def test_coefficients_within_0_10_and_exponents_do_not_warn(sub):
    assert read(f"(Material m {sub})" + TAIL)[1] == []


# --------------------------------------------------------------------------------------
# The dialect

KD_LIGHTS = (
    "(Material m (color 1 1 1)\n (ka .1) (kd .5))\n"
    "(Light a (type 0)) (Light b (type 1)) (Light c (type 2)) (Light d (type 3))"
)
STANFORD_KINDS = ["ambient", "directional", "point", "area"]
BERKELEY_KINDS = ["directional", "point", "spot", "ambient"]


def kinds(scene):
    return [scene.definitions[n].kind for n in "abcd"]


def test_auto_chooses_berkeley_for_k_keywords_and_notes_why_and_how_to_override():
    scene, given = read(KD_LIGHTS + TAIL)
    assert given == [] and scene.dialect == "berkeley" and kinds(scene) == BERKELEY_KINDS
    assert scene.dialect_note == (
        "t.scd:2:2: reading (type k) of lights in the Berkeley numbering (0 directional,"
        " 1 point, 2 spot, 3 ambient), the rule for files whose materials use the Berkeley"
        " keywords ka kd ks ... (here 'ka'); --dialect stanford (dialect='stanford') reads"
        " the types as 0 ambient, 1 directional, 2 point, 3 area; a file written for the"
        " raycaster assignment, which had no reflections, renders as meant with --depth 0"
        " (mr defaults to ks)"
    )


def test_stanford_keeps_the_k_keywords_and_numbers_lights_the_stanford_way():
    scene, given = read(KD_LIGHTS + TAIL, dialect="stanford")
    assert given == [] and scene.dialect == "stanford" and scene.dialect_note == ""
    assert kinds(scene) == STANFORD_KINDS
    assert (scene.definitions["m"].ma, scene.definitions["m"].ml) == (0.1, 0.5)


def test_berkeley_can_be_forced_on_a_stanford_file():
    text = KD_LIGHTS.replace("ka", "ma").replace("kd", "ml") + TAIL
    assert kinds(read(text)[0]) == STANFORD_KINDS
    scene, given = read(text, dialect="berkeley")
    assert given == [] and kinds(scene) == BERKELEY_KINDS and scene.dialect_note == ""


def test_a_stanford_file_has_no_note_and_mixed_keywords_warn_instead():
    assert read("(Material m (ml 1))" + TAIL)[0].dialect_note == ""
    scene, given = read("(Material m (ml 1) (ks .5))" + TAIL)
    assert scene.dialect == "berkeley" and scene.dialect_note == ""
    assert len(given) == 1 and "--dialect stanford" in given[0]
    # With the dialect given, mixing is no question: no warning.
    assert read("(Material m (ml 1) (ks .5))" + TAIL, dialect="stanford")[1] == []


def test_an_unknown_dialect_is_a_value_error():
    with pytest.raises(ValueError, match="dialect must be one of auto, stanford, berkeley"):
        parse_scene("(G g)(Render g)", dialect="iitb")


def test_the_cli_says_so_once_in_auto_mode_only(capsys, tmp_path):
    path = tmp_path / "k.scd"
    path.write_text(
        "(Material m (color 1 1 1) (ka .5) (kd .5))\n(Sphere s (material m))\n(Camera c)\n"
        "(Light l (type 3) (color 1 1 1))\n(G g (I c1 c) (I l1 l) (I s1 s (T 0 0 3)))\n"
        "(Render g)\n"
    )
    out = tmp_path / "o.npy"
    code, err = run(capsys, path, out, "--size", "4x4")
    assert code == 0
    assert err.count("note:") == 1
    assert err.startswith(f"{path}:1:27: note: reading (type k) of lights in the Berkeley")
    assert "--dialect stanford" in err
    berkeley = np.load(out)
    for dialect in ("berkeley", "stanford"):
        code, err = run(capsys, path, out, "--size", "4x4", "--dialect", dialect)
        assert code == 0 and err == ""
    # Read the Stanford way, type 3 is an area light, not the ambient light.
    assert not np.array_equal(np.load(out), berkeley)


def test_dunkit_with_k_keywords_renders_as_the_course_file_with_dialect_stanford(
    capsys, shared_dir, tmp_path
):
    # The student's copy of the course's dunkit.scd, written with ka kd ks: its author
    # meant the course's light numbers (0 ambient, 1 directional, 2 point).
    student = shared_dir / "cs148/students/Aakash1312+RayTracer/data/dunkit.scd"
    course = shared_dir / "cs148/scenes/dunkit.scd"
    if not (student.is_file() and course.is_file()):
        pytest.skip("dunkit.scd is not available")
    size = ["--size", "24x24", "--spp", "1", "--depth", "1"]
    a, b, c = tmp_path / "a.npy", tmp_path / "b.npy", tmp_path / "c.npy"
    assert run(capsys, student, a, *size, "--dialect", "stanford") == (0, "")
    assert run(capsys, course, b, *size) == (0, "")
    np.testing.assert_array_equal(np.load(a), np.load(b))
    code, err = run(capsys, student, c, *size)
    # Its lights are named amb (type 0), dir (type 1), pt (type 2): a warning says so,
    # in place of the note every Berkeley file gets.
    assert code == 0 and not np.array_equal(np.load(c), np.load(b))
    assert err.count("\n") == 1 and ": warning: light 'amb' is (type 0)" in err
    assert err.rstrip().endswith("render with --dialect stanford if they are right")


# --------------------------------------------------------------------------------------
# Unknown commands

UNKNOWN = (
    "(Material m (color 1 1 1) (ma 1))\n(Sphere s (material m))\n(Camera c)\n"
    "(Light a (type 0) (color 1 1 1))\n"
    "(Plane first (normal 0 1 0) (material m))\n(Sphear t (material m))\n"
    "(G g (I c1 c) (I a1 a) (I s1 s (T 0 0 3)) (I f1 first))\n(Render g)\n"
)


def test_an_unknown_command_is_an_error_that_offers_skip_unknown():
    with pytest.raises(SceneError) as info:
        parse_scene(UNKNOWN, path="t.scd")
    assert str(info.value.where) == "t.scd:5:2"
    assert info.value.message.startswith("unknown command 'Plane'; the commands are")
    assert info.value.message.endswith(
        "; --skip-unknown (skip_unknown=True) renders the rest without it"
    )


def test_skip_unknown_warns_once_per_command_and_renders_the_rest():
    scene, given = read(UNKNOWN, skip_unknown=True)
    assert given == [
        "t.scd:5:2: unknown command 'Plane'; skipped with all it holds (--skip-unknown)",
        "t.scd:6:2: unknown command 'Sphear'; skipped with all it holds (--skip-unknown)",
        "t.scd:7:49: instance 'f1' of undefined 'first'; skipped",
    ]
    assert set(scene.definitions) == {"m", "s", "c", "a", "g"}
    image = raytracer.render(scene, size=(5, 5), spp=1)
    assert image[2, 2].tolist() == [1.0, 1.0, 1.0]


def test_skip_unknown_keeps_the_case_hint():
    _, given = read("(sphere s)" + TAIL, skip_unknown=True)
    assert given == [
        "t.scd:1:2: unknown command 'sphere' (did you mean 'Sphere'? commands are"
        " case-sensitive); skipped with all it holds (--skip-unknown)"
    ]


def test_the_cli_offers_and_takes_skip_unknown(capsys, tmp_path):
    path = tmp_path / "u.scd"
    path.write_text(UNKNOWN)
    out = tmp_path / "o.png"
    code, err = run(capsys, path, out, "--size", "4x4")
    assert code == 1 and not out.exists()
    assert err.startswith(f"{path}:5:2: unknown command 'Plane'")
    assert "--skip-unknown" in err
    code, err = run(capsys, path, out, "--size", "4x4", "--skip-unknown")
    assert code == 0 and out.exists()
    assert err.splitlines()[:2] == [
        f"{path}:5:2: warning: unknown command 'Plane'; skipped with all it holds (--skip-unknown)",
        f"{path}:6:2: warning: unknown command 'Sphear'; skipped with all it holds"
        " (--skip-unknown)",
    ]

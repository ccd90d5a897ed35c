"""Hostile numbers and students' meanings, round 3 (issue 25, "Numbers" and "Rendering what
students meant").

Each family gets a located one-line error or warning, no traceback and no NumPy warning:
the section-9 kinds' lengths and exponents, placed sizes and subnormal scales, float32's
own range, MTL values at the edge and each key's range, indices of refraction, 2D
scene-graph files, light names that contradict the dialect, a negative near distance and
colours far outside 0..1. Most cases run the command line in-process (the suite turns
every RuntimeWarning into an error, so a leaked one fails the test); the headline cases
also run in a subprocess, as a user would.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.cli.main import main
from raytracer.scene import parse_scene

HEAD = """(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .2 .2 .2))
(Light lamp (type 2) (color 1 1 1))
(Material m (color .8 .5 .3) (ma .2) (ml .7) (ms .2) (msp 10))
"""


def scene_file(tmp_path: Path, definition: str, placement: str = "", name: str = "s.scd") -> Path:
    """HEAD, the definition of ``obj`` on line 5, and a group placing it (line 6)."""
    path = tmp_path / name
    path.write_text(
        HEAD
        + definition
        + f"\n(G g (I c cam) (I a amb) (I l lamp (T 1 2 0)) (I o obj {placement} (T 0 0 -4)))"
        + "\n(Render g)\n"
    )
    return path


def run(capsys, *args) -> tuple[int, str]:
    """The command line in-process, one worker: (exit status, stderr)."""
    code = main([*map(str, args), "--workers", "1", "--quiet"])
    return code, capsys.readouterr().err


def assert_clean(err: str) -> None:
    assert "Traceback" not in err, err
    assert "encountered in" not in err and "RuntimeWarning" not in err, err
    assert "floating-point trouble" not in err, err


def one_error(capsys, path: Path, *options, at: str, has: str) -> str:
    """Exit 1, one line on stderr, at ``path:at``, saying ``has``; no image written."""
    out = path.parent / "o.png"
    code, err = run(capsys, path, out, "--size", "12x12", *options)
    assert code == 1, err
    assert_clean(err)
    assert err.count("\n") == 1, err
    assert err.startswith(f"{path}:{at}: " if at else "raytracer: "), err
    assert has in err, err
    assert not out.exists()
    return err


def one_warning(capsys, path: Path, *options, at: str, has: str) -> str:
    """Exit 0, one warning line on stderr at ``path:at``, saying ``has``."""
    code, err = run(capsys, path, path.parent / "o.png", "--size", "8x8", "--spp", "1", *options)
    assert code == 0, err
    assert_clean(err)
    assert err.count("\n") == 1, err
    assert err.startswith(f"{path}:{at}: warning: "), err
    assert has in err, err
    return err


def quiet(capsys, path: Path, *options) -> None:
    """Exit 0 and nothing at all on stderr."""
    code, err = run(capsys, path, path.parent / "o.png", "--size", "8x8", "--spp", "1", *options)
    assert (code, err) == (0, "")


# --------------------------------------------------------------------------------------
# The section-9 kinds' own numbers


SMALL = "is smaller than the supported 1e-50"


@pytest.mark.parametrize(
    ("definition", "col", "has"),
    [
        ("(Lens obj (radius 1e-300) (width 1e-300) (material m))", 19, "a lens's radius 1e-300"),
        ("(Lens obj (radius 1) (width 1e-300) (material m))", 29, "a lens's width 1e-300"),
        ("(Cylinder obj (radius 1e-300) (top 0 1e-300 0) (material m))", 23, "a cylinder's radius"),
        ("(Cylinder obj (radius 1e-60) (top 0 1e-60 0) (material m))", 23, "radius 1e-60"),
        ("(Cone obj (radius 1e-300) (top 0 1e-300 0) (material m))", 19, "a cone's radius"),
        ("(Torus obj (major 1e-300) (minor 1e-300) (material m))", 19, "a torus's major radius"),
        ("(Torus obj (major 1) (minor 1e-300) (material m))", 29, "a torus's minor radius"),
        (
            "(Quadric obj (coeffs 1 1 1 0 0 0 0 0 0 -1) (bounds -1e-300 -1 -1 1e-300 1 1)"
            " (material m))",
            52,
            "a quadric's box side along x 2e-300",
        ),
    ],
)
def test_lengths_of_the_new_kinds_are_checked_where_written(capsys, tmp_path, definition, col, has):
    path = scene_file(tmp_path, definition)
    one_error(capsys, path, at=f"5:{col}", has=f"{has} {SMALL}" if "1e-300" in has else has)
    with pytest.raises(raytracer.SceneError, match=SMALL):
        raytracer.load_scene(path)


@pytest.mark.parametrize(
    ("exponents", "col", "label"), [("1e-308 1", 30, "e"), ("1 1e-308", 32, "n")]
)
def test_a_tiny_superquadric_exponent_is_a_located_error(capsys, tmp_path, exponents, col, label):
    path = scene_file(tmp_path, f"(Superquadric obj (exponents {exponents}) (material m))")
    one_error(
        capsys, path, at=f"5:{col}", has=f"exponent {label} = 1e-308 is smaller than the supported"
    )


def test_small_superquadric_exponents_above_the_bound_render_as_a_box():
    # 1e-6 is the smallest exponent: a box to within a millionth of its size.
    text = HEAD + "(Superquadric obj (exponents 1e-6 1e-6) (material m))\n"
    box = "(G g (I c cam) (I a amb) (I l lamp (T 1 2 0)) (I o obj (T 0 0 -4)))\n(Render g)\n"
    image = raytracer.render(parse_scene(text + box), size=(12, 12), spp=1)
    assert np.isfinite(image).all() and image.max() > 0.1


def test_tiny_quadric_coefficients_are_the_same_surface():
    # Homogeneous: 2^-1000 times the unit sphere's equation is the unit sphere, bit for bit
    # (an exact rescaling), and 1e-300 times it the same to rounding.
    group = "(G g (I c cam) (I a amb) (I l lamp (T 1 2 0)) (I o obj (T 0 0 -4)))\n(Render g)\n"
    images = []
    for k in (1.0, 2.0**-1000, 1e-300):
        coeffs = " ".join(repr(k * c) for c in (1, 1, 1, 0, 0, 0, 0, 0, 0, -1))
        text = HEAD + f"(Quadric obj (coeffs {coeffs}) (material m))\n" + group
        images.append(raytracer.render(parse_scene(text), size=(12, 12), spp=1))
    np.testing.assert_array_equal(images[1], images[0])
    np.testing.assert_allclose(images[2], images[0], rtol=0, atol=1e-12)
    assert images[0].max() > 0.1


@pytest.mark.parametrize(
    ("definition", "placement", "has"),
    [
        # Uniform: no singular transform, but the placed cylinder is 1e-310 across.
        ("(Cylinder obj (material m))", "(S 1e-310 1e-310 1e-310)", "makes its cylinder 1e-310"),
        ("(Torus obj (material m))", "(S 1e-60 1e-60 1e-60)", "makes its torus 2.5e-61"),
        ("(Lens obj (material m))", "(S 1e-60 1e-60 1e-60)", "makes its lens 5e-61"),
        ("(Superquadric obj (material m))", "(S 1e-55 1e-55 1e-55)", "makes its superquadric"),
        # A subnormal stretch: the singular-transform error, and nothing before it.
        ("(Sphere obj (material m))", "(S 1 1 1e-310)", "singular transform: instance 'o'"),
        ("(Cone obj (material m))", "(S 1e-320 1 1)", "singular transform: instance 'o'"),
    ],
)
def test_placed_sizes_and_subnormal_scales_are_located_errors(
    capsys, tmp_path, definition, placement, has
):
    path = scene_file(tmp_path, definition, placement)
    one_error(capsys, path, at="6:47", has=has)


# --------------------------------------------------------------------------------------
# float32's own range


def far_light(tmp_path: Path, where: str = "1e20 2 0", color: str = "1 1 1") -> Path:
    path = tmp_path / "far.scd"
    path.write_text(
        HEAD.replace("(color 1 1 1)", f"(color {color}) (falloff 2)")
        + "(Sphere obj (material m))\n"
        + f"(G g (I c cam) (I a amb) (I l lamp (T {where})) (I o obj (T 0 0 -4)))\n(Render g)\n"
    )
    return path


@pytest.mark.parametrize(
    ("where", "color", "has"),
    [
        ("1e20 2 0", "1 1 1", "its numbers reach 1e+20, beyond the 1e+18 float32 supports"),
        ("1 2 0", "1e30 1e30 1e30", "its numbers reach 1e+30"),
    ],
)
def test_float32_refuses_what_it_cannot_hold_and_names_the_fix(capsys, tmp_path, where, color, has):
    path = far_light(tmp_path, where, color)
    err = one_error(capsys, path, "--dtype", "float32", at="", has=has)
    assert "use float64 (the default)" in err
    # float64 holds it: the same scene renders, without a word.
    quiet(capsys, path)


def test_float32_refuses_a_scene_smaller_than_it_resolves(capsys, tmp_path):
    path = scene_file(tmp_path, "(Sphere obj (material m))", "(S 1e-40 1e-40 1e-40)")
    text = path.read_text().replace("(T 0 0 -4)))", "(T 0 0 -4e-40)))")
    path.write_text(text.replace("(T 1 2 0)", "(T 1e-40 2e-40 0)"))
    one_error(capsys, path, "--dtype", "float32", at="", has="smallest primitive is 1e-40 across")


@pytest.mark.parametrize("kind", ["Cylinder", "Cone", "Lens", "Sphere", "Torus"])
def test_float32_refuses_a_primitive_tiny_against_the_scene(capsys, tmp_path, kind):
    # 1e-10 across, four units from the eye: its own frame's coordinates reach 4e10, whose
    # fourth powers overflow float32. float64 renders it.
    path = scene_file(tmp_path, f"({kind} obj (material m))", "(S 1e-10 1e-10 1e-10)")
    err = one_error(capsys, path, "--dtype", "float32", at="", has="a ratio beyond the 1e+08")
    assert "use float64 (the default)" in err
    quiet(capsys, path)


def test_float32_renders_a_large_scene_inside_its_range(capsys, tmp_path):
    # Everything scaled by 1e15: inside float32's range, the same picture as float64.
    path = tmp_path / "large.scd"
    path.write_text(
        HEAD.replace("(n 1)", "(n 1e15)").replace("-.5", "-5e14").replace(".5)", "5e14)")
        + "(Sphere obj (material m))\n"
        + "(G g (I c cam) (I a amb) (I l lamp (T 1e15 2e15 0))"
        + " (I o obj (S 1e15 1e15 1e15) (T 0 0 -4e15)))\n(Render g)\n"
    )
    out32, out64 = tmp_path / "a.npy", tmp_path / "b.npy"
    assert run(capsys, path, out32, "--size", "12x12", "--dtype", "float32") == (0, "")
    assert run(capsys, path, out64, "--size", "12x12") == (0, "")
    assert np.load(out64).max() > 0.1
    assert np.abs(np.load(out32) - np.load(out64)).max() < 2 / 255


# --------------------------------------------------------------------------------------
# MTL values at the edge, and each key's range


def mtl_scene(tmp_path: Path, lines: str) -> Path:
    (tmp_path / "lib.mtl").write_text(f"newmtl a\n{lines}\n")
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    path = tmp_path / "s.scd"
    path.write_text(
        HEAD + '(Mtllib "lib.mtl")\n(MatMesh "m.obj")\n'
        "(G g (I c cam) (I a amb) (I l lamp (T 1 2 0)) (I o default (T -.5 -.5 -3)))\n"
        "(Render g)\n"
    )
    return path


@pytest.mark.parametrize(
    ("line", "col", "has"),
    [
        ("Kd 1e308", 4, "Kd value 1e+308 is outside the supported range"),
        ("Kd 1 1e308 1", 6, "Kd value 1e+308 is outside"),
        ("Ns -5", 4, "Ns (the highlight exponent) must not be negative, got -5"),
        (
            "Ni 1e-308",
            4,
            "Ni (the index of refraction) 1e-308 is outside the supported 0.001..1000",
        ),
        ("Ni 1e6", 4, "Ni (the index of refraction) 1e+06 is outside"),
        ("d -1e300", 3, "d value -1e+300 is outside the supported range"),
        ("d -3", 3, "d (dissolve: 1 is opaque) must be in 0..1, got -3"),
        ("Tr 2", 4, "Tr (transparency: 0 is opaque) must be in 0..1, got 2"),
    ],
)
def test_mtl_values_out_of_range_are_errors_in_the_library(capsys, tmp_path, line, col, has):
    path = mtl_scene(tmp_path, line)
    out = tmp_path / "o.png"
    code, err = run(capsys, path, out, "--size", "8x8")
    assert code == 1 and err.count("\n") == 1, err
    assert_clean(err)
    assert err.startswith(f"{tmp_path / 'lib.mtl'}:2:{col}: {has}"), err
    assert not out.exists()


@pytest.mark.parametrize(("line", "has"), [("Kd 50 1 1", "clip to full colour"), ("Ks -3", "dark")])
def test_mtl_colours_far_outside_0_1_warn_once_and_render(capsys, tmp_path, line, has):
    path = mtl_scene(tmp_path, f"{line}\nnewmtl b\n{line}")
    code, err = run(capsys, path, tmp_path / "o.png", "--size", "8x8", "--spp", "1")
    assert code == 0 and err.count("\n") == 1, err  # the second material is not noted again
    assert err.startswith(f"{tmp_path / 'lib.mtl'}:2:1: warning: {line.split()[0]} "), err
    assert has in err and "far outside 0..1" in err
    assert_clean(err)


@pytest.mark.parametrize("line", ["Ni 0", "Ni 1.5", "d 0.5\nTr 0.2", "Ns 0", "Kd 1 0 0\nKs 0.5"])
def test_mtl_values_in_range_say_nothing(capsys, tmp_path, line):
    quiet(capsys, mtl_scene(tmp_path, line))


@pytest.mark.parametrize(("value", "fine"), [("1e-308", False), ("5000", False), ("1.5", True)])
def test_an_index_of_refraction_has_a_range_in_scene_files_too(capsys, tmp_path, value, fine):
    path = scene_file(tmp_path, "(Sphere obj (material m))")
    path.write_text(path.read_text().replace("(msp 10))", f"(msp 10) (mt .5) (mtn {value}))"))
    if fine:
        quiet(capsys, path)
    else:
        one_error(capsys, path, at="4:76", has="an index of refraction must be in 0.001..1000")


# --------------------------------------------------------------------------------------
# Files from the students: 2D scenes, light names, near distance, colours

TWO_D = {
    "polygon": "(Polygon sq (0 0) (1 0) (1 1) (0 1))\n(Material red (color 1 0 0))\n"
    "(G house (I base sq (material red)) (I roof sq (T 0 1) (S 1 .5)))\n(Render house)\n",
    "vertices": "(Material red (color 1 0 0))\n(Shape tri (vertices (0 0) (1 0) (0 1)))\n"
    "(G g (I a tri (T 1 2)))\n(Render g)\n",
}


@pytest.mark.parametrize(("name", "at"), [("polygon", "1:1"), ("vertices", "2:1")])
def test_a_2d_scene_graph_file_says_so_first(capsys, tmp_path, name, at):
    path = tmp_path / f"{name}.scd"
    path.write_text(TWO_D[name])
    for extra in ((), ("--skip-unknown",)):
        err = one_error(capsys, path, *extra, at=at, has="this file looks like a 2D scene")
        assert "this renderer renders 3D scenes" in err


def test_a_3d_scene_with_pairs_of_numbers_is_not_taken_for_2d(capsys, tmp_path):
    # It has a camera: the pairs are whatever they are, and the usual errors apply.
    path = tmp_path / "s.scd"
    path.write_text(HEAD + "(Polygon p (0 0) (1 0) (1 1))\n(G g (I c cam))\n(Render g)\n")
    one_error(capsys, path, at="5:2", has="unknown command 'Polygon'")


LIGHTS = """(Light {a} (type {ta}) (color .2 .2 .2))
(Light {d} (type {td}) (color .8 .8 .8))
(Light {p} (type {tp}) (color 1 1 1))
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Sphere s (material m))
(G g (I c cam) (I a1 {a}) (I d1 {d} (R 30 1 0 0)) (I p1 {p} (T 1 2 0)) (I s1 s (T 0 0 -4)))
(Render g)
"""


def lights_file(tmp_path: Path, material: str, names="amb dir pt", types="0 1 2") -> Path:
    a, d, p = names.split()
    ta, td, tp = types.split()
    path = tmp_path / "lights.scd"
    path.write_text(material + "\n" + LIGHTS.format(a=a, d=d, p=p, ta=ta, td=td, tp=tp))
    return path


BERKELEY = "(Material m (color .8 .5 .3) (ka .2) (kd .7) (ks .2) (ksp 10))"
STANFORD = "(Material m (color .8 .5 .3) (ma .2) (ml .7) (ms .2) (msp 10))"


def test_berkeley_keywords_with_stanford_light_names_warn_naming_the_flag(capsys, tmp_path):
    path = lights_file(tmp_path, BERKELEY)
    err = one_warning(capsys, path, at="2:18", has="light 'amb' is (type 0): ambient as its name")
    assert err.rstrip().endswith("render with --dialect stanford if they are right")
    assert "note:" not in err
    quiet(capsys, path, "--dialect", "stanford")


def test_stanford_keywords_with_berkeley_light_names_warn_naming_the_other_flag(capsys, tmp_path):
    path = lights_file(tmp_path, STANFORD, types="3 0 1")
    err = one_warning(capsys, path, at="2:18", has="light 'amb' is (type 3): ambient")
    assert "--dialect berkeley" in err


@pytest.mark.parametrize(
    ("material", "names", "types"),
    [
        (BERKELEY, "amb dir pt", "3 0 1"),  # a true Berkeley file: only the note
        (BERKELEY, "la lb lc", "0 1 2"),  # names that say nothing: only the note
        (STANFORD, "amb dir pt", "0 1 2"),  # a true Stanford file: nothing
        (STANFORD, "amb sun lamp", "0 1 2"),
    ],
)
def test_light_names_that_agree_print_nothing_extra(capsys, tmp_path, material, names, types):
    path = lights_file(tmp_path, material, names, types)
    code, err = run(capsys, path, tmp_path / "o.png", "--size", "8x8", "--spp", "1")
    assert code == 0 and "warning" not in err, err
    if material == BERKELEY:
        assert err.count("\n") == 1 and ": note: reading (type k)" in err
        assert "--depth 0" in err  # the raycaster files' advice is in the note
    else:
        assert err == ""


def test_a_negative_near_distance_warns_where_it_is_written(capsys, tmp_path):
    path = scene_file(tmp_path, "(Sphere obj (material m))")
    path.write_text(path.read_text().replace("(n 1)", "(n -1)"))
    err = one_warning(capsys, path, at="1:46", has="negative near distance (n -1)")
    assert "mirrored left to right" in err
    path.write_text(path.read_text().replace(" (n -1)", ""))  # the default: no word
    quiet(capsys, path)


@pytest.mark.parametrize(
    ("old", "new", "at", "has"),
    [
        ("(color .8 .5 .3) (ma", "(color 40 .5 .3) (ma", "4:20", "(color 40 0.5 0.3) of material"),
        ("(color .8 .5 .3) (ma", "(color .8 -2 .3) (ma", "4:20", "go darker"),
        ("(type 0) (color .2 .2 .2)", "(type 0) (color 20 20 20)", "2:28", "light 'amb' has"),
        ("(type 2) (color 1 1 1)", "(type 2) (color 50 50 50)", "3:29", "no falloff"),
    ],
)
def test_colours_far_outside_0_1_warn_at_the_colour(capsys, tmp_path, old, new, at, has):
    path = scene_file(tmp_path, "(Sphere obj (material m))")
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    one_warning(capsys, path, at=at, has=has)


def test_a_bright_light_with_a_falloff_is_not_warned_about(capsys, tmp_path):
    path = scene_file(tmp_path, "(Sphere obj (material m))")
    path.write_text(path.read_text().replace("(color 1 1 1))", "(color 50 50 50) (falloff 2))"))
    quiet(capsys, path)


# --------------------------------------------------------------------------------------
# The headline cases through a real process


@pytest.mark.parametrize(
    ("kind", "has"),
    [
        ("lens", "a lens's radius 1e-300 is smaller than the supported"),
        ("mtl", "Kd value 1e+308 is outside the supported range"),
        ("float32", "--dtype float32 cannot hold this scene"),
    ],
)
def test_headline_cases_in_a_subprocess(tmp_path, kind, has):
    options = []
    if kind == "lens":
        path = scene_file(tmp_path, "(Lens obj (radius 1e-300) (width 1e-300) (material m))")
    elif kind == "mtl":
        path = mtl_scene(tmp_path, "Kd 1e308")
    else:
        path, options = far_light(tmp_path), ["--dtype", "float32"]
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "raytracer",
            str(path),
            str(tmp_path / "o.png"),
            "--quiet",
            *options,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert_clean(done.stderr)
    assert has in done.stderr


# --------------------------------------------------------------------------------------
# Numbers that compound: in range one by one, beyond it bounce after bounce

MIRRORS = """(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color 1 1 1))
(Material m (color 1 1 1) (ma 1) (ml .7) (ms .2) (msp 10) (mr {mr}))
(Sphere s (material m))
(G g (I c cam) (I a amb) (I s1 s (S 10 10 .5) (T 0 0 -3)) (I s2 s (S 10 10 .5) (T 0 0 3)))
(Render g)
"""


def test_mirrors_that_compound_beyond_float64_are_refused_naming_depth(capsys, tmp_path):
    path = tmp_path / "mirrors.scd"
    path.write_text(MIRRORS.format(mr="1e49"))
    out = tmp_path / "o.npy"
    code, err = run(capsys, path, out, "--size", "8x8", "--spp", "1", "--depth", "10")
    assert code == 1 and not out.exists(), err
    assert_clean(err)
    lines = err.splitlines()
    assert len(lines) == 2 and "(mr 1e+49)" in lines[0]  # the coefficient's own warning
    assert lines[1].startswith(f"raytracer: {path}: this scene's numbers could compound")
    assert "over 10 bounces reach about 1e" in lines[1] and "lower --depth" in lines[1]
    # Two bounces stay inside float64: the render goes on (its pixels are huge, as warned).
    code, err = run(capsys, path, out, "--size", "8x8", "--spp", "1", "--depth", "2")
    assert code == 0 and "could compound" not in err
    assert_clean(err)
    # Ordinary mirrors compound to nothing whatever the depth.
    path.write_text(MIRRORS.format(mr=".9"))
    quiet(capsys, path, "--depth", "40")


def test_mtl_speculars_that_compound_are_refused_before_rendering(capsys, tmp_path):
    # Ks 1e49 is mr 1e49 in an MTL material (mr defaults to ms).
    path = mtl_scene(tmp_path, "Ks 1e49")
    code, err = run(capsys, path, tmp_path / "o.png", "--size", "8x8", "--depth", "8")
    assert code == 1 and "could compound beyond float64" in err, err
    assert_clean(err)


def test_float32_products_are_bounded_by_float32(capsys, tmp_path):
    # Each number is inside float32's range, their product is not.
    path = far_light(tmp_path, "1 2 0", "1e17 1e17 1e17")
    path.write_text(path.read_text().replace("(ml .7)", "(ml 1e9)"))
    code, err = run(capsys, path, tmp_path / "o.png", "--size", "8x8", "--dtype", "float32")
    assert code == 1 and "could compound beyond float32" in err, err
    assert "render in float64 (the default)" in err
    assert_clean(err)

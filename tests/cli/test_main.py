"""The command line, ``python -m raytracer SCENE OUT`` (issue 2 item 5, issue 4 item 2).

Most tests run :func:`raytracer.cli.main.main` in-process; two run the real module in a
subprocess.
"""

import importlib
import json
import os
import re
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

import raytracer
from raytracer.cli.main import build_parser, main
from raytracer.core.errors import SceneError
from raytracer.io.images import to_8bit
from raytracer.scene import load_scene

# The module (raytracer.render is the function of that name).
render_module = importlib.import_module("raytracer.jobs.render")

# A sphere filling the middle of the view, ambient and directional light; values above 1
# in the middle (the ambient light is bright) so that .npy shows it is not clipped.
SCENE = """(Material m (color .5 .25 1) (ma 1) (ml .5) (mr 0))
(Sphere s (material m))
(Light a (type 0) (color 1.6 1.6 1.6))
(Light sun (type 1) (color .5 .5 .5))
(Camera cam (l -1) (r 1) (b -1) (t 1) (n 1))
(G g (I c1 cam) (I a1 a) (I d1 sun) (I s1 s (T 0 0 -3)))
(Render g)
"""

# The same with a singular transform on the sphere at line 5, column 21.
BAD = """(Material m (color 1 1 1) (ma 1))
(Sphere s (material m))
(Camera cam)
(G g (I c1 cam)
  (I s1 s (T 1 0 0) (S 0 1 1)))
(Render g)
"""


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "scene.scd"
    path.write_text(SCENE)
    return path


def run(capsys, *args):
    """Run the CLI in-process with one worker; returns (exit status, stdout, stderr)."""
    code = main([*map(str, args), "--workers", "1"])
    out, err = capsys.readouterr()
    return code, out, err


def usage_error(capsys, *args):
    with pytest.raises(SystemExit) as info:
        main(list(map(str, args)))
    _, err = capsys.readouterr()
    return info.value.code, err


def expected_image(path, size=(12, 10), **options):
    w, h = size
    return raytracer.render(load_scene(path), size=(w, h), **options)


def leftovers(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".part")]


# --------------------------------------------------------------------------------------
# Usage


def test_help_documents_every_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    flags = {s for a in build_parser()._actions for s in a.option_strings if s.startswith("--")}
    wanted = {"--size", "--spp", "--depth", "--time", "--stats", "--quiet", "--help"}
    assert wanted <= flags
    for flag in flags:
        assert flag in text, flag
    for action in build_parser()._actions:
        assert action.help, action.dest
    assert "perfect square" in text
    for default in ("512x512", "(default: 4)", "(default: 3)", "(default: 0)"):
        assert default in text.replace("\n", " ").replace("  ", " "), default
    for extension in (".png", ".jpg", ".ppm", ".npy"):
        assert extension in text


def test_defaults():
    args = build_parser().parse_args(["a.scd", "b.png"])
    assert args.size == (512, 512)
    assert args.spp == 4 and args.depth == 3 and args.time == 0.0
    assert not args.quiet and args.stats is None


@pytest.mark.parametrize("spp", ["5", "2", "0", "-4", "four"])
def test_spp_must_be_a_perfect_square(capsys, scene_file, tmp_path, spp):
    code, err = usage_error(capsys, scene_file, tmp_path / "o.png", "--spp", spp)
    assert code == 2
    if spp != "four":
        assert "perfect square" in err
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("size", ["0x5", "5x0", "foo", "5", "5x", "-3x4", "2.5x3"])
def test_bad_sizes_are_usage_errors(capsys, scene_file, tmp_path, size):
    code, err = usage_error(capsys, scene_file, tmp_path / "o.png", "--size", size)
    assert code == 2 and "--size" in err


@pytest.mark.parametrize("depth", ["-1", "x"])
def test_bad_depths_are_usage_errors(capsys, scene_file, tmp_path, depth):
    code, _ = usage_error(capsys, scene_file, tmp_path / "o.png", "--depth", depth)
    assert code == 2


def test_an_unknown_extension_is_refused_before_rendering(capsys, tmp_path, monkeypatch):
    def no_render(*args, **kwargs):
        raise AssertionError("rendered before checking the output format")

    monkeypatch.setattr(render_module, "render_full", no_render)
    # The scene does not even exist: the format is checked first.
    code, _, err = run(capsys, tmp_path / "missing.scd", tmp_path / "out.gif")
    assert code == 1
    assert "out.gif" in err and ".png" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# Output formats


@pytest.mark.parametrize("extension", [".png", ".ppm"])
def test_lossless_8bit_formats_read_back_exactly(capsys, scene_file, tmp_path, extension):
    out = tmp_path / f"image{extension}"
    code, _, _ = run(capsys, scene_file, out, "--size", "12x10", "--spp", "4", "--quiet")
    assert code == 0
    pixels = iio.imread(out)
    assert pixels.shape == (10, 12, 3) and pixels.dtype == np.uint8
    expected = to_8bit(expected_image(scene_file))
    assert np.array_equal(pixels, expected)
    assert expected.max() == 255 and expected.min() == 0  # clipped at both ends


def test_jpeg_is_written_and_reads_back_close(capsys, scene_file, tmp_path):
    out = tmp_path / "image.jpg"
    code, _, _ = run(capsys, scene_file, out, "--size", "32x24", "--quiet")
    assert code == 0
    pixels = iio.imread(out).astype(int)
    assert pixels.shape == (24, 32, 3)
    expected = to_8bit(expected_image(scene_file, size=(32, 24))).astype(int)
    # Lossy (observed: a mean error of ~5 levels at this size), but the same picture: a
    # transposed, flipped or channel-swapped image would be off by far more.
    assert np.abs(pixels - expected).mean() < 8
    assert np.abs(pixels.mean(axis=(0, 1)) - expected.mean(axis=(0, 1))).max() < 4


def test_npy_is_float32_h_w_3_and_not_clipped(capsys, scene_file, tmp_path):
    out = tmp_path / "image.npy"
    code, _, _ = run(capsys, scene_file, out, "--size", "12x10", "--quiet")
    assert code == 0
    data = np.load(out)
    assert data.dtype == np.float32 and data.shape == (10, 12, 3)
    expected = expected_image(scene_file)
    assert np.array_equal(data, expected.astype(np.float32))
    assert data.max() > 1.0  # the centre is brighter than white: kept, not clipped


def test_written_files_get_the_usual_permissions(capsys, scene_file, tmp_path):
    # Like any other program's output: 0666 minus the umask (not the 0600 of a temp file).
    umask = os.umask(0o022)
    os.umask(umask)
    for name in ("a.png", "a.npy"):
        out = tmp_path / name
        assert run(capsys, scene_file, out, "--size", "4x4", "--spp", "1", "--quiet")[0] == 0
        assert out.stat().st_mode & 0o777 == 0o666 & ~umask, name


def test_an_existing_output_is_replaced_on_success(capsys, scene_file, tmp_path):
    out = tmp_path / "image.png"
    out.write_bytes(b"old")
    assert run(capsys, scene_file, out, "--size", "6x6", "--quiet")[0] == 0
    assert iio.imread(out).shape == (6, 6, 3)
    assert leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------
# Errors and warnings


def test_a_scene_error_prints_file_line_col_message_and_writes_nothing(capsys, tmp_path):
    scene = tmp_path / "bad.scd"
    scene.write_text(BAD)
    out = tmp_path / "out.png"
    code, stdout, err = run(capsys, scene, out, "--size", "8x8")
    assert code == 1
    assert stdout == ""
    with pytest.raises(SceneError) as info:
        raytracer.flatten(load_scene(scene))
    assert err == f"{info.value}\n"
    assert err.startswith(f"{scene}:5:21: singular transform")
    assert not out.exists()
    assert leftovers(tmp_path) == []


def test_a_failed_render_leaves_an_existing_output_untouched(capsys, tmp_path):
    scene = tmp_path / "bad.scd"
    scene.write_text(BAD)
    for name in ("out.png", "out.npy"):
        out = tmp_path / name
        out.write_bytes(b"precious bytes \x00\xff")
        code, _, err = run(capsys, scene, out, "--size", "8x8")
        assert code == 1 and re.match(rf"^{re.escape(str(scene))}:\d+:\d+: ", err)
        assert out.read_bytes() == b"precious bytes \x00\xff"
    assert leftovers(tmp_path) == []


def test_a_failed_write_leaves_no_part_file_and_the_old_output(
    capsys, scene_file, tmp_path, monkeypatch
):
    image_io = importlib.import_module("raytracer.io.images")

    def disk_full(image):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(image_io, "_as_float32", disk_full)
    out = tmp_path / "out.npy"
    out.write_bytes(b"old")
    code, _, err = run(capsys, scene_file, out, "--size", "4x4")
    assert code == 1 and "No space left" in err and "Traceback" not in err
    assert out.read_bytes() == b"old"
    assert leftovers(tmp_path) == []


def test_an_interrupted_render_writes_nothing(capsys, scene_file, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(render_module, "render_full", interrupted)
    out = tmp_path / "out.png"
    code, _, err = run(capsys, scene_file, out)
    assert code == 130 and "interrupted" in err
    assert not out.exists() and leftovers(tmp_path) == []


def test_an_output_folder_that_does_not_exist_is_an_error(capsys, scene_file, tmp_path):
    code, _, err = run(capsys, scene_file, tmp_path / "no" / "such" / "o.png", "--size", "4x4")
    assert code == 1 and err.startswith("raytracer: ") and "Traceback" not in err


def test_a_parse_error_is_reported_the_same_way(capsys, tmp_path):
    scene = tmp_path / "syntax.scd"
    scene.write_text("(Material m (color 1 1 1)\n(Sphere s (material m))\n")
    code, _, err = run(capsys, scene, tmp_path / "o.png")
    assert code == 1
    assert re.fullmatch(rf"{re.escape(str(scene))}:\d+:\d+: [^\n]+\n", err), err


def test_a_missing_scene_file_is_an_error_without_a_traceback(capsys, tmp_path):
    code, _, err = run(capsys, tmp_path / "nope.scd", tmp_path / "o.png")
    assert code == 1 and "nope.scd" in err and "Traceback" not in err
    assert not (tmp_path / "o.png").exists()


def test_warnings_print_compiler_style_and_the_render_goes_on(capsys, tmp_path):
    scene = tmp_path / "warn.scd"
    scene.write_text(SCENE.replace("(Material m ", "(Material m (foo 1) "))
    out = tmp_path / "o.png"
    code, _, err = run(capsys, scene, out, "--size", "4x4", "--quiet")
    assert code == 0 and out.exists()
    assert err == f"{scene}:1:13: warning: unknown sub-command 'foo' in Material; skipped\n"


# --------------------------------------------------------------------------------------
# Stats, quiet, time


def test_stats_json(capsys, scene_file, tmp_path):
    stats = tmp_path / "stats.json"
    code, _, _ = run(
        capsys, scene_file, tmp_path / "o.png", "--size", "7x5", "--spp", "9", "--stats", stats
    )
    assert code == 0
    report = json.loads(stats.read_text())
    assert report["rays"]["camera"] == 7 * 5 * 9
    assert report["rays"]["shadow"] > 0  # the directional light is on the visible side
    assert report["rays"]["bounce"] == 0  # no mirror
    assert isinstance(report["rays"]["shadow"], int)
    assert report["effects"][0] == "camera" and "directional_shadows" in report["effects"]
    assert "bounce" not in report["effects"]
    assert isinstance(report["seconds"], dict)
    assert all(isinstance(v, int | float) and v >= 0 for v in report["seconds"].values())
    assert leftovers(tmp_path) == []


def test_stats_count_bounces_with_a_mirror(capsys, tmp_path):
    scene = tmp_path / "mirror.scd"
    scene.write_text(SCENE.replace("(mr 0)", "(mr .5)"))
    stats = tmp_path / "stats.json"
    assert run(capsys, scene, tmp_path / "o.npy", "--size", "6x6", "--stats", stats)[0] == 0
    report = json.loads(stats.read_text())
    assert report["rays"]["bounce"] > 0 and "bounce" in report["effects"]
    stats0 = tmp_path / "stats0.json"
    assert (
        run(capsys, scene, tmp_path / "o.npy", "--size", "6x6", "--depth", "0", "--stats", stats0)[
            0
        ]
        == 0
    )
    assert json.loads(stats0.read_text())["rays"]["bounce"] == 0


def test_quiet_prints_nothing_on_success(capsys, scene_file, tmp_path):
    code, out, err = run(capsys, scene_file, tmp_path / "o.png", "--size", "4x4", "--quiet")
    assert code == 0 and out == "" and err == ""


def test_without_quiet_a_summary_goes_to_stderr(capsys, scene_file, tmp_path):
    code, out, err = run(capsys, scene_file, tmp_path / "o.png", "--size", "4x4")
    assert code == 0 and out == ""
    assert "camera" in err and "4x4" in err


def test_time_feeds_t_expressions(capsys, tmp_path):
    scene = tmp_path / "t.scd"
    scene.write_text(
        SCENE.replace("(color .5 .25 1)", "(color {t} {t / 2} 0)").replace("(ml .5)", "(ml 0)")
    )
    for time, expected in [(None, 0.0), ("0.25", 0.25)]:
        out = tmp_path / "o.npy"
        args = ["--size", "5x5", "--spp", "1", "--quiet"]
        if time is not None:
            args += ["--time", time]
        assert run(capsys, scene, out, *args)[0] == 0
        centre = np.load(out)[2, 2]
        # ma * C * A with ma = 1, A = 1.6: float32 of 1.6 t and 0.8 t.
        assert centre.tolist() == pytest.approx([1.6 * expected, 0.8 * expected, 0.0], rel=1e-6)


# --------------------------------------------------------------------------------------
# The real thing


def test_python_dash_m_raytracer_renders(scene_file, tmp_path):
    out = tmp_path / "o.png"
    done = subprocess.run(
        [sys.executable, "-m", "raytracer", str(scene_file), str(out), "--size", "8x6", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and done.stderr == ""
    assert iio.imread(out).shape == (6, 8, 3)


def test_python_dash_m_raytracer_reports_a_scene_error(tmp_path):
    scene = tmp_path / "bad.scd"
    scene.write_text(BAD)
    out = tmp_path / "o.ppm"
    done = subprocess.run(
        [sys.executable, "-m", "raytracer", str(scene), str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 1
    assert done.stderr.startswith(f"{scene}:5:21: singular transform")
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert not out.exists()


def test_opaque_renders_glass_as_the_course_reference_did(capsys, tmp_path):
    glass = tmp_path / "glass.scd"
    glass.write_text(SCENE.replace("(mr 0))", "(mr 0) (mt .6) (mtn 1.5))", 1))
    out = tmp_path / "out.npy"
    code, _, err = run(capsys, glass, out, "--size", "12x10", "--opaque", "--quiet")
    assert code == 0, err
    expected = expected_image(glass, transmission=False)
    np.testing.assert_array_equal(np.load(out), expected.astype(np.float32))
    assert not np.array_equal(expected, expected_image(glass))  # the glass does show

"""The command line of python -m raytracer.check: exit statuses, the JSON file, the report."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.check.cli import main
from raytracer.io.images import write_image

DATA = Path(__file__).parents[1] / "data" / "mistakes"
SCENE = DATA / "plain.scd"


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    folder = tmp_path_factory.mktemp("student")
    world = raytracer.flatten(raytracer.load_scene(SCENE))
    good, bad = folder / "good.png", folder / "bad.png"
    write_image(good, raytracer.render(world, size=(24, 20)))
    write_image(bad, raytracer.render(world, size=(24, 20), mistake="no-shadows"))
    return good, bad


def test_a_passing_image_exits_0_and_its_json_has_an_empty_list(images, tmp_path, capsys):
    out = tmp_path / "good.json"
    assert main([str(SCENE), str(images[0]), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["verdict"] == "pass" and result["mistakes"] == []
    assert result["pixels_off"] == 0 and result["size"] == [24, 20]
    assert "pass" in capsys.readouterr().out


def test_a_failing_image_exits_1_with_the_mistake_in_json_and_report(images, tmp_path):
    out, report = tmp_path / "bad.json", tmp_path / "bad.png"
    assert main([str(SCENE), str(images[1]), "--json", str(out), "--report", str(report)]) == 1
    result = json.loads(out.read_text())
    assert {"verdict", "pixels_off", "max_error", "ssim", "terms", "mistakes"} <= set(result)
    assert result["verdict"] == "fail"
    assert set(result["terms"]) == {"ambient", "diffuse", "specular", "reflection", "refraction"}
    assert result["mistakes"][0]["name"] == "no-shadows"
    assert set(result["mistakes"][0]) == {"name", "score"}
    assert "no-reflection" in result["indistinguishable"]
    import imageio.v3 as iio

    picture = iio.imread(report)
    assert picture.shape[1] > 4 * 24 and picture.shape[2] == 3


@pytest.mark.parametrize(
    "trouble",
    ["missing image", "not an image", "wrong size", "scene error", "missing scene"],
)
def test_unusable_input_exits_2_with_one_line(images, tmp_path, capsys, trouble):
    scene, image, extra = SCENE, images[0], []
    if trouble == "missing image":
        image = tmp_path / "nothing.png"
    elif trouble == "not an image":
        image = tmp_path / "text.png"
        image.write_text("hello")
    elif trouble == "wrong size":
        extra = ["--size", "32x32"]
    elif trouble == "scene error":
        scene = tmp_path / "broken.scd"
        scene.write_text("(Material m (color 1 1 1)\n(Sphere s (material nowhere))\n")
    else:
        scene = tmp_path / "absent.scd"
    assert main([str(scene), str(image), *extra]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_python_m_raytracer_check_runs_and_its_help_lists_the_mistakes(images):
    root = Path(__file__).parents[2]
    wide = {**os.environ, "COLUMNS": "400"}  # argparse wraps names at their hyphens
    done = subprocess.run(
        [sys.executable, "-m", "raytracer.check", "--help"],
        capture_output=True,
        text=True,
        cwd=root,
        check=True,
        env=wide,
    )
    assert "no-ray-offset" in done.stdout and "Exit status" in done.stdout
    done = subprocess.run(
        [sys.executable, "-m", "raytracer.check", str(SCENE), str(images[1]), "--quiet"],
        capture_output=True,
        text=True,
        cwd=root,
    )
    assert done.returncode == 1 and done.stdout == ""


def test_npy_images_are_read_as_float(tmp_path):
    world = raytracer.flatten(raytracer.load_scene(SCENE))
    out = tmp_path / "student.npy"
    np.save(out, raytracer.render(world, size=(16, 16)).astype(np.float32))
    assert main([str(SCENE), str(out), "--quiet"]) == 0

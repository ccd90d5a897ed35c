"""``raytracer.explain``: one pixel's ray tree agrees with the render, number for number."""

from __future__ import annotations

import json

import numpy as np
import pytest

from raytracer import render
from raytracer.cli.main import main as render_main
from raytracer.core.rays import Rays
from raytracer.core.settings import RenderSettings
from raytracer.explain import explain, explain_pixels
from raytracer.explain.cli import main
from raytracer.explain.record import Recorder
from raytracer.explain.text import format_tree
from raytracer.integrator.camera import Tile, camera_rays
from raytracer.integrator.loop import render_tile
from raytracer.jobs.render import prepare_job
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten
from tests.helpers import REPO

DATA = REPO / "tests" / "data" / "explain"
SIZE = (40, 30)


def _pixels(seed: int, count: int, size=SIZE) -> list[tuple[int, int]]:
    rng = np.random.default_rng(seed)
    return [(int(rng.integers(size[0])), int(rng.integers(size[1]))) for _ in range(count)]


def _nodes(node):
    yield node
    for child in (node.reflected, node.transmitted):
        if child is not None:
            yield from _nodes(child)


def _check_sums(tree) -> None:
    """Every node: ambient + sum(diffuse + specular) + mr R + mt T; the pixel: the mean."""
    for root in tree.samples:
        for node in _nodes(root):
            if node.hit is None:
                assert not node.color.any() and not node.lights
                continue
            total = node.ambient + sum(
                (light.diffuse + light.specular for light in node.lights), np.zeros(3)
            )
            for weight, child in ((node.mr, node.reflected), (node.mt, node.transmitted)):
                if child is not None:
                    total = total + weight * child.color
            np.testing.assert_allclose(node.color, total, rtol=1e-12, atol=1e-15)
            # The integrator's own local sum (ambient + diffuse + specular) agrees too.
            local = node.ambient + sum(
                (light.diffuse + light.specular for light in node.lights), np.zeros(3)
            )
            np.testing.assert_allclose(node.local, local, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tree.mean_of_samples(), tree.color, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    ("scene", "options"),
    [
        ("room.scd", {"spp": 4, "light_samples": 4}),
        ("room.scd", {"spp": 1, "light_samples": 9, "jitter": True, "seed": 7}),
        ("room.scd", {"spp": 4, "transmission": False, "light_samples": 1}),
        ("berkeley.scd", {"spp": 4}),
    ],
)
def test_the_pixel_is_the_rendered_pixel_and_the_sums_hold(scene, options):
    world = flatten(load_scene(DATA / scene))
    image = render(world, size=SIZE, **options).astype(np.float32)  # what .npy holds
    hits = 0
    pixels = _pixels(len(scene) + options["spp"], 12)
    for tree in explain_pixels(world, pixels, size=SIZE, **options):
        x, y = tree.pixel
        assert np.array_equal(np.float32(tree.color), image[y, x]), (x, y)
        _check_sums(tree)
        hits += sum(node.hit is not None for node in tree.samples)
    assert hits  # the pixels are not all background


@pytest.mark.filterwarnings("ignore::raytracer.core.errors.RenderWarning")  # the floor's scale
def test_float32_renders_agree_too():
    world = flatten(load_scene(DATA / "room.scd"))
    options = {"spp": 1, "light_samples": 4, "dtype": np.float32}
    image = render(world, size=SIZE, **options).astype(np.float32)
    pixels = _pixels(3, 8)
    for tree in explain_pixels(world, pixels, size=SIZE, **options):
        x, y = tree.pixel
        assert np.array_equal(np.float32(tree.color), image[y, x]), (x, y)
        _check_sums(tree)


def test_the_tree_names_what_each_ray_hit_and_where():
    world = flatten(load_scene(DATA / "room.scd"))
    names = set()
    for tree in explain_pixels(world, _pixels(11, 40), size=SIZE, spp=1, light_samples=4):
        for root in tree.samples:
            for node in _nodes(root):
                if node.hit is not None:
                    names.add(node.hit.name)
                    assert node.hit.where.startswith(str(DATA / "room.scd") + ":")
                    assert [light.name for light in node.lights] == ["sun1", "bulb1", "panel1"]
    assert {"floor1", "ball1", "lens1"} <= names


def test_a_mirror_has_a_reflected_child_weighted_by_mr():
    world = flatten(load_scene(DATA / "room.scd"))
    found = False
    row = [(x, 17) for x in range(SIZE[0])]
    for tree in explain_pixels(world, row, size=SIZE, spp=1, light_samples=1):
        node = tree.samples[0]
        if node.hit is not None and node.hit.name == "shiny1":
            assert node.mr == pytest.approx(0.8) and node.reflected is not None
            assert node.reflected.via == "reflected" and node.reflected.depth == 1
            found = True
    assert found


def test_a_miss_is_black_with_no_hit():
    scene = parse_scene(
        "(Material m (color 1 0 0) (ma 1)) (Sphere s (material m)) (Light a (type 0)"
        " (color 1 1 1)) (Camera c) (G g (I c1 c) (I a1 a) (I s1 s (T 0 0 5))) (Render g)"
    )
    tree = explain(scene, (0, 0), size=(8, 8), spp=4)
    assert all(node.hit is None for node in tree.samples)
    assert tree.color.tolist() == [0, 0, 0] and tree.rgb8.tolist() == [0, 0, 0]
    data = tree.to_json()
    assert data["samples"][0] == {
        "hit": None,
        "ambient": [0.0, 0.0, 0.0],
        "lights": [],
        "reflected": None,
        "mr": 0.0,
        "transmitted": None,
        "mt": 0.0,
        "color": [0.0, 0.0, 0.0],
    }
    hit = explain(scene, (4, 4), size=(8, 8), spp=1)
    assert hit.samples[0].hit.name == "s1" and hit.rgb8.tolist() == [255, 0, 0]


def test_the_json_has_the_documented_shape(tmp_path, capsys):
    out = tmp_path / "pixel.json"
    args = [str(DATA / "room.scd"), "--pixel", "20,20", "--size", "40x30", "--spp", "4"]
    assert main([*args, "--light-samples", "4", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"pixel", "samples", "color", "rgb8"}
    assert data["pixel"] == [20, 20] and len(data["samples"]) == 4
    node_keys = {"hit", "ambient", "lights", "reflected", "mr", "transmitted", "mt", "color"}

    def check(node):
        assert set(node) == node_keys
        if node["hit"] is not None:
            assert set(node["hit"]) == {"name", "where", "t", "point", "normal"}
        for light in node["lights"]:
            assert set(light) == {"name", "visibility", "diffuse", "specular"}
            assert 0 <= light["visibility"] <= 1
        total = np.array(node["ambient"])
        for light in node["lights"]:
            total = total + (np.array(light["diffuse"]) + np.array(light["specular"]))
        for child, weight in ((node["reflected"], node["mr"]), (node["transmitted"], node["mt"])):
            if child is not None:
                check(child)
                total = total + weight * np.array(child["color"])
        if node["hit"] is not None:
            np.testing.assert_allclose(node["color"], total, rtol=1e-12, atol=1e-15)

    for node in data["samples"]:
        check(node)
    mean = np.mean([node["color"] for node in data["samples"]], axis=0)
    np.testing.assert_allclose(data["color"], mean, rtol=1e-12, atol=1e-15)
    text = capsys.readouterr().out
    assert text.startswith("pixel 20,20 of ") and "8-bit value" in text


def test_the_cli_agrees_with_the_npy_the_renderer_writes(tmp_path, capsys):
    npy = tmp_path / "room.npy"
    options = ["--size", "24x18", "--spp", "1", "--light-samples", "4", "--workers", "1"]
    assert render_main([str(DATA / "room.scd"), str(npy), *options, "--quiet"]) == 0
    image = np.load(npy)
    for x, y in _pixels(5, 4, (24, 18)):
        out = tmp_path / f"{x}_{y}.json"
        pixel = ["--pixel", f"{x},{y}"]
        assert main([str(DATA / "room.scd"), *pixel, *options, "--json", str(out)]) == 0
        color = np.float32(json.loads(out.read_text())["color"])
        assert np.array_equal(color, image[y, x])
    capsys.readouterr()


def test_text_shows_the_formula_with_its_numbers():
    world = flatten(load_scene(DATA / "room.scd"))
    text = format_tree(explain(world, (20, 26), size=SIZE, spp=1, light_samples=4))
    assert "hit floor1 (floor) at " in text
    assert "ambient  ma·C·A = 0.2 × 0.8 × 0.3 = 0.048" in text
    assert "diffuse  ml·C·I·max(l·n,0) = 0.6 × 0.8 × " in text
    assert "light panel1 (area, " in text and "of 4 samples reach the point" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--pixel", "40,3"], "raytracer.explain: --pixel 40,3 is outside the 40x30 image"),
        (["--pixel", "3"], "expected X,Y"),
    ],
)
def test_usage_errors_exit_2_with_one_line(argv, message, capsys):
    assert main([str(DATA / "room.scd"), "--size", "40x30", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err


def test_scene_errors_are_located_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.scd"
    bad.write_text("(Material m (color 1 1 1))\n(Sphere s (material nothing))\n")
    assert main([str(bad), "--pixel", "0,0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{bad}:2:")
    assert main([str(tmp_path / "missing.scd"), "--pixel", "0,0"]) == 2


@pytest.mark.parametrize(
    "name", ["teapot.scd", "refr1.scd", "area_0.15.scd", "dunkit.scd", "berkeley/threespheres.scd"]
)
def test_course_scenes(name, course_scene):
    """The course's own scenes: a mesh (the teapot), glass, an area light, the Berkeley dialect."""
    world = flatten(load_scene(course_scene(name)))
    size = (24, 24)
    image = render(world, size=size, spp=1, light_samples=4).astype(np.float32)
    seen = 0
    pixels = [(x, y) for x in range(2, 24, 5) for y in range(2, 24, 5)]
    trees = explain_pixels(world, pixels, size=size, spp=1, light_samples=4)
    for tree in trees:
        x, y = tree.pixel
        assert np.array_equal(np.float32(tree.color), image[y, x]), (x, y)
        _check_sums(tree)
        seen += tree.samples[0].hit is not None
    assert seen


@pytest.mark.parametrize(("terms", "exhaustive"), [(False, False), (True, False), (False, True)])
def test_a_recorder_changes_nothing_the_tile_computes(terms, exhaustive):
    """The recorder takes the light terms apart and adds them back: the same bits."""
    world = flatten(load_scene(DATA / "room.scd"))
    settings = RenderSettings(size=SIZE, spp=4, light_samples=9, jitter=True, exhaustive=exhaustive)
    job = prepare_job(world, settings)
    tile = Tile(5, 4, 12, 9)
    args = (job.world, job.aggregate, job.plan, settings, tile)
    plain = render_tile(*args, terms=terms)
    recorded = render_tile(*args, terms=terms, recorder=Recorder(job.world, job.aggregate))
    assert plain.keys() == recorded.keys()
    for name, image in plain.items():
        assert np.array_equal(image, recorded[name]), name


def test_json_to_stdout_replaces_the_text(capsys):
    args = [str(DATA / "berkeley.scd"), "--pixel", "6,8", "--size", "20x20", "--spp", "1"]
    assert main([*args, "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["pixel"] == [6, 8] and data["samples"][0]["hit"]["name"] == "big1"
    assert [light["name"] for light in data["samples"][0]["lights"]] == ["key1", "spot1"]


def test_every_kind_of_primitive_is_named():
    world = flatten(load_scene(DATA / "room.scd"))
    # One pixel whose camera ray hits each primitive, found by a nearest-hit query.
    aggregate = prepare_job(world, RenderSettings(size=SIZE, spp=1)).aggregate
    origin, direction, sample = camera_rays(world.camera, Tile(0, 0, *SIZE), SIZE, 1)
    prim = aggregate.intersect_closest(Rays(origin, direction)).prim
    first = {}
    for p, s in zip(prim, sample, strict=True):
        first.setdefault(int(p), divmod(int(s), SIZE[0])[::-1])
    first.pop(-1, None)
    trees = explain_pixels(world, first.values(), size=SIZE, spp=1, light_samples=1, depth=0)
    names = {(tree.samples[0].hit.kind, tree.samples[0].hit.name) for tree in trees}
    assert [tree.samples[0].hit.prim for tree in trees] == list(first)
    assert {("torus", "ring1"), ("superquadric", "blob1"), ("triangle", "wedge1")} <= names
    assert ("sphere", "lens1") in names


def test_the_example_in_the_docs_is_what_the_command_prints(monkeypatch, capsys):
    page = (REPO / "docs" / "explain.md").read_text()
    block = page.split("$ python -m raytracer.explain ", 1)[1].split("```", 1)[0]
    command, shown = block.split("\n", 1)
    monkeypatch.chdir(DATA)
    assert main(command.split()) == 0
    assert capsys.readouterr().out == shown


def test_the_json_file_may_not_be_the_scene(tmp_path, capsys):
    scene = tmp_path / "room.scd"
    scene.write_text((DATA / "berkeley.scd").read_text())
    assert main([str(scene), "--pixel", "1,1", "--size", "4x4", "--json", str(scene)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"raytracer.explain: the --json file '{scene}' is the scene file '{scene}':"
        " refusing to write over an input\n"
    )
    assert scene.read_text() == (DATA / "berkeley.scd").read_text()


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0
    assert "--pixel X,Y" in capsys.readouterr().out


def test_text_names_what_blocks_a_light():
    world = flatten(load_scene(DATA / "room.scd"))
    size = (64, 48)
    text = format_tree(explain(world, (30, 28), size=size, spp=1, light_samples=4))
    assert "light bulb1 (point, " in text and "in shadow, blocked by wedge1" in text
    glass = format_tree(explain(world, (30, 30), size=size, spp=1, light_samples=4))
    assert "through lens1, 0.8 passes" in glass


def test_an_area_light_shaded_in_several_blocks(monkeypatch):
    """Blocks of (sample, hit) pairs: each hit's entry comes from the block it is in."""
    from raytracer.lights import area as area_lights

    world = flatten(load_scene(DATA / "room.scd"))
    options = {"size": (20, 15), "spp": 16, "light_samples": 4}
    image = render(world, **options).astype(np.float32)  # in blocks of 8192 hits
    monkeypatch.setattr(area_lights, "PAIR_BLOCK", 12)  # 3 hits a block with 4 samples
    for tree in explain_pixels(world, [(10, 13), (6, 8), (15, 10)], **options):
        x, y = tree.pixel
        assert np.array_equal(np.float32(tree.color), image[y, x]), (x, y)
        _check_sums(tree)
        lit = [n for n in tree.samples if n.hit is not None and n.lights[-1].diffuse.any()]
        assert len(lit) > 3  # the hits of several blocks were shaded

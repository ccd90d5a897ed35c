"""The supported range and the resource limits: raytracer.core.limits (issue 18 items 1, 2 and 7).

Inside the range every construct renders with no floating-point warning (the
suite turns warnings into errors, and the renders run under
``np.errstate(all="raise")`` on top); outside it, the scene is refused at load
with a located error. The sweep is the one issue 18 describes, cut to the
magnitudes at the edges of the range.
"""

from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.core import limits
from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten

BASE = """(Material m (color 1 .5 .2) (ma .2) (ml .7) (ms .4) (mr .3) {mat})
(Sphere s (radius {radius}) (material m))
{extra}
(Light a (type 0) (color .2 .2 .2))
(Light p (type 2) {light})
(Light d (type 1) (color .5 .5 .5))
(Camera c (n 1) {camera})
(G g (I c1 c {camx}) (I a1 a) (I d1 d) (I p1 p (T 0 {ly} 0)) (I s1 {target} {placement}) {more})
(Render g)
"""


def scene_text(**kw) -> str:
    fields = dict(
        mat="(msp 30)",
        radius="1",
        extra="",
        light="(color 1 1 1)",
        camera="",
        camx="",
        ly="5",
        target="s",
        placement="(T 0 0 -5)",
        more="",
    )
    fields.update(kw)
    return BASE.format(**fields)


def construct(name: str, v: str, folder: Path) -> str:
    """A scene that puts the magnitude ``v`` into one construct."""
    mesh = '(Include t "tri.obj" (material m))'
    table = {
        "radius": dict(radius=v, placement=f"(T 0 0 -{v}) (T 0 0 -5)"),
        "uniform scale": dict(placement=f"(S {v} {v} {v}) (T 0 0 -5)"),
        "ellipsoid": dict(placement=f"(S {v} {v} {v}) (S 1 2 1) (T 0 0 -5)"),
        "translation": dict(placement=f"(T 0 0 -{v})"),
        "Xform": dict(placement=f"(Xform {v} 0 0 0 0 {v} 0 0 0 0 {v} -5 0 0 0 1)"),
        "whole scene": dict(
            camx=f"(S {v} {v} {v})", placement=f"(T 0 0 -5) (S {v} {v} {v})", ly=f"{{5*{v}}}"
        ),
        "viewport": dict(camera=f"(l -{v}) (r {v}) (b -{v}) (t {v})"),
        "light far": dict(ly=v),
        "light colour": dict(light=f"(color {v} {v} {v})"),
        "falloff": dict(light=f"(color 1 1 1) (falloff {v})"),
        "deaddistance": dict(light=f"(color 1 1 1) (deaddistance {v})"),
        "msp": dict(mat=f"(msp {v})"),
        "area light": dict(
            extra=f"(Light ar (type 3) (color 1 1 1) (size {v}))", more="(I ar1 ar (T 0 3 -5))"
        ),
        "directional scale": dict(more=f"(I d2 d (S {v} {v} {v}))"),
        "many spheres": dict(
            more=" ".join(f"(I x{i} s (T {i} 0 -9))" for i in range(40)),
            placement=f"(T {v} 0 -5)",
        ),
        "mesh": dict(extra=mesh, target="t", placement=""),
    }
    (folder / "tri.obj").write_text(
        f"v -{v} -{v} -5\nv {v} -{v} -5\nv 0 {v} -5\nv 0 0 -{v}\nf 1 2 3\nf 1 2 4\n"
    )
    return scene_text(**table[name])


CONSTRUCTS = [
    "radius",
    "uniform scale",
    "ellipsoid",
    "translation",
    "Xform",
    "whole scene",
    "viewport",
    "light far",
    "light colour",
    "falloff",
    "deaddistance",
    "msp",
    "area light",
    "directional scale",
    "many spheres",
    "mesh",
]


@pytest.mark.parametrize("v", ["1e-45", "1e-20", "1e20", "1e45"])
@pytest.mark.parametrize("name", CONSTRUCTS)
def test_inside_the_range_nothing_warns_or_fails(tmp_path, name, v):
    path = tmp_path / "s.scd"
    path.write_text(construct(name, v, tmp_path))
    try:
        if name == "light colour" and float(v) > 1:
            # Issue 25: a light far brighter than 1 with no falloff clips whatever it
            # lights, and the reader says so (a warning, not a refusal).
            with pytest.warns(SceneWarning, match="far above 1"):
                world = flatten(load_scene(path))
        else:
            world = flatten(load_scene(path))
    except SceneError as error:
        # Only the camera and spheres have a smallest size: they may be refused,
        # never with a traceback and always at a location in the file.
        assert "smaller than the supported" in str(error), error
        assert error.where is not None and error.where.file == str(path)
        return
    with np.errstate(all="raise", under="ignore"):
        image = raytracer.render(world, size=(12, 12), spp=1)
    assert np.isfinite(image).all()


@pytest.mark.parametrize("v", ["1e60", "1e150", "1e300", "1e308"])
@pytest.mark.parametrize("name", CONSTRUCTS)
def test_outside_the_range_the_load_says_where(tmp_path, name, v):
    path = tmp_path / "s.scd"
    path.write_text(construct(name, v, tmp_path))
    with pytest.raises(SceneError) as info:
        flatten(load_scene(path))
    error = info.value
    assert error.where is not None, error
    assert error.where.file in (str(path), str(tmp_path / "tri.obj"))
    assert "outside the supported range" in error.message or "beyond" in error.message


def test_a_scene_scaled_to_the_edges_of_the_range_renders_the_same(tmp_path):
    images = []
    for k in ("1e-45", "1", "1e45"):
        text = construct("whole scene", k, tmp_path)
        with np.errstate(all="raise", under="ignore"):
            images.append(raytracer.render(parse_scene(text), size=(16, 16), spp=1))
    assert (images[1] > 0).any()
    np.testing.assert_allclose(images[0], images[1], atol=1e-9)
    np.testing.assert_allclose(images[2], images[1], atol=1e-9)


def test_check_magnitude():
    at = Location("s.scd", 1, 2)
    limits.check_magnitude(limits.MAX_MAGNITUDE, at)
    limits.check_magnitude(-limits.MAX_MAGNITUDE, at)
    for bad in (1.0000001e50, -1e51, float("inf"), float("nan")):
        with pytest.raises(SceneError) as info:
            limits.check_magnitude(bad, at)
        assert info.value.where == at


def test_the_image_size_is_checked_against_the_memory():
    limits.check_image_size((4000, 4000), memory=2**40)
    with pytest.raises(ValueError, match="a 4000x4000 image needs 366 MiB for its pixels alone"):
        limits.check_image_size((4000, 4000), memory=2**29)


def test_usable_cores_is_at_least_one():
    assert 1 <= limits.usable_cores()


def test_human_bytes():
    assert limits.human_bytes(1023) == "1023 bytes"
    assert limits.human_bytes(4 * 2**20) == "4 MiB"
    assert limits.human_bytes(1.5 * 2**30) == "1.5 GiB"

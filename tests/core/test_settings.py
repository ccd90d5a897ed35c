"""raytracer.core.settings: every render option checked once, in one type."""

import dataclasses

import numpy as np
import pytest

import raytracer
from raytracer.core.settings import OPTIONS, RenderSettings
from raytracer.scene import parse_scene
from tests.helpers import MIRRORS


@pytest.mark.parametrize(
    "options, message",
    [
        ({"spp": 5}, "perfect square"),
        ({"spp": 0}, "perfect square"),
        ({"size": (0, 5)}, "at least 1x1"),
        ({"size": (5, -1)}, "at least 1x1"),
        ({"depth": -1}, "negative"),
        ({"dtype": np.int32}, "float32 or float64"),
        ({"workers": 0}, "workers"),
        ({"memory": 0}, "memory"),
    ],
)
def test_bad_settings_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        RenderSettings(**options)
    with pytest.raises(ValueError, match=message):
        raytracer.render(parse_scene(MIRRORS), **options)


def test_settings_defaults_and_derived_values():
    s = RenderSettings()
    assert (s.width, s.height, s.samples_per_edge, s.spp, s.depth) == (512, 512, 2, 4, 3)
    assert s.dtype == np.float64 and not s.jitter and s.seed == 0
    t = s.replace(size=(7, 3), spp=9)
    assert (t.width, t.height, t.samples_per_edge) == (7, 3, 3)
    assert s.size == (512, 512)  # replace made a new value


def test_an_unknown_render_option_names_the_options():
    with pytest.raises(TypeError, match=r"unknown render option.*samples.*the options are"):
        raytracer.render(parse_scene(MIRRORS), samples=2)


def test_render_takes_settings_and_options_on_top():
    scene = parse_scene(MIRRORS)
    settings = RenderSettings(size=(6, 5), spp=1, depth=1)
    a = raytracer.render(scene, settings)
    b = raytracer.render(scene, settings.replace(depth=0))
    c = raytracer.render(scene, settings, depth=0)
    assert a.shape == (5, 6, 3) and np.array_equal(b, c) and not np.array_equal(a, b)


def test_derived_values_are_not_options():
    assert {"width", "height", "samples_per_edge"}.isdisjoint(OPTIONS)
    with pytest.raises(TypeError, match="unknown render option"):
        RenderSettings.of(width=5)


def test_settings_normalise_their_values():
    s = RenderSettings(size=[3.0, 2], spp=4.0, dtype="float32", memory=1.5e6)
    assert s.size == (3, 2) and s.spp == 4 and s.dtype == np.float32 and s.memory == 1500000


def test_the_json_of_the_settings_has_every_option():
    import json

    settings = RenderSettings(size=(8, 6), spp=9, light_samples=4, jitter=True, tint_glass=True)
    out = settings.to_json()
    assert set(out) == {f.name for f in dataclasses.fields(RenderSettings) if f.init}
    assert out["size"] == [8, 6] and out["dtype"] == "float64" and out["light_samples"] == 4
    assert json.loads(json.dumps(out)) == out


def test_scene_options_are_one_value_for_reading_and_flattening(tmp_path):
    from raytracer import SceneOptions, flatten, load_scene

    scene_file = tmp_path / "s.scd"
    scene_file.write_text(
        "(Material m (color {t} 0 0) (ml 1)) (Sphere s (material m)) (Camera c)"
        " (G g (I c1 c) (I s1 s (T 0 0 -3))) (Render g)"
    )
    options = SceneOptions(time=0.5, max_primitives=2)  # the sphere and the camera
    assert load_scene(scene_file, options).definitions["m"].color[0] == 0.5
    assert flatten(load_scene(scene_file, options), options).primitive_count == 1
    with pytest.raises(raytracer.SceneError, match="expands to"):
        flatten(load_scene(scene_file), SceneOptions(max_primitives=1))
    with pytest.raises(ValueError, match="dialect must be one of"):
        SceneOptions(dialect="pixar")

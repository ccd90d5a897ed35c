"""Spot lights, the Berkeley dialect's type 2 (SPEC.md section 10, issue 16 item 3).

A spot light is a point light at M(origin) aimed along M(0, 0, -1) (normalised) whose colour
at p is ``I cos(theta)^x / (dist + deaddistance)^falloff`` where ``cos theta > 0`` and 0
elsewhere, ``x`` its ``(angularfalloff x)`` (default 0; a malformed value such as a lone
``.`` warns and reads as 0), theta the angle between the axis and the direction from the
light to p. It shades and shadows as a point light does.

The checks: the cone factor of :func:`raytracer.lights.spot.sample` against values by hand; the
parser; renders against the scalar reference tracer (:mod:`reference_tracer`, which
re-derives the spot light from the contract) on the issues' bar; ``x = 0`` is a point
light over the half-space in front; a spot light pointing away lights nothing and costs no
shadow ray; ``--stats`` counts its shadow rays; the course's yoshispot.scd (skipped
without ``../shared``).
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import raytracer
from raytracer.cli.main import main
from raytracer.core.errors import SceneError, SceneWarning
from raytracer.core.settings import RenderSettings
from raytracer.integrator.plan import make_plan
from raytracer.jobs.render import render_full
from raytracer.lights import point as point_light
from raytracer.lights import spot as spot_light
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten
from tests.helpers import check_against_reference, sample_pixels
from tests.reference_tracer import render_reference

DOWN = np.array([0.0, 0.0, -1.0])


def points_at(angles_deg, distance=2.0):
    """``(3, N)`` points ``distance`` from the origin, ``angle`` degrees off -z, in x-z."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return distance * np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)])


# --------------------------------------------------------------------------------------
# The cone factor, by hand


@pytest.mark.parametrize("x", [0.0, 0.5, 1.0, 2.0, 25.0, 300.0])
def test_cone_factor_is_cos_theta_to_the_x_in_front(x):
    angles = [0.0, 10.0, 30.0, 45.0, 60.0, 89.0]
    sample = spot_light.sample(np.zeros(3), DOWN, np.ones(3), 0.0, 0.0, x, points_at(angles))
    expected = np.cos(np.radians(angles)) ** x
    np.testing.assert_allclose(sample.intensity[0], expected, rtol=1e-13, atol=1e-300)
    # The direction to the light is a point light's where any light arrives (cos^x may
    # underflow to 0: 89 degrees at x = 300), zero elsewhere.
    lit = expected > 0
    np.testing.assert_allclose(
        sample.to_light[:, lit], -points_at(angles)[:, lit] / 2.0, atol=1e-15
    )
    assert np.all(sample.to_light[:, ~lit] == 0)


@pytest.mark.parametrize("x", [0.0, 1.0, 25.0])
def test_nothing_reaches_points_beside_or_behind_the_light(x):
    angles = [90.0, 100.0, 135.0, 180.0]
    sample = spot_light.sample(np.zeros(3), DOWN, np.ones(3), 0.0, 0.0, x, points_at(angles))
    # Exactly beside it (90 degrees) rounds to either side of 0: never above a tiny cos^x.
    assert np.all(sample.intensity[:, 1:] == 0) and np.all(sample.to_light[:, 1:] == 0)
    assert np.all(sample.intensity[:, 0] <= 1e-16**x if x else True)


def test_x_zero_lights_the_whole_half_space_in_front_as_a_point_light():
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(3, 500)) * 3
    color, axis = np.array([0.3, 0.6, 0.9]), np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
    spot = spot_light.sample(np.ones(3), axis, color, 1.5, 0.2, 0.0, pts)
    point = point_light.sample(np.ones(3), color, 1.5, 0.2, pts)
    front = axis @ (pts - 1.0) > 0
    assert 100 < front.sum() < 400
    np.testing.assert_array_equal(spot.intensity[:, front], point.intensity[:, front])
    np.testing.assert_array_equal(spot.to_light[:, front], point.to_light[:, front])
    assert np.all(spot.intensity[:, ~front] == 0) and np.all(spot.to_light[:, ~front] == 0)
    np.testing.assert_array_equal(spot.distance, point.distance)
    np.testing.assert_array_equal(spot.margin, point.margin)


def test_falloff_and_cone_multiply():
    # 60 degrees off the axis at distance 3: cos = 1/2; I = 8 (1/2)^3 / (3 + 1)^2 = 1/16.
    p = points_at([60.0], distance=3.0)
    sample = spot_light.sample(np.zeros(3), DOWN, np.full(3, 8.0), 2.0, 1.0, 3.0, p)
    np.testing.assert_allclose(sample.intensity[:, 0], 1 / 16, rtol=1e-14)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_huge_exponent_never_brightens_the_axis(dtype):
    # On the axis cos theta is 1 but may round above it; clamped, cos^x stays <= 1.
    rng = np.random.default_rng(1)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    pts = (axis[:, None] * rng.uniform(0.5, 50, 200)).astype(dtype)
    sample = spot_light.sample(np.zeros(3), axis, np.ones(3), 0.0, 0.0, 1e9, pts)
    assert sample.intensity.dtype == dtype
    assert np.all(np.isfinite(sample.intensity)) and np.all(sample.intensity <= 1)


def test_a_point_at_the_light_gets_nothing_and_no_nan():
    sample = spot_light.sample(np.zeros(3), DOWN, np.ones(3), 2.0, 0.0, 3.0, np.zeros((3, 1)))
    assert np.all(sample.to_light == 0) and np.all(sample.intensity == 0)


# --------------------------------------------------------------------------------------
# The parser and the world

BERKELEY_MAT = "(Material m (color 1 1 1) (ka .1) (kd .7))\n"
TAIL = "\n(G g)\n(Render g)\n"


def read(text):
    """Parse; return the scene and its warnings (kept, not raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = parse_scene(text, path="t.scd")
    return scene, [str(w.message) for w in caught]


def test_angularfalloff_is_read_with_a_default_of_zero():
    scene, given = read(
        BERKELEY_MAT + "(Light a (type 2) (angularfalloff 25))\n(Light b (type 2))" + TAIL
    )
    assert given == []
    a, b = scene.definitions["a"], scene.definitions["b"]
    assert a.kind == b.kind == "spot"
    assert (a.param("angularfalloff"), b.param("angularfalloff")) == (25.0, 0.0)


@pytest.mark.parametrize("value", [".", "-", "25x", "e"])
def test_a_malformed_angularfalloff_warns_where_it_is_and_reads_as_zero(value):
    scene, given = read(BERKELEY_MAT + f"(Light a (type 2) (angularfalloff {value}))" + TAIL)
    assert given == [
        f"t.scd:2:35: malformed value {value!r} in (angularfalloff x): expected a number; read as 0"
    ]
    assert scene.definitions["a"].param("angularfalloff") == 0.0


def test_a_negative_angularfalloff_is_an_error():
    with pytest.raises(SceneError, match="angularfalloff must not be negative") as info:
        parse_scene(BERKELEY_MAT + "(Light a (type 2) (angularfalloff -1))" + TAIL, path="t.scd")
    assert str(info.value.where) == "t.scd:2:35"


def test_angularfalloff_on_another_kind_of_light_warns_that_it_does_nothing():
    # A Stanford file: type 2 is a point light.
    scene, given = read("(Material m (ml 1))\n(Light a (type 2) (angularfalloff 4))" + TAIL)
    assert scene.definitions["a"].kind == "point"
    assert given == [
        "t.scd:2:19: (angularfalloff ...) shapes only spot lights (the Berkeley dialect's"
        " type 2); light 'a' is read as point, so it has no effect (see --dialect)"
    ]


def test_a_spot_light_whose_transform_has_no_direction_is_an_error():
    text = (
        BERKELEY_MAT + "(Camera c)\n(Light a (type 2))\n(G g (I c1 c) (I x a (S 1 1 0)))"
        "\n(Render g)"
    )
    with pytest.raises(SceneError, match="spot light instance 'x' has no direction"):
        flatten(parse_scene(text, path="t.scd"))


# --------------------------------------------------------------------------------------
# Renders against the reference tracer

SIZE = (20, 20)

# A 53-degree view down -z onto a floor and a back wall (radius-50 spheres), two balls and
# a glass one; Berkeley keywords, so that type 2 is a spot light (0 directional, 3 ambient).
ROOM = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 3) (color .1 .1 .12))
(Material red (color .9 .2 .15) (ka .2) (kd .7) (ks .3) (ksp 20))
(Material green (color .2 .8 .3) (ka .2) (kd .6) (ks .4) (ksp 60) (ksm .5))
(Material stone (color .8 .75 .6) (ka .3) (kd .6) (ks .1) (ksp 5))
(Material glass (color 1 1 1) (ka 0) (kd 0) (ks .4) (ksp 80) (kt .8) (ktn 1.5))
(Sphere ball (material red)) (Sphere other (material green))
(Sphere wall (material stone)) (Sphere clear (material glass))
(G room (I f wall (S 50 50 50) (T 0 -51 -5)) (I w wall (S 50 50 50) (T 0 0 -60))
  (I r ball (S .6 .6 .6) (T -.5 -.4 -5)) (I gr other (S .35 .35 .35) (T .8 -.65 -4.2)))
"""

SPOTS = {
    # A narrow spot straight down onto the red ball: a pool of light and its shadow.
    "narrow_down": (
        "(Light s (type 2) (color 3 3 2.8) (falloff 1) (deaddistance .5) (angularfalloff 25))",
        "(I l s (R -90 1 0 0) (T -.4 1.8 -5))",
    ),
    # Tilted towards the balls from the right, a wide cone, falloff 2.
    "tilted_wide": (
        "(Light s (type 2) (color 4 4 4) (falloff 2) (deaddistance .2) (angularfalloff 2))",
        "(I l s (R -60 1 0 0) (R -30 0 1 0) (T 1.5 1.2 -3.3))",
    ),
    # x = 0: the half-space below a light aimed down, with an edge across the back wall.
    "half_space": (
        "(Light s (type 2) (color 1.5 1.5 1.5) (falloff 1) (angularfalloff 0))",
        "(I l s (R -80 1 0 0) (T 0 .8 -4.5))",
    ),
    # A non-uniform scale on the light's instance: only the axis direction counts.
    "scaled_instance": (
        "(Light s (type 2) (color 2 2 2) (falloff 1) (angularfalloff 6))",
        "(I l s (S 3 1 .2) (R -70 1 0 0) (T -1 1.5 -3.8))",
    ),
    # Through glass: transparent shadows carry the cone factor too.
    "through_glass": (
        "(Light s (type 2) (color 3 3 3) (falloff 1) (angularfalloff 8))",
        "(I b clear (S .4 .4 .4) (T .1 0 -4.4)) (I l s (R -75 1 0 0) (T .2 1.6 -4.2))",
    ),
}


def spot_scene(name, extra=""):
    light, instance = SPOTS[name]
    text = ROOM + light + extra + f"(G g (I c cam) (I a amb) (I o room) {instance})(Render g)"
    scene = parse_scene(text, path=f"{name}.scd")
    assert scene.dialect == "berkeley"
    return scene


@pytest.mark.parametrize("name", list(SPOTS))
def test_spot_lights_match_the_reference(name):
    scene = spot_scene(name)
    reference = render_reference(scene, size=SIZE, spp=4, depth=3)
    image = raytracer.render(scene, size=SIZE, spp=4, depth=3)
    check_against_reference(image, reference, SIZE)
    # The spot light, not the ambient light, makes the picture.
    ambient = raytracer.render(
        parse_scene(ROOM + "(G g (I c cam) (I a amb) (I o room))(Render g)"),
        size=SIZE,
        spp=4,
        depth=3,
    )
    assert (image - ambient).max() > 0.1


def test_x_zero_renders_as_a_point_light_where_everything_is_in_front():
    # Aimed straight down from above the top of the view (y = 5 on the back wall): every
    # surface the camera sees is below the light (no bounces, depth 0).
    light = "(Light s (type 2) (color 2 2 2) (falloff 1) (deaddistance .3) (angularfalloff 0))"
    point = light.replace("(type 2)", "(type 1)").replace(" (angularfalloff 0)", "")
    group = "(G g (I c cam) (I a amb) (I o room) (I l s (R -90 1 0 0) (T 0 6 -4.5)))"
    spot_image = render_full(
        parse_scene(ROOM + light + group + "(Render g)"), size=(16, 16), depth=0
    )
    point_image = render_full(
        parse_scene(ROOM + point + group + "(Render g)"), size=(16, 16), depth=0
    )
    np.testing.assert_array_equal(spot_image.image, point_image.image)
    assert spot_image.stats.shadow_by_light["spot"] == point_image.stats.shadow_by_light["point"]


def test_a_spot_light_pointing_away_lights_nothing_and_traces_no_shadow_ray():
    # Aimed back at the camera (+z) from z = -1.5: every surface the camera sees lies beyond
    # z = -2, behind the light (depth 0: no bounce to see the floor under the camera).
    away = "(Light s (type 2) (color 5 5 5) (angularfalloff 0))"
    group = "(G g (I c cam) (I a amb) (I o room) (I l s (R 180 0 1 0) (T 0 .5 -1.5)))"
    scene = parse_scene(ROOM + away + group + "(Render g)")
    result = render_full(scene, size=(16, 16), depth=0)
    dark = render_full(
        parse_scene(ROOM + "(G g (I c cam) (I a amb) (I o room))(Render g)"),
        size=(16, 16),
        depth=0,
    )
    assert result.plan.of_kind("spot") == (0,)
    np.testing.assert_array_equal(result.image, dark.image)
    assert result.stats.shadow_by_light["spot"] == 0


def test_a_scene_without_spot_lights_has_no_spot_pass():
    world = flatten(parse_scene(ROOM + "(G g (I c cam) (I a amb) (I o room))(Render g)"))
    plan = make_plan(world, RenderSettings())
    assert plan.of_kind("spot") == () and not any("spot" in e for e in plan.effects)
    assert "spot" not in str(plan)
    assert world.lights.of_kind("spot") is None


def test_black_spot_lights_are_dropped_and_exhaustive_plans_keep_them():
    text = ROOM + "(Light s (type 2))(G g (I c cam) (I o room) (I l s))(Render g)"
    world = flatten(parse_scene(text))
    assert make_plan(world, RenderSettings()).of_kind("spot") == ()
    assert make_plan(world, RenderSettings(exhaustive=True)).of_kind("spot") == (0,)


def test_exhaustive_and_float32_renders_agree():
    scene = spot_scene("narrow_down")
    image = raytracer.render(scene, size=(12, 12), spp=1)
    exhaustive = raytracer.render(scene, size=(12, 12), spp=1, exhaustive=True)
    np.testing.assert_array_equal(exhaustive, image)
    single = raytracer.render(scene, size=(12, 12), spp=1, dtype=np.float32)
    assert np.mean(np.abs(single - image).max(axis=-1) <= 2 / 255) > 0.97


def test_stats_count_spot_shadow_rays(capsys, tmp_path):
    path = tmp_path / "spot.scd"
    light, instance = SPOTS["narrow_down"]
    path.write_text(ROOM + light + f"(G g (I c cam) (I a amb) (I o room) {instance})(Render g)")
    stats = tmp_path / "stats.json"
    code = main([str(path), str(tmp_path / "o.png"), "--size", "8x8", "--spp", "1",
                 "--depth", "0", "--workers", "1", "--stats", str(stats)])  # fmt: skip
    _, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(stats.read_text())
    by_light = report["shadow_rays_by_light"]
    assert by_light["spot"] > 0 and by_light["point"] == by_light["directional"] == 0
    assert report["rays"]["shadow"] == by_light["spot"]
    assert {"spot_lights", "spot_shadows"} <= set(report["effects"])
    assert "1 spot light(s)" in report["plan"]
    # The pool of light covers part of the view: some hits are outside the cone.
    assert by_light["spot"] < 8 * 8


# --------------------------------------------------------------------------------------
# A student's file


YOSHI = "therichardnguyen+-CS184-AS6/yoshispot.scd"


def test_yoshispot_matches_the_reference_on_sampled_pixels(shared_dir):
    path = shared_dir / "cs148" / "students" / YOSHI
    if not path.is_file():
        pytest.skip(f"{YOSHI} is not available")
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)  # no warning: the spot light is read
        scene = load_scene(path)
    spot = scene.definitions["sunlt"]
    assert spot.kind == "spot" and spot.param("angularfalloff") == 25.0
    size = (32, 32)
    pixels = sample_pixels(size, 40)
    reference = render_reference(scene, size=size, spp=1, depth=1, pixels=pixels)
    image = raytracer.render(scene, size=size, spp=1, depth=1)
    check_against_reference(image, reference, size, pixels)

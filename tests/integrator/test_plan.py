"""The effects plan (issue 4): run only the passes a scene calls for, never changing the image.

Every test checks both the plan itself and what a render then does (ray counts).
"""

import numpy as np
import pytest

from raytracer.core.settings import RenderSettings
from raytracer.integrator.plan import make_plan
from raytracer.jobs.render import render_full
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten

# A camera at the origin looking down -z (n = 1), a sphere filling the middle of the view.
CAMERA = "(Camera cam (l -1) (r 1) (b -1) (t 1) (n 1))"


def scene(material, lights="", instances="", extra=""):
    """One sphere of ``material`` at (0, 0, -5) (radius 2), the given lights and instances."""
    return parse_scene(
        f"(Material m (color .8 .6 .4) {material}) (Sphere s (radius 2) (material m))"
        f"{CAMERA} {lights} {extra}"
        f"(G g (I c1 cam) (I s1 s (T 0 0 -5)) {instances}) (Render g)",
        path="t.scd",
    )


AMB = "(Light amb (type 0) (color .5 .5 .5))"
SUN = "(Light sun (type 1) (color 1 1 1))"  # travels along -z: lights the visible side
LAMP = "(Light lamp (type 2) (color 1 1 1) (falloff 2) (deaddistance 1))"
ALL_LIGHTS = AMB + SUN + LAMP
ALL_INSTANCES = "(I a1 amb) (I d1 sun) (I p1 lamp (T 0 4 0))"


def plan_of(s, spp=4, depth=3, **kwargs):
    return make_plan(flatten(s), RenderSettings(spp=spp, depth=depth, **kwargs))


def rays(s, size=(12, 12), spp=4, depth=3, **kwargs):
    result = render_full(s, size=size, spp=spp, depth=depth, **kwargs)
    return result, result.stats.rays


def test_a_scene_without_mirrors_traces_no_bounce_rays():
    s = scene("(ma .2) (ml .5) (ms .5) (msp 10) (mr 0)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s)
    assert plan.depth == 0 and "bounce" not in plan.effects
    result, counts = rays(s)
    assert counts["bounce"] == 0 and counts["shadow"] > 0
    assert result.image.max() > 0.1


def test_mr_defaults_to_ms_so_a_specular_material_is_a_mirror():
    s = scene("(ma .2) (ml .5) (ms .5) (msp 10)", ALL_LIGHTS, ALL_INSTANCES)
    assert plan_of(s).depth == 3


def test_depth_zero_traces_no_bounce_rays():
    s = scene("(ma .2) (ml .5) (ms .5) (msp 10) (mr .5)", ALL_LIGHTS, ALL_INSTANCES)
    assert plan_of(s, depth=3).depth == 3
    plan = plan_of(s, depth=0)
    assert plan.depth == 0 and "bounce" not in plan.effects
    _, counts = rays(s, depth=0)
    assert counts["bounce"] == 0
    _, counts = rays(s, depth=1)
    assert counts["bounce"] > 0  # the same scene bounces when allowed to


def test_an_unused_mirror_material_does_not_turn_bounces_on():
    s = scene("(ma .2) (ml .5) (mr 0)", ALL_LIGHTS, ALL_INSTANCES, "(Material shiny (mr 1))")
    assert plan_of(s).depth == 0


def test_no_specular_pass_without_ms():
    s = scene("(ma .2) (ml .5) (ms 0) (mr 0)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s)
    assert plan.diffuse and not plan.specular
    s = scene("(ma .2) (ml 0) (ms .4) (mr 0)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s)
    assert plan.specular and not plan.diffuse


def test_an_ambient_only_scene_traces_no_shadow_rays():
    # Lights are there, but the material has only an ambient term: nothing to shadow.
    s = scene("(ma .7) (mr 0)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s, spp=1)
    assert plan.effects == ["camera", "ambient"]
    assert plan.of_kind("directional") == () and plan.of_kind("point") == ()
    result, counts = rays(s, spp=1)
    assert counts["shadow"] == 0 and counts["bounce"] == 0
    assert result.image.max() > 0.1


def test_a_light_below_every_visible_horizon_traces_no_shadow_rays():
    # A sun travelling along +z lights only the far side of the sphere, which no camera
    # ray reaches: its pass runs, but every hit has n.l <= 0 and gets no shadow ray.
    s = scene("(ma .2) (ml .5) (mr 0)", SUN, "(I d1 sun (R 180 0 1 0))")
    assert plan_of(s).of_kind("directional") == (0,)
    _, counts = rays(s)
    assert counts["shadow"] == 0


def test_black_lights_are_dropped():
    black = "(Light dark (type 1) (color 0 0 0)) (Light dim (type 2) (color 0 0 0))"
    s = scene(
        "(ma .2) (ml .5) (mr 0)",
        SUN + LAMP + black,
        "(I x dark) (I d1 sun) (I y dim) (I p1 lamp (T 0 4 0))",
    )
    plan = plan_of(s)
    assert plan.of_kind("directional") == (1,) and plan.of_kind("point") == (1,)
    s = scene("(ma .2) (ml .5) (mr 0)", black, "(I x dark) (I y dim)")
    plan = plan_of(s)
    assert plan.of_kind("directional") == () and plan.of_kind("point") == () and not plan.diffuse
    _, counts = rays(s)
    assert counts["shadow"] == 0


def test_black_point_lights_get_no_pass():
    flat_lamp = "(Light lamp (type 2) (color 1 1 1) (falloff 0))"
    dark_far = "(Light far (type 2) (color 0 0 0) (falloff 2))"
    s = scene("(ml .5) (mr 0)", flat_lamp + dark_far, "(I p1 lamp (T 0 4 0)) (I p2 far)")
    assert plan_of(s).of_kind("point") == (0,)


def test_every_field_of_the_plan_is_a_branch_the_integrator_takes():
    # No label-only fields: each one is read by raytracer.integrator.loop.
    from dataclasses import fields
    from pathlib import Path

    import raytracer.integrator.loop

    source = Path(raytracer.integrator.loop.__file__).read_text()
    for f in fields(make_plan(flatten(scene("(ma .7)", AMB, "(I a1 amb)")), RenderSettings())):
        assert f"plan.{f.name}" in source, f.name


def test_effects_names_of_a_scene_with_everything(course_scene):
    plan = make_plan(flatten(load_scene(course_scene("scene1.scd"))), RenderSettings(depth=3))
    assert plan.effects == [
        "camera",
        "ambient",
        "diffuse",
        "specular",
        "directional_lights",
        "directional_shadows",
        "point_lights",
        "point_shadows",
        "bounce",
    ]
    assert plan.depth == 3 and str(plan).startswith("passes: camera, ambient")


def test_camera_rays_are_pixels_times_spp():
    s = scene("(ma .7) (mr 0)", AMB, "(I a1 amb)")
    for size, spp in [((12, 12), 1), ((7, 5), 4), ((3, 11), 9)]:
        _, counts = rays(s, size=size, spp=spp)
        assert counts["camera"] == size[0] * size[1] * spp


def test_exhaustive_runs_every_pass_and_changes_nothing():
    s = scene("(ma .2) (ml .5) (mr 0)", ALL_LIGHTS, ALL_INSTANCES)
    planned = plan_of(s)
    forced = plan_of(s, exhaustive=True)
    assert not planned.specular and planned.depth == 0
    assert forced.specular and forced.depth == 3 and forced.exhaustive
    assert set(planned.effects) < set(forced.effects)
    a, counts_a = rays(s, spp=4)
    b, counts_b = rays(s, spp=4, exhaustive=True)
    assert np.array_equal(a.image, b.image)
    assert b.plan == forced and counts_a["camera"] == counts_b["camera"]


@pytest.mark.parametrize(
    "material",
    [
        "(ma .7) (mr 0)",
        "(ma .2) (ml .5) (ms .3) (msp 8) (mr 0)",
        "(ma .2) (ml .5) (ms .3) (msp 8) (mr .4)",
        "(ml .5) (mr 0)",
    ],
)
def test_the_plan_never_changes_the_image(material):
    dark = "(Light dark (type 1) (color 0 0 0))"
    s = scene(material, ALL_LIGHTS + dark, ALL_INSTANCES + " (I dk dark)")
    a = render_full(s, size=(10, 10), spp=4, depth=2).image
    b = render_full(s, size=(10, 10), spp=4, depth=2, exhaustive=True).image
    assert np.array_equal(a, b)
    assert a.max() > 0


def test_glass_turns_on_transmission_and_transparent_shadows():
    s = scene("(ma .2) (ml .5) (mr 0) (mt .5) (mtn 1.5)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s)
    assert plan.transmission and plan.transparent_shadows and plan.depth == 3
    assert {"transmission", "transparent_shadows", "bounce"} <= set(plan.effects)
    _, counts = rays(s)
    assert counts["refraction"] > 0 and counts["bounce"] == 0
    # No bounces allowed: no transmission pass, but shadows still see through glass.
    plan = plan_of(s, depth=0)
    assert not plan.transmission and plan.transparent_shadows and plan.depth == 0
    # As the course's reference renders: glass is opaque.
    plan = plan_of(s, transmission=False)
    assert not plan.transmission and not plan.transparent_shadows and plan.depth == 0


def test_opaque_scenes_keep_the_any_hit_shadow_query():
    s = scene("(ma .2) (ml .5) (ms .5) (mr .5)", ALL_LIGHTS, ALL_INSTANCES)
    plan = plan_of(s)
    assert not plan.transmission and not plan.transparent_shadows
    _, counts = rays(s)
    assert counts["refraction"] == 0

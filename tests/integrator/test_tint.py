"""Tinted glass (SPEC.md section 7, ``--tint-glass``): the renderer against the reference.

With the option the transmitted term is ``mt * C * colour(transmitted ray)`` per channel
and a shadow ray passes ``mt * C`` at every surface it crosses, C the material's colour
(its texture's where it has one). The bar is the refraction tests' (tests/test_refraction.py):
the linear colour within 2e-3 on 98% of the pixels against tests/reference_tracer.py.
Exact checks: a white glass renders as without the option, a black glass as an opaque one.
"""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import raytracer
from raytracer.cli.main import build_parser, main, settings_of
from raytracer.core.settings import RenderSettings
from raytracer.integrator.loop import TERMS
from raytracer.integrator.plan import make_plan
from raytracer.scene import parse_scene
from raytracer.world.model import flatten
from tests.helpers import COMMON, INLINE, INLINE_SIZE, compare

# Coloured glass: a green liquid, a red bulb, a grey ball, and a textured one.
TINTED = """
(Material liquid (color .2 .9 .3) (ma 0) (ml .05) (ms .4) (msp 40) (msm 0) (mr .05)
  (mt .9) (mtn 1.33))
(Material bulb (color 1 .25 .2) (ma .05) (ml .1) (ms .3) (msp 30) (mr 0) (mt .8) (mtn 1))
(Material grey (color .5 .5 .5) (ma 0) (ml 0) (ms .5) (msp 60) (mr 0) (mt .95) (mtn 1.5))
(Sphere liquid_ball (material liquid))
(Sphere bulb_ball (material bulb))
(Sphere grey_ball (material grey))
"""

SCENES = {
    # Each glass in front of the room and casting its coloured shadow on the floor.
    "coloured_balls": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 liquid_ball (S .7 .7 .7) (T -.6 -.3 -4)) (I g2 bulb_ball (S .5 .5 .5) (T .7 .2 -4.5)))
""",
    # A red bulb seen through the green liquid: the tints multiply.
    "tint_through_tint": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 liquid_ball (T -.2 0 -3.5)) (I g2 bulb_ball (S .5 .5 .5) (T .6 .2 -6)))
""",
    # Grey glass totally reflecting inside a flattened ellipsoid.
    "grey_ellipsoid": """
(G g (I c cam) (I li lights) (I o room)
  (I e grey_ball (S 1.6 .5 .9) (R 35 0 0 1) (R 20 1 0 0) (T 0 0 -4.5)))
""",
}


def scene_of(name: str, extra: str = ""):
    return parse_scene(COMMON + TINTED + extra + SCENES[name] + "(Render g)")


@pytest.mark.parametrize("name", list(SCENES))
def test_tinted_scenes_match_the_reference(name):
    compare(scene_of(name), INLINE_SIZE, tint_glass=True)


@pytest.mark.parametrize("depth", [0, 1])
def test_tinted_shadows_alone_match_the_reference(depth):
    # Depth 0: no transmitted rays, only the coloured shadows; depth 1 stops inside.
    compare(scene_of("coloured_balls"), (16, 16), depth=depth, tint_glass=True)


def test_tinted_shadows_of_an_area_light_match_the_reference():
    # An area light's (sample, hit) pairs carry per-channel shares, penumbra decided or traced.
    panel = "(Light panel (type 3) (color 2 2 2) (falloff 1) (deaddistance .3) (size 1.2))"
    text = (
        COMMON
        + TINTED
        + panel
        + SCENES["coloured_balls"].replace("(I li lights)", "(I li lights) (I p panel (T .3 2 -4))")
    )
    compare(parse_scene(text + "(Render g)"), (16, 16), light_samples=4, tint_glass=True)


def test_textured_glass_tints_by_its_texture_colour(tmp_path: Path):
    # A two-colour texture on a glass ball: C is the texel where the ray crosses.
    image = np.zeros((2, 4, 3), np.uint8)
    image[:, :2] = (255, 60, 30)
    image[:, 2:] = (40, 200, 255)
    iio.imwrite(tmp_path / "stripes.png", image)
    extra = '(Material stained (texture "stripes.png") (ma 0) (ml .05) (ms .3) (msp 30) (mt .9))\n'
    extra += "(Sphere stained_ball (material stained))\n"
    text = COMMON + TINTED + extra + SCENES["coloured_balls"].replace("liquid_ball", "stained_ball")
    scene = parse_scene(text + "(Render g)", path=tmp_path / "stained.scd")
    compare(scene, INLINE_SIZE, tint_glass=True)


def recoloured(name: str, colour: str):
    """The glass-balls scene of the refraction tests with its glass and water recoloured."""
    text = COMMON.replace("(color .9 .95 1) (ma 0)", f"(color {colour}) (ma 0)")
    text = text.replace("(color .8 .9 1) (ma .02)", f"(color {colour}) (ma .02)")
    return parse_scene(text + INLINE[name] + "(Render g)")


@pytest.mark.parametrize("name", ["glass_balls", "glass_through_glass"])
def test_white_glass_renders_as_untinted(name):
    scene = recoloured(name, "1 1 1")
    plain = raytracer.render(scene, size=(16, 16), spp=1)
    tinted = raytracer.render(scene, size=(16, 16), spp=1, tint_glass=True)
    np.testing.assert_array_equal(tinted, plain)
    assert plain.max() > 0.05


def test_black_glass_blocks_transmission_and_shadow_light():
    # Tinted black glass renders exactly as the same glass made opaque (mt 0).
    scene = recoloured("glass_balls", "0 0 0")
    opaque = parse_scene(
        COMMON.replace("(color .9 .95 1)", "(color 0 0 0)")
        .replace("(color .8 .9 1)", "(color 0 0 0)")
        .replace("(mt .85)", "(mt 0)")
        .replace("(mt .7)", "(mt 0)")
        + INLINE["glass_balls"]
        + "(Render g)"
    )
    tinted = raytracer.render(scene, size=(16, 16), spp=1, tint_glass=True)
    np.testing.assert_allclose(tinted, raytracer.render(opaque, size=(16, 16), spp=1), atol=1e-12)
    untinted = raytracer.render(scene, size=(16, 16), spp=1)
    assert np.abs(untinted - tinted).max() > 0.05  # untinted, the black glass lets light through


def test_the_plan_tints_only_when_asked_and_something_is_transparent():
    world = flatten(scene_of("coloured_balls"))
    assert not make_plan(world, RenderSettings()).tint
    assert make_plan(world, RenderSettings(tint_glass=True)).tint
    assert not make_plan(world, RenderSettings(tint_glass=True, transmission=False)).tint
    opaque = flatten(parse_scene(COMMON + "(G g (I c cam) (I li lights) (I o room)) (Render g)"))
    assert not make_plan(opaque, RenderSettings(tint_glass=True)).tint
    assert str(make_plan(world, RenderSettings(tint_glass=True))).endswith(", tinted glass)")
    assert "tinted" not in str(make_plan(world, RenderSettings()))


def test_the_command_line_option_reaches_the_settings_and_the_stats(tmp_path: Path):
    args = build_parser().parse_args(["s.scd", "o.png", "--tint-glass"])
    assert settings_of(args).tint_glass
    assert not settings_of(build_parser().parse_args(["s.scd", "o.png"])).tint_glass
    path = tmp_path / "tinted.scd"
    path.write_text(COMMON + TINTED + SCENES["coloured_balls"] + "(Render g)")
    stats = tmp_path / "stats.json"
    out = tmp_path / "t.npy"
    argv = [str(path), str(out), "--size", "12x12", "--spp", "1", "--quiet", "--stats", str(stats)]
    assert main([*argv, "--tint-glass"]) == 0
    assert json.loads(stats.read_text())["settings"]["tint_glass"] is True
    expected = raytracer.render(scene_of("coloured_balls"), size=(12, 12), spp=1, tint_glass=True)
    np.testing.assert_array_equal(np.load(out), expected.astype(np.float32))


def test_the_study_renders_every_setting_and_its_reference_tinted(tmp_path: Path):
    from raytracer.study import run_study_full
    from raytracer.study.cli import build_parser as study_parser
    from raytracer.study.report import summarize
    from raytracer.study.run import measure
    from raytracer.study.sweep import Setting

    assert study_parser().parse_args(["s.scd", "--tint-glass"]).tint_glass
    scene = scene_of("coloured_balls")
    world = flatten(scene)
    tinted = measure(world, Setting(spp=1, depth=2, tint_glass=True), size=(8, 8))
    expected = raytracer.render(scene, size=(8, 8), spp=1, depth=2, tint_glass=True)
    np.testing.assert_array_equal(tinted.image, expected)
    plain = measure(world, Setting(spp=1, depth=2), size=(8, 8))
    assert np.abs(plain.image - tinted.image).max() > 0.05

    study = run_study_full(world, quick=True, size=(6, 6), reference={"spp": 1}, tint_glass=True)
    assert study.tint_glass and study.reference.tint_glass
    assert "with tinted glass" in summarize(study)
    # Against the baseline's tinted image given as the reference, the baseline row is exact.
    baseline = raytracer.render(scene, size=(6, 6), tint_glass=True)
    for tint_glass, exact in ((True, True), (False, False)):
        rows = run_study_full(
            world, quick=True, size=(6, 6), reference=baseline, tint_glass=tint_glass
        ).rows
        row = next(r for r in rows if r["knob"] == "spp" and r["spp"] == 4)
        assert (row["max_abs"] == 0.0) == exact


def test_tinted_terms_add_up_and_the_exhaustive_plan_changes_nothing():
    scene = scene_of("coloured_balls")
    settings = dict(size=(12, 12), spp=1, tint_glass=True)
    beauty = raytracer.render(scene, **settings)
    terms = raytracer.render_terms(scene, **settings)
    np.testing.assert_allclose(sum(terms[name] for name in TERMS), beauty, rtol=0, atol=1e-12)
    assert terms["refraction"].max() > 0.01
    exhaustive = raytracer.render(scene, exhaustive=True, **settings)
    np.testing.assert_allclose(exhaustive, beauty, rtol=0, atol=1e-12)


def test_tinted_float32_stays_within_2_of_255_of_float64():
    scene = scene_of("tint_through_tint")
    f64 = raytracer.render(scene, size=(16, 16), spp=1, tint_glass=True)
    f32 = raytracer.render(scene, size=(16, 16), spp=1, tint_glass=True, dtype=np.float32)
    assert np.mean(np.abs(f32 - f64).max(axis=-1) > 2 / 255) <= 0.005

"""Area lights and soft shadows: ``raytracer.render`` against the reference tracer.

SPEC.md section 8 (issue 14): a light of type 3 is a square of side ``s`` in its local x-z
plane, placed by its instance's matrix, sampled at the N cell centres of a sqrt(N) x
sqrt(N) grid (``light_samples``, default 16); each sample is a point light of colour/N
with its own shadow ray. ``(size s)``, ``(side s)`` and ``(offset h)`` (s = 2h) set the
side, 0.3 by default. The oracle is the scalar :mod:`reference_tracer`; the bar is the
issue's: at ``spp 4, depth 3, light_samples 16`` and small sizes, the linear colour within
2e-3 on at least 98% of the compared pixels, and no NaN anywhere in the image.

Each test checks first that the parser read the side (the model's ``Light.size``) and gave
no warning: the reference takes the side from the parsed scene, so a side misread would
otherwise be misread by both tracers alike.

The scenes: the course's area_0.15 (skipped without ``../shared``), on sampled pixels (the
reference costs ~80 ms a pixel there: 16 shadow rays at each of up to four hits of a
ray among its mirror walls), and scenes written here, on every pixel: a tilted, scaled
panel by ``size``, a lamp by ``offset`` and one by ``side``, a soft shadow through glass.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import raytracer
from raytracer.scene import load_scene, parse_scene
from tests.helpers import check_against_reference, sample_pixels
from tests.reference_tracer import render_reference

SIZE = (48, 48)  # the course scene (the size), on sampled pixels
INLINE_SIZE = (20, 20)  # the inline scenes, every pixel


def read(text=None, path=None):
    """Parse a scene; return it and the warnings the parser gave (kept, not raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path) if path is not None else parse_scene(text)
    return scene, [str(w.message) for w in caught]


def check_parsed(scene, given, sides):
    """The parser gave no warning, and each light ``name`` has the side ``sides[name]``."""
    assert not given, f"the scene gave warnings: {given}"
    for name, side in sides.items():
        light = scene.definitions[name]
        assert light.param("size") == pytest.approx(side), f"the side of {name}"


def compare(scene, size, sides, given=(), *, pixels=None, spp=4, depth=3, light_samples=16):
    """Render with both tracers and check the issue's bar; return the per-pixel differences.

    ``sides`` and ``given`` go to :func:`check_parsed`; ``pixels`` (a list of ``(x, y)``)
    limits the comparison, and the reference's work, to those pixels; the renderer's whole
    image is checked for NaN.
    """
    options = {"spp": spp, "depth": depth, "light_samples": light_samples}
    reference = render_reference(scene, size=size, pixels=pixels, **options)
    assert reference.max() > 0.05, "the scene must show something"
    check_parsed(scene, given, sides)
    image = raytracer.render(scene, size=size, **options)
    return check_against_reference(image, reference, size, pixels)


def test_course_area_light_matches_the_reference(course_scene):
    # No size in the file: the default side, 0.3 (the student's offset 0.15). So small a
    # light, 45 units from the back wall, leaves thin penumbrae: with 16 samples or with its
    # centre alone, the reference differs by over 2e-3 on under 1% of the pixels; the
    # scenes below tell them apart.
    scene, given = read(path=course_scene("area_0.15.scd"))
    compare(scene, SIZE, {"are": 0.3}, given, pixels=sample_pixels(SIZE, 40))


# --------------------------------------------------------------------------------------
# Scenes written here: a 53-degree view down -z from the origin onto a floor and a back wall
# (radius-50 spheres) with balls that cast soft shadows on them, lit by area lights.

COMMON = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .15 .15 .2))
(Material red (color .9 .2 .15) (ma .2) (ml .7) (ms .3) (msp 20) (mr 0))
(Material green (color .2 .8 .3) (ma .2) (ml .6) (ms .4) (msp 60) (msm .5) (mr 0))
(Material stone (color .8 .75 .6) (ma .3) (ml .6) (ms .1) (msp 5) (mr 0))
(Material glass (color 1 1 1) (ma 0) (ml 0) (ms .4) (msp 80) (mr 0) (mt .8) (mtn 1.5))
(Sphere red_ball (material red))
(Sphere green_ball (material green))
(Sphere stone_ball (material stone))
(Sphere glass_ball (material glass))
(G room (I f stone_ball (S 50 50 50) (T 0 -51 -5)) (I w stone_ball (S 50 50 50) (T 0 0 -60))
  (I r red_ball (S .6 .6 .6) (T -.5 -.4 -5)) (I gr green_ball (S .35 .35 .35) (T .8 -.65 -4.2)))
"""

# name: (light definitions, the rendered group, {light: the side it must be read as})
INLINE = {
    # A large panel by (size s), scaled to a 1.6 x 0.8 oblong, tilted towards the balls.
    "tilted_panel": (
        "(Light panel (type 3) (color 2.5 2.4 2.2) (falloff 1) (deaddistance .3) (size 1.6))",
        "(G g (I c cam) (I a amb) (I o room) (I l panel (S 1 1 .5) (R 25 1 0 0) (R -15 0 0 1)"
        " (T .6 1.6 -3.5)))",
        {"panel": 1.6},
    ),
    # A student's lattice spacing (offset h): the square of side 2h; falloff 2.
    "offset_lamp": (
        "(Light lattice (type 3) (color 6 6 6) (falloff 2) (deaddistance .5) (offset .45))",
        "(G g (I c cam) (I a amb) (I o room) (I l lattice (R 30 0 1 0) (T -.8 1.8 -3.5)))",
        {"lattice": 0.9},
    ),
    # (side s), beside a small directional fill light; a square turned on its edge.
    "side_lamp": (
        "(Light lamp (type 3) (color 1.5 1.5 1.5) (falloff 1) (side 1.2))"
        "(Light fill (type 1) (color .2 .2 .25))",
        "(G g (I c cam) (I a amb) (I o room) (I d fill (R -60 1 0 0))"
        " (I l lamp (R 70 0 0 1) (T 1.6 .4 -3.5)))",
        {"lamp": 1.2},
    ),
    # A glass ball between a panel and the floor: a soft shadow that lets mt^2 through.
    "glass_soft_shadow": (
        "(Light panel (type 3) (color 2.5 2.5 2.5) (falloff 1) (size 1))",
        "(G g (I c cam) (I a amb) (I o room) (I b glass_ball (S .45 .45 .45) (T .2 -.1 -3.8))"
        " (I l panel (T .4 1.6 -3.6)))",
        {"panel": 1.0},
    ),
}


def inline(name):
    lights, group, sides = INLINE[name]
    scene, given = read(COMMON + lights + group + "(Render g)")
    return scene, given, sides


@pytest.mark.parametrize("name", list(INLINE))
def test_inline_area_lights_match_the_reference(name):
    scene, given, sides = inline(name)
    compare(scene, INLINE_SIZE, sides, given)


@pytest.mark.parametrize("samples", [1, 4, 9, 64])
def test_every_number_of_light_samples_matches_the_reference(samples):
    # 9: a grid whose cell centres are not binary fractions; 1: the centre alone.
    scene, given, sides = inline("tilted_panel")
    compare(scene, (10, 10), sides, given, light_samples=samples)


def test_a_single_sample_is_the_point_light_at_the_centre():
    # SPEC.md section 8: N = 1 is exactly a point light at the light's position.
    scene, given, sides = inline("tilted_panel")
    point, _ = read(
        COMMON
        + INLINE["tilted_panel"][0].replace("(type 3)", "(type 2)").replace(" (size 1.6)", "")
        + INLINE["tilted_panel"][1]
        + "(Render g)"
    )
    check_parsed(scene, given, sides)
    expected = raytracer.render(point, size=(12, 12), spp=4)
    image = raytracer.render(scene, size=(12, 12), spp=4, light_samples=1)
    np.testing.assert_allclose(image, expected, rtol=0, atol=1e-12)


def test_offset_side_and_size_are_one_side():
    # (offset h) is the side 2h; (side s) is (size s).
    lights, group, _ = INLINE["offset_lamp"]
    renders = []
    for key in ("(offset .45)", "(side .9)", "(size .9)"):
        scene, given = read(COMMON + lights.replace("(offset .45)", key) + group + "(Render g)")
        check_parsed(scene, given, {"lattice": 0.9})
        renders.append(raytracer.render(scene, size=(8, 8), spp=1, light_samples=4))
    np.testing.assert_array_equal(renders[0], renders[1])
    np.testing.assert_array_equal(renders[0], renders[2])

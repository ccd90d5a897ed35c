"""End to end: ``raytracer.render`` against the scalar reference tracer and against numbers.

The oracle is ``tests/reference_tracer.py``, an independent scalar reading of SPEC.md. It
spawns secondary rays from ``p + 1e-7 max(1, |p|) n`` (a plain relative epsilon), while the
renderer leaves by the hit point's error bound; a bounce ray's origin therefore differs by
~1e-7 |p| between the two, which moves what it sees by about as much. So:

* without bounces (depth 0) the two agree to 1e-9 on every pixel;
* with bounces, to 1e-6 on every pixel (observed: at most ~5e-7 on the course scenes).

Both bars are far stricter than the issue's "2e-3 on 98% of pixels".
"""

import inspect
import math
import warnings
from contextlib import nullcontext

import numpy as np
import pytest

import raytracer
from raytracer.core.errors import SceneWarning
from raytracer.core.settings import OPTIONS, RenderSettings
from raytracer.integrator.camera import Tile, camera_rays
from raytracer.integrator.loop import TERMS
from raytracer.jobs.render import (
    BYTES_PER_RAY,
    MAX_TILE_RAYS,
    MIN_TILE_RAYS,
    render_full,
    render_terms,
    tile_grid,
)
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten
from tests.helpers import CAMERA, MIRRORS
from tests.reference_tracer import render_reference

DEPTH0_TOLERANCE = 1e-9
BOUNCE_TOLERANCE = 1e-6

# A 53-degree view down -z from the origin.
# Three lit spheres before a wall: every light kind (two ambient lights add up), falloff
# 0, 1 and 2, a highlight of msp 0 (flat over the lit side), msm between 0 and 1, shadows.
LIGHTS = (
    """
(Material red (color .9 .3 .2) (ma .2) (ml .6) (ms .4) (msp 12) (msm .3) (mr 0))
(Material blue (color .2 .4 .9) (ma .1) (ml .7) (ms .5) (msp 0) (msm 1) (mr 0))
(Material green (color .3 .8 .3) (ma .3) (ml .5) (ms .2) (msp 100) (mr 0))
(Sphere big (radius 2) (material red))
(Sphere small (radius .7) (material blue))
(Sphere ball (material green))
(Sphere wall (radius 50) (material green))
(Light amb (type 0) (color .3 .3 .4))
(Light amb2 (type 0) (color .1 0 0))
(Light sun (type 1) (color .7 .7 .6))
(Light lamp2 (type 2) (color 3 2 2) (falloff 2) (deaddistance .5))
(Light lamp1 (type 2) (color .8 .9 1) (falloff 1) (deaddistance .2))
(Light lamp0 (type 2) (color .2 .2 .3))
"""
    + CAMERA
    + """
(G g (I c1 cam) (I a1 amb) (I a2 amb2)
  (I d1 sun (R -30 1 0 0) (R 20 0 1 0))
  (I p2 lamp2 (T 3 3 -2)) (I p1 lamp1 (T -3 1 -4)) (I p0 lamp0 (T 0 -3 -3))
  (I s1 big (T 0 0 -8)) (I s2 small (T 1.2 .8 -5)) (I s3 ball (T -1.8 -1 -7))
  (I w wall (T 0 0 -62)))
(Render g)
"""
)


# Ellipsoids by S, R and Xform, some of them mirrors.
ELLIPSOIDS = (
    """
(Material red (color .9 .3 .2) (ma .2) (ml .6) (ms .4) (msp 12) (msm .3) (mr 0))
(Material shiny (color .3 .5 .9) (ma .1) (ml .4) (ms .4) (msp 30) (mr .5))
(Material back (color .3 .7 .6) (ma .3) (ml .6) (mr 0))
(Sphere ball (material red))
(Sphere sb (material shiny))
(Sphere wall (radius 50) (material back))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .6 .6 .6))
(Light lamp (type 2) (color 2 2 2) (falloff 1) (deaddistance 1))
"""
    + CAMERA
    + """
(G g (I c1 cam) (I a1 amb) (I d1 sun (R -40 1 0 0) (R 10 0 1 0)) (I p1 lamp (T 2 4 -2))
  (I e1 ball (S 2 .5 1) (R 30 0 0 1) (T -1.5 1 -7))
  (I e2 sb (Xform 1 .3 0 1.2  0 .8 .2 -1  .1 0 1.2 -6  0 0 0 1))
  (I e3 ball (S .6 1.4 .6) (R 40 1 1 0) (T 1.6 1.4 -6))
  (I e4 sb (S 3 .4 3) (T -.5 -2.6 -8))
  (I w1 wall (T 0 0 -62)) (I w2 wall (T 0 0 56)))
(Render g)
"""
)

# Nested groups (spheres, and lights inside a transformed group) and a moved, turned camera.
NESTED = (
    """
(Material red (color .9 .3 .2) (ma .2) (ml .6) (ms .4) (msp 12) (msm .3) (mr 0))
(Material shiny (color .3 .5 .9) (ma .1) (ml .4) (ms .4) (msp 30) (mr .4))
(Material back (color .3 .7 .6) (ma .3) (ml .6) (mr 0))
(Sphere ball (material red))
(Sphere sb (radius .8) (material shiny))
(Sphere wall (radius 50) (material back))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .6 .6 .6))
(Light lamp (type 2) (color 2 2 2) (falloff 1) (deaddistance 1))
"""
    + CAMERA
    + """
(G pair (I a ball (T -1.1 0 0)) (I b sb (S .5 .5 .5) (T 1 0 0)))
(G quad (I q1 pair (T 0 1.2 0)) (I q2 pair (R 90 0 0 1) (T 0 -1.2 0)))
(G rig (I l1 lamp (T 0 0 3)) (I d1 sun (R 20 1 0 0)))
(G g (I c1 cam (R 15 0 1 0) (T 1 .5 2)) (I a1 amb) (I q quad (R 20 0 1 0) (T 0 0 -6))
  (I r rig (T 1 1 0)) (I w1 wall (T 0 0 -62)))
(Render g)
"""
)

INLINE = {"lights": LIGHTS, "mirrors": MIRRORS, "ellipsoids": ELLIPSOIDS, "nested": NESTED}

# Course scenes the reference can render (spheres only, well conditioned).
COURSE_COMPARED = [
    "scene1.scd",
    "scene2.scd",
    "berkeley/threespheres.scd",
    "berkeley/ellipsoids.scd",
]

# Warnings the course scenes are known to give (pytest makes any other warning an error).
COURSE_WARNINGS = {
    "scene3.scd": "instance 'dir1' of undefined 'dir'",
    "scene4.scd": "instance 'dir1' of undefined 'dir'",
    "scene5.scd": "instance 'dir1' of undefined 'dir'",
}


def compare(scene, size, spp, depth):
    """Render with both tracers; return the per-pixel max abs difference and the image."""
    image = raytracer.render(scene, size=size, spp=spp, depth=depth)
    reference = render_reference(scene, size=size, spp=spp, depth=depth)
    assert image.shape == reference.shape == (size[1], size[0], 3)
    assert np.all(np.isfinite(image))
    assert reference.max() > 0.05, "the scene must show something"
    return np.abs(image - reference).max(axis=2), image


def assert_agrees(diff, depth):
    tolerance = DEPTH0_TOLERANCE if depth == 0 else BOUNCE_TOLERANCE
    worst = np.unravel_index(np.argmax(diff), diff.shape)
    assert diff.max() <= tolerance, (
        f"{(diff > tolerance).sum()} of {diff.size} pixels differ by more than {tolerance}; "
        f"worst {diff.max():.3g} at row, column {worst}"
    )


# --------------------------------------------------------------------------------------
# Against the reference tracer


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("name", COURSE_COMPARED)
def test_course_scenes_match_the_reference(course_scene, name, spp):
    scene = load_scene(course_scene(name))
    diff, _ = compare(scene, (24, 24), spp, depth=3)
    assert_agrees(diff, depth=3)


@pytest.mark.parametrize("name", COURSE_COMPARED)
def test_course_scenes_match_the_reference_to_rounding_without_bounces(course_scene, name):
    scene = load_scene(course_scene(name))
    diff, _ = compare(scene, (20, 20), 4, depth=0)
    assert_agrees(diff, depth=0)


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("name", ["lights", "ellipsoids", "nested"])
def test_inline_scenes_match_the_reference(name, spp):
    scene = parse_scene(INLINE[name])
    for depth in (0, 3):
        diff, _ = compare(scene, (20, 20), spp, depth)
        assert_agrees(diff, depth)


@pytest.mark.parametrize("depth", [0, 1, 2, 3])
def test_mirrors_match_the_reference_at_every_depth(depth):
    diff, _ = compare(parse_scene(MIRRORS), (20, 20), 4, depth)
    assert_agrees(diff, depth)


def test_a_non_square_odd_image_matches_the_reference():
    diff, _ = compare(parse_scene(NESTED), (17, 11), 1, depth=2)
    assert_agrees(diff, depth=2)


# --------------------------------------------------------------------------------------
# Pixels known by hand: a camera at the origin looking down -z; with an odd image size and
# one sample per pixel, the centre ray travels exactly along -z and meets a sphere at
# (0, 0, -5) of radius 1 on its pole (0, 0, -4), where the normal is +z.

HEAD_ON = "(Camera cam (l -1) (r 1) (b -1) (t 1) (n 1))"
COLOR = (0.2, 0.5, 0.8)


def one_sphere(material, lights="", instances="", extra=""):
    c = " ".join(str(v) for v in COLOR)
    return parse_scene(
        f"(Material m (color {c}) {material}) (Sphere s (material m)) {HEAD_ON} {lights}"
        f"{extra} (G g (I c1 cam) (I s1 s (T 0 0 -5)) {instances}) (Render g)"
    )


def centre(scene, size=(5, 5), spp=1, depth=3):
    image = raytracer.render(scene, size=size, spp=spp, depth=depth)
    return image[size[1] // 2, size[0] // 2]


def test_the_centre_of_an_ambient_only_sphere_is_ma_c_a_exactly():
    scene = one_sphere("(ma .7) (mr 0)", "(Light a (type 0) (color .5 .6 .7))", "(I a1 a)")
    image = raytracer.render(scene, size=(5, 5), spp=1)
    expected = [0.7 * c * a for c, a in zip(COLOR, (0.5, 0.6, 0.7), strict=True)]
    assert image[2, 2].tolist() == expected
    assert image[0, 0].tolist() == [0.0, 0.0, 0.0]  # a miss is black


def test_a_scene_with_no_primitives_renders_black():
    scene = parse_scene(
        """(Light a (type 0) (color .5 .5 .5)) (Light p (type 2) (color 1 1 1))
        (Camera c) (G g (I c1 c) (I a1 a) (I p1 p (T 0 1 0))) (Render g)"""
    )
    image = raytracer.render(scene, size=(4, 3), spp=4)
    assert image.shape == (3, 4, 3) and not image.any()


def test_ambient_lights_add_up():
    lights = "(Light a (type 0) (color .5 .6 .7)) (Light b (type 0) (color .1 .1 .1))"
    got = centre(one_sphere("(ma .7) (mr 0)", lights, "(I a1 a) (I b1 b) (I b2 b)"))
    assert got == pytest.approx(0.7 * np.array(COLOR) * [0.7, 0.8, 0.9], rel=1e-15)


def test_a_head_on_directional_light_gives_lambert_and_the_highlight_peak():
    # l = +z = n, r = n, u = -z: n.l = 1 and -r.u = 1.
    material = "(ma .1) (ml .6) (ms .3) (msp 40) (msm .25) (mr 0)"
    lights = "(Light a (type 0) (color .5 .5 .5)) (Light sun (type 1) (color .9 .8 .7))"
    got = centre(one_sphere(material, lights, "(I a1 a) (I d1 sun)"))
    c, i = np.array(COLOR), np.array([0.9, 0.8, 0.7])
    s = 0.25 * c + 0.75
    assert got == pytest.approx(0.1 * c * 0.5 + 0.6 * c * i + 0.3 * s * i, rel=1e-12)


@pytest.mark.parametrize("falloff, dead", [(0, 0.1), (1, 0.5), (2, 1.0), (1.5, 0.0)])
def test_a_point_light_at_the_eye_falls_off_with_distance(falloff, dead):
    # The pole is 4 from the light: I = colour / (4 + deaddistance)^falloff.
    material = "(ml .6) (ms .3) (msp 40) (msm 0) (mr 0)"
    light = f"(Light p (type 2) (color 2 3 4) (falloff {falloff}) (deaddistance {dead}))"
    got = centre(one_sphere(material, light, "(I p1 p)"))
    i = np.array([2.0, 3.0, 4.0]) / (4 + dead) ** falloff
    assert got == pytest.approx(0.6 * np.array(COLOR) * i + 0.3 * i, rel=1e-12)


def test_a_shadowed_point_keeps_only_the_ambient_term():
    # The light comes from l = (1, 0, 1)/sqrt(2) (n.l = 1/sqrt(2) at the pole, and
    # r = (-1, 0, 1)/sqrt(2), so -r.u = 1/sqrt(2) too); a small sphere on that line, at
    # (0, 0, -4) + 3 sqrt(2) l = (3, 0, -1), hides it.
    material = "(ma .3) (ml .6) (ms .3) (msp 5) (mr 0)"
    lights = "(Light a (type 0) (color 1 1 1)) (Light sun (type 1) (color 1 1 1))"
    sun = "(I d1 sun (R 45 0 1 0))"  # travels along R_y(45) (0, 0, -1) = -(1, 0, 1)/sqrt(2)
    lit = centre(one_sphere(material, lights, "(I a1 a) " + sun))
    c = np.array(COLOR)
    h = 2**-0.5
    assert lit == pytest.approx(0.3 * c + 0.6 * c * h + 0.3 * h**5, rel=1e-12)
    blocker = "(Sphere b (radius .3) (material m))"
    shadowed = centre(one_sphere(material, lights, f"(I a1 a) {sun} (I b1 b (T 3 0 -1))", blocker))
    assert shadowed.tolist() == (0.3 * c * 1.0).tolist()


def test_a_mirror_adds_mr_times_what_it_reflects():
    # The centre ray bounces straight back along +z, past the eye, onto an ambient-only
    # sphere behind the camera at (0, 0, 10).
    lights = "(Light a (type 0) (color .5 .5 .5))"
    behind = "(Material w (color 1 .5 .25) (ma .8) (mr 0)) (Sphere back (radius 2) (material w))"
    scene = one_sphere("(ma .2) (mr .5)", lights, "(I a1 a) (I b1 back (T 0 0 10))", behind)
    own = 0.2 * np.array(COLOR) * 0.5
    seen = 0.8 * np.array([1, 0.5, 0.25]) * 0.5
    assert centre(scene, depth=0) == pytest.approx(own, rel=1e-15)
    assert centre(scene, depth=1) == pytest.approx(own + 0.5 * seen, rel=1e-12)


def test_row_zero_is_the_top_of_the_image():
    scene = parse_scene(
        "(Material m (color 1 1 1) (ma 1)) (Sphere s (material m)) (Light a (type 0) (color 1 1 1))"
        f"{HEAD_ON} (G g (I c1 cam) (I a1 a) (I s1 s (T -2 2 -5))) (Render g)"
    )
    image = raytracer.render(scene, size=(8, 8), spp=1)
    lit = image[..., 0] > 0
    assert lit[:4, :4].any() and not lit[4:].any() and not lit[:, 4:].any()


def test_the_image_is_linear_colour_not_clipped():
    scene = one_sphere("(ma 1) (mr 0)", "(Light a (type 0) (color 5 5 5))", "(I a1 a)")
    image = raytracer.render(scene, size=(5, 5), spp=1)
    assert image.dtype == np.float64 and image.shape == (5, 5, 3)
    assert image[2, 2].tolist() == pytest.approx([1.0, 2.5, 4.0], rel=1e-15)


# --------------------------------------------------------------------------------------
# Symmetry, monotonicity, depth

SYMMETRIC = (
    "(Material m (color .7 .5 .3) (ma .2) (ml .6) (ms .4) (msp 20) (mr .3))"
    "(Sphere s (material m)) (Sphere w (radius 30) (material m))"
    "(Light a (type 0) (color .3 .3 .3)) (Light p (type 2) (color {p}) (falloff 1))"
    "(Light d (type 1) (color .5 .5 .5))" + CAMERA + "(G g (I c1 cam) (I a1 a)"
    " (I p1 p (T 0 3 -2)) (I d1 d (R -30 1 0 0)) (I s1 s (T -1.2 0 -6)) (I s2 s (T 1.2 0 -6))"
    " (I s3 s (S .5 .5 .5) (T 0 -1 -4)) (I w1 w (T 0 0 -40))) (Render g)"
)


def test_a_scene_symmetric_about_x_0_gives_a_mirror_symmetric_image():
    image = raytracer.render(parse_scene(SYMMETRIC.format(p="1 1 1")), size=(24, 16), spp=4)
    assert image.max() > 0.3
    np.testing.assert_allclose(image, image[:, ::-1], rtol=0, atol=1e-12)


def test_a_brighter_light_darkens_no_pixel():
    dim = raytracer.render(parse_scene(SYMMETRIC.format(p="1 1 1")), size=(16, 16), spp=4)
    bright = raytracer.render(parse_scene(SYMMETRIC.format(p="1.5 1 2")), size=(16, 16), spp=4)
    assert np.all(bright >= dim)
    assert np.all(bright[..., 1] == dim[..., 1])  # the green channel did not change
    assert (bright[..., 0] > dim[..., 0]).mean() > 0.3


def mirror_pixels(scene, size, spp):
    """Pixels at least one of whose camera rays hits a material with mr > 0."""
    world = flatten(scene)
    k = math.isqrt(spp)
    tile = Tile(0, 0, *size)
    origin, direction, sample = camera_rays(world.camera, tile, size, k)
    hits = raytracer.cast_rays(world, origin.ravel(), direction)
    mirror = (hits.material >= 0) & (world.materials.mr[hits.material] > 0)
    row, column = np.divmod(sample, size[0] * k)
    out = np.zeros((size[1], size[0]), dtype=bool)
    out[row[mirror] // k, column[mirror] // k] = True
    return out


def test_depth_n_and_n_plus_1_differ_only_where_mirrors_are():
    scene, size, spp = parse_scene(MIRRORS), (24, 24), 4
    images = [raytracer.render(scene, size=size, spp=spp, depth=d) for d in range(5)]
    mirrors = mirror_pixels(scene, size, spp)
    assert 0 < mirrors.mean() < 0.9
    for depth in range(4):
        changed = np.any(images[depth + 1] != images[depth], axis=2)
        assert changed.any(), f"depth {depth} -> {depth + 1} changed nothing"
        assert not np.any(changed & ~mirrors), f"depth {depth} -> {depth + 1}"


def test_reflection_term_is_zero_without_bounces():
    terms = render_terms(parse_scene(MIRRORS), size=(12, 12), spp=1, depth=0)
    assert np.all(terms["reflection"] == 0)
    terms = render_terms(parse_scene(MIRRORS), size=(12, 12), spp=1, depth=1)
    assert terms["reflection"].max() > 0.01


@pytest.mark.parametrize("name", ["lights", "mirrors", "ellipsoids"])
def test_render_terms_sum_to_the_beauty_image(name):
    scene = parse_scene(INLINE[name])
    terms = render_terms(scene, size=(16, 16), spp=4, depth=3)
    assert set(TERMS) == {"ambient", "diffuse", "specular", "reflection", "refraction"}
    assert set(terms) == {*TERMS, "beauty"}
    total = sum(terms[name] for name in TERMS)
    np.testing.assert_allclose(total, terms["beauty"], rtol=0, atol=1e-12)
    # The same image render() returns, up to the order of the additions.
    np.testing.assert_allclose(
        terms["beauty"], raytracer.render(scene, size=(16, 16), spp=4, depth=3), rtol=0, atol=1e-12
    )
    for t in TERMS[:3]:
        assert terms[t].max() > 0, t


GLASS_BALL = """
(Material glass (color 1 1 1) (ma .1) (ml .1) (ms .4) (msp 30) (mr .2) (mt .7) (mtn 1.5))
(Material wall (color .8 .5 .2) (ma .3) (ml .7))
(Sphere s (material glass))
(Sphere s2 (material wall))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1))
(Camera c (l -.4) (r .4) (b -.4) (t .4) (n 1))
(G g (I c1 c (T 0 0 5)) (I a1 amb) (I p1 lamp (T 2 3 4)) (I s1 s)
     (I w1 s2 (S 20 20 1) (T 0 0 -4)))
(Render g)
"""


def glass_scene():
    return parse_scene(GLASS_BALL)


def test_render_terms_split_reflection_and_refraction_and_still_sum_to_the_beauty():
    scene = glass_scene()
    terms = render_terms(scene, size=(16, 16), spp=4, depth=3)
    total = sum(terms[name] for name in TERMS)
    np.testing.assert_allclose(total, terms["beauty"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        terms["beauty"], raytracer.render(scene, size=(16, 16), spp=4, depth=3), rtol=0, atol=1e-12
    )
    assert terms["refraction"].max() > 0.05 and terms["reflection"].max() > 0.01
    # Outside the ball (the corners see only the wall) there is neither.
    for name in ("reflection", "refraction"):
        assert np.all(terms[name][0, 0] == 0) and np.all(terms[name][-1, -1] == 0), name


def test_without_transmission_glass_renders_as_the_course_reference_did():
    scene = glass_scene()
    opaque = render_full(scene, size=(16, 16), spp=1, depth=3, transmission=False)
    glass = render_full(scene, size=(16, 16), spp=1, depth=3)
    assert opaque.stats.rays["refraction"] == 0 and glass.stats.rays["refraction"] > 0
    assert "transmission" not in opaque.plan.effects and "transmission" in glass.plan.effects
    # The opaque render is the same scene with mt set to 0 (opaque shadows too).
    text = GLASS_BALL.replace("(mt .7)", "(mt 0)")
    reference = raytracer.render(parse_scene(text), size=(16, 16), spp=1, depth=3)
    np.testing.assert_array_equal(opaque.image, reference)
    assert not np.array_equal(opaque.image, glass.image)


def test_an_ambient_only_scene_has_only_an_ambient_term():
    scene = one_sphere("(ma .7) (mr 0)", "(Light a (type 0) (color .5 .6 .7))", "(I a1 a)")
    terms = render_terms(scene, size=(7, 7), spp=4)
    assert terms["ambient"].max() > 0
    for name in ("diffuse", "specular", "reflection", "refraction"):
        assert np.all(terms[name] == 0), name


# --------------------------------------------------------------------------------------
# Determinism: workers, tiles, jitter

BIG = (96, 96)  # 4 tiles at spp 4 with any number of workers


def test_the_test_image_is_cut_into_several_tiles():
    assert len(tile_grid(RenderSettings(size=BIG, spp=4))) > 1
    assert len(tile_grid(RenderSettings(size=BIG, spp=4, workers=2))) > 1


def test_one_and_two_workers_give_identical_images():
    scene = parse_scene(MIRRORS)
    one = raytracer.render(scene, size=BIG, spp=4, workers=1)
    two = raytracer.render(scene, size=BIG, spp=4, workers=2)
    assert one.max() > 0.3
    assert np.array_equal(one, two)


def test_the_tile_size_does_not_change_the_image():
    scene = parse_scene(LIGHTS)
    default = raytracer.render(scene, size=BIG, spp=4)
    small = raytracer.render(scene, size=BIG, spp=4, memory=1)  # the smallest tiles
    assert np.array_equal(default, small)


def test_jitter_with_a_seed_is_deterministic():
    scene = parse_scene(LIGHTS)
    a = raytracer.render(scene, size=(16, 16), spp=4, jitter=True, seed=5)
    b = raytracer.render(scene, size=(16, 16), spp=4, jitter=True, seed=5)
    c = raytracer.render(scene, size=(16, 16), spp=4, jitter=True, seed=6)
    grid = raytracer.render(scene, size=(16, 16), spp=4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a, grid)
    # Jitter moves samples inside their cells only: the image stays close to the grid's.
    assert np.abs(a - grid).mean() < 0.05


def test_jitter_with_a_seed_gives_the_same_image_for_any_number_of_workers():
    # The CLI promises "the same seed gives the same image" and "the image is the same
    # for any N" workers; the tile grid depends on the worker count, so the jitter must not
    # depend on the tiles.
    scene = parse_scene(LIGHTS)
    one = raytracer.render(scene, size=BIG, spp=4, jitter=True, seed=1, workers=1)
    two = raytracer.render(scene, size=BIG, spp=4, jitter=True, seed=1, workers=2)
    assert np.array_equal(one, two)


# --------------------------------------------------------------------------------------
# Tiles


def coverage(tiles, width, height):
    count = np.zeros((height, width), dtype=int)
    for t in tiles:
        assert t.width >= 1 and t.height >= 1
        assert 0 <= t.x0 and t.x0 + t.width <= width and 0 <= t.y0 and t.y0 + t.height <= height
        count[t.y0 : t.y0 + t.height, t.x0 : t.x0 + t.width] += 1
    return count


@pytest.mark.parametrize(
    "size", [(1, 1), (97, 61), (17, 300), (333, 5), (1001, 3), (255, 257), (1920, 1080)]
)
@pytest.mark.parametrize("spp", [1, 4, 9, 16])
@pytest.mark.parametrize("workers", [1, 3])
def test_tiles_cover_the_image_exactly_once(size, spp, workers):
    tiles = tile_grid(RenderSettings(size=size, spp=spp, workers=workers))
    assert np.all(coverage(tiles, *size) == 1)


@pytest.mark.parametrize("memory", [None, 1, 8 * 2**20, 64 * 2**20, 2**34])
@pytest.mark.parametrize("spp", [1, 4, 16, 64])
def test_tiles_respect_the_memory_budget(memory, spp):
    tiles = tile_grid(RenderSettings(size=(1920, 1080), spp=spp, memory=memory))
    # A tile holds at most memory / BYTES_PER_RAY sample rays, never fewer than
    # MIN_TILE_RAYS (below that, per-pass overhead dominates) nor more than MAX_TILE_RAYS.
    budget = 256 * 2**20 if memory is None else memory
    limit = min(MAX_TILE_RAYS, max(MIN_TILE_RAYS, budget // BYTES_PER_RAY))
    assert max(t.pixels for t in tiles) * spp <= limit
    assert np.all(coverage(tiles, 1920, 1080) == 1)


# --------------------------------------------------------------------------------------
# Every course scene without a mesh


def test_every_course_scene_renders(course_scene, course_scd):
    path = course_scene(course_scd)
    expected = COURSE_WARNINGS.get(course_scd)
    with pytest.warns(SceneWarning, match=expected) if expected else nullcontext():
        image = raytracer.render(path, size=(16, 16), spp=1, depth=3)
    assert image.shape == (16, 16, 3)
    assert np.all(np.isfinite(image))
    assert image.max() > 0.01


# --------------------------------------------------------------------------------------
# Settings and the API


def test_render_takes_a_path_a_scene_or_a_world(course_scene):
    path = course_scene("scene1.scd")
    scene = load_scene(path)
    images = [
        raytracer.render(x, size=(9, 7), spp=1) for x in (path, str(path), scene, flatten(scene))
    ]
    assert images[0].shape == (7, 9, 3)
    for image in images[1:]:
        assert np.array_equal(image, images[0])


def test_render_full_reports_plan_and_rays():
    result = render_full(parse_scene(MIRRORS), size=(10, 8), spp=4, depth=2)
    assert result.stats.rays["camera"] == 10 * 8 * 4
    assert result.stats.rays["bounce"] > 0 and result.stats.rays["shadow"] > 0
    assert "bounce" in result.plan.effects and result.plan.depth == 2
    assert result.seconds > 0 and result.terms is None


def test_float32_stays_within_two_levels_of_float64(course_scene):
    scene = load_scene(course_scene("scene1.scd"))
    f64 = raytracer.render(scene, size=(24, 24), spp=4)
    f32 = raytracer.render(scene, size=(24, 24), spp=4, dtype=np.float32)
    assert np.abs(f64 - f32).max() <= 2 / 255


def test_the_public_api():
    for name in raytracer.__all__:
        assert hasattr(raytracer, name), name
    assert {"load_scene", "parse_scene", "render", "render_terms", "cast_rays", "flatten"} <= set(
        raytracer.__all__
    )
    for name in ("ambient", "lambert", "specular", "phong"):
        assert callable(getattr(raytracer.shading, name))
    keyword = inspect.Parameter.KEYWORD_ONLY
    time = inspect.signature(raytracer.load_scene).parameters["time"]
    assert time.kind is keyword and time.default == 0.0
    # render, render_terms and render_full take the settings type and its fields.
    for function in (raytracer.render, raytracer.render_terms, raytracer.render_full):
        parameters = inspect.signature(function).parameters
        assert "settings" in parameters
        assert parameters["options"].kind is inspect.Parameter.VAR_KEYWORD
    assert {"size", "spp", "depth", "dtype", "jitter", "seed", "workers"} <= OPTIONS
    for name, default in [("size", (512, 512)), ("spp", 4), ("depth", 3)]:
        assert getattr(RenderSettings(), name) == default


def test_load_scene_time_feeds_expressions(tmp_path):
    path = tmp_path / "t.scd"
    path.write_text(
        "(Material m (color {t} 0 0) (ma 1)) (Sphere s (material m))"
        "(Light a (type 0) (color 1 1 1))" + HEAD_ON + "(G g (I c1 cam) (I a1 a)"
        " (I s1 s (T 0 0 -5))) (Render g)"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        image = raytracer.render(raytracer.load_scene(path, time=0.25), size=(3, 3), spp=1)
    assert image[1, 1].tolist() == [0.25, 0.0, 0.0]

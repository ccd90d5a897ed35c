"""Image-level robustness: whole renders of hard scenes (ROBUSTNESS.md HC4-HC5, HC11-HC19, HC23).

* (a) B8/HC5 scale invariance: the same scene at scale 1e-3, 1 and 1e3 renders the same
  image (every coordinate and radius scaled; falloff 0 so intensities do not change);
* (b) B6/HC11-HC19 adversarial scenes render under ``np.errstate(all="raise")`` with
  warnings as errors, and every pixel is finite;
* (c) B7/HC4 no shadow acne on a lit sphere over scales {1e-3, 1, 1e3} and translations
  {0, 1e2, 1e4};
* (d) B10/HC23 float32 stays within 2/255 of float64 on well-conditioned scenes, and
  warns (``RenderWarning``) where it cannot;
* (e) SPEC.md section 3's seam rule: where two radius-1e5 wall spheres meet (the course's
  scene4), the seam is lit, not drawn as a dark line.

Scenes are written inline (no course files needed). "Lit" questions are answered with
:func:`raytracer.jobs.render.render_terms`: where nothing can occlude a light, its diffuse
term must be non-zero at every pixel whose primary hit faces it (``n.l > 0.05``, the
normal from :func:`raytracer.cast_rays` on the SPEC.md section 2 sample ray, turned to face
the ray, as the renderer shades with it).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from raytracer import cast_rays
from raytracer.core.errors import RenderWarning
from raytracer.jobs.render import render, render_terms
from raytracer.scene import parse_scene
from raytracer.world.model import flatten


def num(x: float) -> str:
    """A number as scene text, exactly (the shortest repr round-trips)."""
    return repr(float(x))


def strict_render(text: str, **options):
    """Render with every floating-point exception and every warning raised (B6)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return render(parse_scene(text), **options)


def sample_rays(world, width: int, height: int):
    """The one-sample-per-pixel rays of SPEC.md section 2: ``(eye (3,), directions (3, H*W))``."""
    cam = world.camera
    x, y = np.meshgrid(np.arange(width), np.arange(height))
    u = ((x + 0.5) / width).reshape(-1, 1)
    v = (1 - (y + 0.5) / height).reshape(-1, 1)
    point = (1 - u) * ((1 - v) * cam.lower_left + v * cam.upper_left) + u * (
        (1 - v) * cam.lower_right + v * cam.upper_right
    )
    return cam.eye, (point - cam.eye).T


def primary_hits(world, width, height):
    eye, d = sample_rays(world, width, height)
    return cast_rays(world, eye, d)


def facing_light(hits, to_light, shape):
    """``n.l`` per pixel (-1 where the primary ray missed); ``to_light`` is (3, N) or (3,).

    ``n`` is the hit's normal turned to face the ray (the one the renderer shades with).
    """
    to_light = np.asarray(to_light).reshape(3, -1)
    cos = np.einsum("in,in->n", hits.normal, np.broadcast_to(to_light, hits.normal.shape))
    return np.where(hits.prim >= 0, cos, -1.0).reshape(shape)


def unit_columns(v):
    return v / np.linalg.norm(v, axis=0, keepdims=True)


# --------------------------------------------------------------------------------------
# (a) B8/HC5: scale invariance


def showcase(k: float) -> str:
    """Spheres on a floor sphere, a mirror, shadows from a point and a directional light.

    Every length is multiplied by ``k``; the point light has falloff 0.
    """
    s = lambda x: num(k * x)  # noqa: E731
    return f"""
(Material red (color .9 .3 .2) (ma .2) (ml .6) (ms .4) (msp 30) (msm 0) (mr 0))
(Material mirror (color .8 .8 .9) (ma .1) (ml .2) (ms .5) (msp 80) (msm 1) (mr .7))
(Material floor (color .5 .6 .5) (ma .3) (ml .7) (ms 0) (mr .2))
(Sphere ball (radius {s(1)}) (material red))
(Sphere big (radius {s(1.5)}) (material mirror))
(Sphere small (radius {s(0.4)}) (material red))
(Sphere ground (radius {s(1000)}) (material floor))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .6 .6 .5))
(Light lamp (type 2) (color .8 .7 .6) (falloff 0) (deaddistance .1))
(Camera cam (l {s(-1)}) (r {s(1)}) (b {s(-1)}) (t {s(1)}) (n {s(2)}))
(G scene
  (I c cam (T {s(0.3)} {s(1)} {s(8)}))
  (I sun1 sun (R 40 1 0 0) (R 30 0 1 0))
  (I lamp1 lamp (T {s(3)} {s(5)} {s(2)}))
  (I amb1 amb)
  (I b1 ball (T {s(-1.2)} 0 0))
  (I b2 big (T {s(1.6)} {s(0.5)} {s(-1.5)}))
  (I b3 small (T {s(-0.3)} {s(-0.6)} {s(1.5)}))
  (I g1 ground (T 0 {s(-1001)} 0)))
(Render scene)
"""


def test_showcase_scene_has_shadows_and_reflections():
    """The metamorphic test's scene is not trivial: it has shadows and mirror light."""
    terms = render_terms(parse_scene(showcase(1.0)), size=(64, 64), spp=1, depth=3)
    assert (terms["reflection"].sum(axis=2) > 0.01).mean() > 0.05
    world = flatten(parse_scene(showcase(1.0)))
    hits = primary_hits(world, 64, 64)
    sun = -world.lights.of_kind("directional").direction[0]
    lit_side = facing_light(hits, sun, (64, 64)) > 0.05
    shadowed = lit_side & (terms["diffuse"].sum(axis=2) == 0)
    assert shadowed.sum() > 20  # the balls shadow the floor


@pytest.mark.parametrize("k", [1e-3, 1e3])
def test_image_is_invariant_under_scaling_the_scene(k):
    """B8/HC5: ``image(scene x k) == image(scene)`` within 1/255 outside <= 0.1 % pixels.

    64 x 64, one sample per pixel, mirror depth 3. Nothing in the tracing path may
    depend on the absolute size of the scene (no fixed epsilons).
    """
    reference = render(parse_scene(showcase(1.0)), size=(64, 64), spp=1, depth=3)
    scaled = render(parse_scene(showcase(k)), size=(64, 64), spp=1, depth=3)
    differ = np.abs(scaled - reference).max(axis=2) > 1 / 255
    assert differ.mean() <= 0.001, f"{differ.sum()} pixels differ at scale {k}"


# --------------------------------------------------------------------------------------
# (b) B6: adversarial scenes, HC11-HC19

MATERIALS = """
(Material matte (color .7 .5 .3) (ma .2) (ml .6) (ms .5) (msp 20) (msm .5) (mr 0))
(Material mirror (color .9 .9 .9) (ma .05) (ml .1) (ms .3) (msp 50) (msm 1) (mr .9))
(Material shiny (color .3 .6 .9) (ma .2) (ml .5) (ms .8) (msp {msp}) (msm 0) (mr .3))
"""
LIGHTS = """
(Light amb (type 0) (color .2 .2 .2))
(Light sun (type 1) (color .5 .5 .5))
(Light lamp (type 2) (color .9 .9 .9) (falloff {falloff}) (deaddistance {dead}))
"""
# A camera looking straight down -y from (0, 5, 0): (x, y, z) -> (x, z + 5, -y), exact.
DOWN = "(Xform 1 0 0 0  0 0 1 5  0 -1 0 0  0 0 0 1)"


def adversarial(
    body: str,
    *,
    camera="(T 0 0 6)",
    lamp=(0.0, 1.0, 0.0),
    msp=20,
    falloff=1,
    dead=0.1,
    spheres="",
    lens="(l -1) (r 1) (b -1) (t 1) (n 1)",
    sun=True,
) -> str:
    lights = LIGHTS.format(falloff=falloff, dead=dead)
    if not sun:
        lights = lights.replace("(color .5 .5 .5)", "(color 0 0 0)")
    return f"""{MATERIALS.format(msp=msp)}{lights}
(Sphere unit (radius 1) (material matte))
(Sphere glossy (radius 1) (material shiny))
(Sphere glass (radius 1) (material mirror))
{spheres}
(Camera cam {lens})
(G scene (I c cam {camera}) (I a amb) (I s sun (R 30 1 1 0))
  (I p lamp (T {num(lamp[0])} {num(lamp[1])} {num(lamp[2])}))
  {body})
(Render scene)
"""


LIGHT_ON_SURFACE = "(I s1 unit) (I s2 glossy (T 0 2.5 0))"
ADVERSARIAL = {
    # HC14: a point light exactly on the unit sphere's pole, and 1e-12 r above/below it.
    "light on surface": adversarial(LIGHT_ON_SURFACE),
    "light 1e-12 r above": adversarial(LIGHT_ON_SURFACE, lamp=(0.0, 1 + 1e-12, 0.0)),
    "light 1e-12 r below": adversarial(LIGHT_ON_SURFACE, lamp=(0.0, 1 - 1e-12, 0.0)),
    # HC14: deaddistance 0; the centre ray hits the pole exactly where the light is.
    "dist 0, falloff 0": adversarial("(I s1 unit)", camera=DOWN, falloff=0, dead=0),
    "dist 0, falloff 1": adversarial("(I s1 unit)", camera=DOWN, falloff=1, dead=0),
    "dist 0, falloff 2": adversarial("(I s1 unit)", camera=DOWN, falloff=2, dead=0),
    # HC15: Phong exponents 0 and 1e9.
    "msp 0": adversarial("(I s1 glossy)", msp=0, lamp=(2.0, 3.0, 4.0)),
    "msp 1e9": adversarial("(I s1 glossy)", msp=1e9, lamp=(2.0, 3.0, 4.0)),
    # HC7/HC13: camera inside a sphere, and exactly at its centre.
    "camera inside": adversarial("(I s1 glossy (S 3 3 3))", camera="(T 0 0.5 1)"),
    "camera at centre": adversarial("(I s1 glossy (S 3 3 3))", camera=""),
    # HC2: the centre column's rays are exactly tangent to a sphere at x = 1; the
    # lamp's shadow rays graze the other sphere.
    "tangent view": adversarial(
        "(I s1 unit (T 1 0 -4)) (I s2 glossy (T -2 0 -4))", camera="", lamp=(-2.0, 1.0, 0.0)
    ),
    # HC16: two mirrors 1e-3 r apart, the camera between them, depth 10.
    "facing mirrors": adversarial(
        "(I m1 glass (T 0 0 -1.0005)) (I m2 glass (T 0 0 1.0005))",
        camera="(T 0 0 0)",
        lamp=(0.0, 0.0, 0.0),
    ),
    # HC12: a wall of radius 1e5 and a sphere of radius 1e-4 in front of the camera.
    "huge and tiny": adversarial(
        "(I w wall (T 0 -100001 0)) (I t tiny (T 0 0 5))",
        spheres="(Sphere wall (radius 1e5) (material matte))"
        " (Sphere tiny (radius 1e-4) (material shiny))",
        camera="(T 0 0 5.0003)",
        lens="(l -1e-4) (r 1e-4) (b -1e-4) (t 1e-4) (n 1e-4)",
    ),
    # HC8: everything 1e4 from the origin.
    "far from the origin": adversarial(
        "(I s1 glossy (T 1e4 1e4 1e4)) (I s2 unit (T 1e4 9998 1e4))",
        camera="(T 1e4 1e4 10006)",
        lamp=(1e4 + 2, 1e4 + 3, 1e4 + 4),
    ),
}


@pytest.mark.parametrize("name", list(ADVERSARIAL))
def test_adversarial_scene_renders_finite_under_raise(name):
    """B6: no floating-point exception, no warning, every pixel finite (HC11-HC19).

    33 x 33 (odd, so the centre ray is exact), one sample per pixel, depth 10 (the
    mirrors); ``np.errstate(all="raise")`` includes underflow.
    """
    image = strict_render(ADVERSARIAL[name], size=(33, 33), spp=1, depth=10)
    assert np.isfinite(image).all()
    assert (image >= 0).all()


@pytest.mark.parametrize("name", ["light on surface", "light 1e-12 r above"])
def test_a_light_on_a_surface_lights_what_is_outside(name):
    """HC14: a light sitting on a sphere is not shadowed by it for points outside.

    The lamp on the unit sphere's pole faces the upper sphere's underside; those pixels
    (``n.l > 0.05`` towards the lamp) must get its diffuse light (the sun is off here).
    """
    lamp_y = {"light on surface": 1.0, "light 1e-12 r above": 1 + 1e-12}[name]
    text = adversarial(
        LIGHT_ON_SURFACE,
        lamp=(0.0, lamp_y, 0.0),
        sun=False,
        camera="(T 0 1.75 3)",
        lens="(l -0.5) (r 0.5) (b -0.5) (t 0.5) (n 1)",
    )
    scene = parse_scene(text)
    terms = render_terms(scene, size=(33, 33), spp=1, depth=0)
    world = flatten(scene)
    hits = primary_hits(world, 33, 33)
    lamp = world.lights.of_kind("point").position[0]
    upper = (hits.prim == 1).reshape(33, 33)
    to_lamp = unit_columns(lamp[:, None] - np.nan_to_num(hits.point))
    faces = upper & (facing_light(hits, to_lamp, (33, 33)) > 0.05)
    assert faces.sum() >= 20
    assert (terms["diffuse"].sum(axis=2)[faces] > 0).all()


# --------------------------------------------------------------------------------------
# (c) B7/HC4: shadow acne


def acne_scene(s: float, c) -> str:
    """A unit sphere scaled by s at c, a directional light, the camera 20 s away."""
    return f"""(Material m (color 1 1 1) (ma .1) (ml .8))
(Sphere ball (radius {num(s)}) (material m))
(Light a (type 0) (color 1 1 1))
(Light sun (type 1) (color 1 1 1))
(Camera cam (l {num(-0.6 * s)}) (r {num(0.6 * s)}) (b {num(-0.6 * s)}) (t {num(0.6 * s)})
  (n {num(10 * s)}))
(G g (I c1 cam (T {num(c[0])} {num(c[1])} {num(c[2] + 20 * s)})) (I a1 a)
  (I l1 sun (R 70 0 1 0) (R 20 1 0 0))
  (I b ball (T {num(c[0])} {num(c[1])} {num(c[2])})))
(Render g)"""


def _acne(s, translation, dtype):
    c = np.array([1.0, -0.7, 0.3]) * translation
    scene = parse_scene(acne_scene(s, c))
    terms = render_terms(scene, size=(64, 64), spp=1, depth=0, dtype=dtype)
    world = flatten(scene)
    hits = primary_hits(world, 64, 64)
    cos = facing_light(hits, -world.lights.of_kind("directional").direction[0], (64, 64))
    diffuse = terms["diffuse"][..., 0]
    lit = cos > 0.05
    assert lit.sum() > 1000  # the lit side fills a good part of the image
    acne = lit & (diffuse <= 0)
    assert not acne.any(), f"{acne.sum()} acne pixels at scale {s}, translation {translation}"
    # ...and the image is ambient + direct there: ml C I (n.l).
    # (The normals agree to the hit points' rounding relative to the radius.)
    u = np.finfo(dtype).eps / 2
    tolerance = 64 * u * (np.abs(c).max() + 20 * s) / s
    assert np.abs(diffuse[lit] - 0.8 * cos[lit]).max() <= tolerance
    return terms


@pytest.mark.parametrize("translation", [0.0, 1e2, 1e4])
@pytest.mark.parametrize("s", [1e-3, 1.0, 1e3])
def test_no_shadow_acne_on_a_lit_sphere(s, translation):
    """B7/HC4 (float64): 0 pixels with ``n.l > 0.05`` reported in shadow, 9 scale/offsets."""
    _acne(s, translation, np.float64)


@pytest.mark.parametrize(("s", "translation"), [(1e-3, 0.0), (1.0, 0.0), (1.0, 1e2), (1e3, 1e4)])
def test_no_shadow_acne_in_float32(s, translation):
    """B7/B10: the same in float32 where ``u |c| <= 1e-3 r`` (and float32 does not warn)."""
    _acne(s, translation, np.float32)


# --------------------------------------------------------------------------------------
# (d) B10/HC23: float32 parity

SCENE1_LIKE = """
(Material a (color .4 .5 .9) (ma .1) (ml .5) (ms .5) (msp 150) (msm 1) (mt 0) (mtn 1))
(Material b (color .9 .4 .5) (ma .4) (ml .2) (ms .5) (msp 20) (msm 0) (mt 0) (mtn 1))
(Material c (color .5 .9 .4) (ma .5) (ml .5) (ms .3) (msp 4) (msm .5) (mt 0) (mtn 1))
(Sphere s1 (radius 2) (material a))
(Sphere s2 (radius 2.5) (material b))
(Sphere s3 (radius 1.0) (material c))
(Light amb (type 0) (color .5 .2 .2))
(Light dir (type 1) (color .4 .8 1.2))
(Light pt (type 2) (color 1.39 .2 .2) (falloff 1) (deaddistance 1))
(Camera cam (perspective 1) (l -1) (r 1) (b -1) (t 1) (n 3))
(G threespheres
  (I cam1 cam)
  (I dir1 dir (Xform 0 0 -.5 0  0 0 -.5 0  0 0 .5 0  0 0 0 0))
  (I amb1 amb)
  (I pt1 pt (T 0 0 -14))
  (I i1 s1 (T -2.5 -1.5 -17.0))
  (I i2 s2 (T 0 4.0 -25))
  (I i3 s3 (T 1.5 -1.5 -10.0)))
(Render threespheres)
"""

WELL_CONDITIONED = {
    "scene1-like": SCENE1_LIKE,
    "showcase, small floor": showcase(1.0)
    .replace("(radius 1000.0)", "(radius 50.0)")
    .replace("(T 0 -1001.0 0)", "(T 0 -51.0 0)"),
}


@pytest.mark.parametrize("name", list(WELL_CONDITIONED))
def test_float32_stays_within_2_of_255_of_float64(name):
    """B10/HC23: > 2/255 apart on at most 0.5 % of pixels; no NaN; no float32 warning."""
    text = WELL_CONDITIONED[name]
    reference = render(parse_scene(text), size=(64, 64), spp=1, depth=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a well-conditioned scene must not warn
        single = render(parse_scene(text), size=(64, 64), spp=1, depth=3, dtype=np.float32)
    assert np.isfinite(single).all()
    differ = np.abs(single - reference).max(axis=2) > 2 / 255
    assert differ.mean() <= 0.005, f"{differ.sum()} pixels differ"


def test_float32_warns_where_it_cannot_resolve_the_scene():
    """B10: coordinates 1e4 with a 0.01 sphere: ``u 1e4 > 1e-4 x 0.01``, so warn; stay finite."""
    text = """(Material m (color 1 1 1) (ma .5) (ml .5)) (Sphere s (radius 0.01) (material m))
    (Light a (type 0) (color 1 1 1)) (Light d (type 1) (color 1 1 1))
    (Camera c (l -0.01) (r 0.01) (b -0.01) (t 0.01) (n 0.05))
    (G g (I c1 c (T 1e4 0 0.1)) (I a1 a) (I d1 d (R 20 1 0 0)) (I s1 s (T 1e4 0 0)))
    (Render g)"""
    with pytest.warns(RenderWarning):
        image = render(parse_scene(text), size=(16, 16), spp=1, dtype=np.float32)
    assert np.isfinite(image).all()
    assert image.max() > 0  # the sphere is in view


# --------------------------------------------------------------------------------------
# (e) The seam rule (SPEC.md section 3): the course's radius-1e5 walls


def walls(lens: str) -> str:
    """scene4's floor and back wall: two radius-1e5 spheres meeting almost at a right angle."""
    return f"""
(Material floor (color .25 .75 .25) (ma .2) (ml .6) (ms .1) (msp 150) (msm 1))
(Material wall (color .75 .75 .75) (ma .2) (ml .6) (ms .1) (msp 40) (msm 1))
(Sphere spFloor (radius 100000.0) (material floor))
(Sphere spWall (radius 100000.0) (material wall))
(Light amb (type 0) (color .2 .2 .2))
(Light pt (type 2) (color 20.8 20.8 20.8) (falloff 1) (deaddistance .1))
(Camera cam {lens})
(G g (I c1 cam) (I a1 amb) (I p1 pt (T 2 2 -45))
  (I f1 spFloor (T 0 -100009.0 -3)) (I w1 spWall (T 0 0 -100100.0)))
(Render g)"""


def seam_direction() -> float:
    """``y / -z`` of the point where the two walls meet in the plane x = 0 (exact, mpmath)."""
    import mpmath as mp

    with mp.workdps(50):
        floor, wall, r = mp.matrix([-100009, -3]), mp.matrix([0, -100100]), mp.mpf(100000)
        gap = wall - floor
        half = mp.norm(gap) / 2
        mid = floor + gap / 2
        across = mp.matrix([-gap[1], gap[0]]) / mp.norm(gap)
        height = mp.sqrt(r * r - half * half)
        # Of the two circle intersections, the one inside the room (z near -100).
        point = max((mid + height * across, mid - height * across), key=lambda p: p[1])
        return float(point[0] / -point[1])


def _seam_lens(half: float) -> str:
    v = seam_direction()
    return f"(l {num(-half)}) (r {num(half)}) (b {num(v - half)}) (t {num(v + half)}) (n 1.0)"


SEAM_VIEWS = {
    "whole wall": "(l -1) (r 1) (b -1) (t 1) (n 3)",
    # Zoomed on the seam: a pixel spans ~1e-11 and ~1e-12 of world distance there,
    # so several rows fall within the hit points' rounding band of the other wall.
    "zoom 1e-11": _seam_lens(1e-11),
    "zoom 3e-12": _seam_lens(3e-12),
}


@pytest.mark.parametrize("view", list(SEAM_VIEWS))
def test_seam_between_wall_spheres_is_lit(view):
    """SPEC.md section 3: the seam of two walls is lit, not a dark line (scene4).

    Nothing in this scene can shadow anything (the lamp is in front of both walls), so
    every pixel facing the lamp (``n.l > 0.05``) has its diffuse light; and at the seam
    (where the primary hit changes wall between rows) no pixel has less than half the
    direct light of its neighbour one row further into its own wall (a shadowed seam
    pixel would have none).
    """
    scene = parse_scene(walls(SEAM_VIEWS[view]))
    size = 64
    terms = render_terms(scene, size=(size, size), spp=1, depth=0)
    world = flatten(scene)
    hits = primary_hits(world, size, size)
    prim = hits.prim.reshape(size, size)
    assert set(np.unique(prim)) == {0, 1}, "the view must show both walls"
    lamp = world.lights.of_kind("point").position[0]
    cos = facing_light(hits, unit_columns(lamp[:, None] - hits.point), (size, size))
    diffuse = terms["diffuse"].sum(axis=2)
    dark = (cos > 0.05) & (diffuse <= 0)
    assert not dark.any(), f"{dark.sum()} pixels facing the lamp are in shadow"
    direct = terms["beauty"].sum(axis=2) - terms["ambient"].sum(axis=2)
    rows = np.flatnonzero((prim[1:] != prim[:-1]).any(axis=1))
    assert rows.size > 0
    for row in rows:
        for seam, inward in ((row, row - 1), (row + 1, row + 2)):
            if not 0 <= inward < size:
                continue
            same = prim[seam] == prim[inward]
            assert (direct[seam][same] >= 0.5 * direct[inward][same]).all(), (
                f"dark line at row {seam}"
            )

"""Refraction and transparent shadows: ``raytracer.render`` against the reference tracer.

SPEC.md section 7 (issue 13): a material with ``mt > 0`` adds ``mt * colour(transmitted
ray)``, bent by Snell's law with ``mtn`` (``<= 0`` reads as 1), totally reflected where
Snell's law has no answer; a shadow ray passes ``mt`` at every surface it crosses. The
oracle is the scalar :mod:`reference_tracer`; the bar is the issue's: at ``spp 4, depth 3``
and small sizes, the linear colour within 2e-3 on at least 98% of the compared pixels, and
no NaN anywhere in the image.

The scenes: the course's refr1 and refr2 (a glass ball of index 2.5 and 3 in the walled
room) and dunkit (rings of ``mt 0.4``), skipped without ``../shared``; and scenes written
here: glass and water balls, a flint ellipsoid that totally reflects inside, closed glass
meshes (flat faces and a faceted ball), a glass ball seen through another, a camera inside
a glass ball. ``transmission=False`` renders glass opaque, as the course's reference
images did.

The reference costs ~20 ms per pixel in the course's room (47 spheres, and every wall a
faint mirror) and up to ~50 ms where the glass ball is: there it renders a random set of
pixels over the whole image and as many inside the glass ball's image, while the renderer
renders the whole image. The inline scenes are compared on every pixel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.scene import load_scene, parse_scene
from tests.helpers import check_against_reference, octahedron, sample_pixels, sphere_mesh
from tests.reference_tracer import render_reference

SIZE = (48, 48)  # the course scenes (the size), on sampled pixels
INLINE_SIZE = (20, 20)  # the inline scenes, every pixel


def compare(scene, size, *, pixels=None, spp=4, depth=3, **options) -> np.ndarray:
    """Render with both tracers and check the issue's bar; return the per-pixel differences.

    ``pixels`` (a list of ``(x, y)``) limits the comparison, and the reference's work, to
    those pixels; the renderer's whole image is checked for NaN. ``options`` go to both.
    """
    reference = render_reference(scene, size=size, spp=spp, depth=depth, pixels=pixels, **options)
    image = raytracer.render(scene, size=size, spp=spp, depth=depth, **options)
    assert reference.max() > 0.05, "the scene must show something"
    return check_against_reference(image, reference, size, pixels)


def course_box(size, centre, radius, n=3.0) -> tuple[int, int, int, int]:
    """The pixels ``(x0, y0, x1, y1)`` around the image of a ball in the course's camera.

    The course's camera sits at the origin looking down -z with the viewport [-1, 1]^2 at
    distance ``n``: a point (X, Y, Z) is seen at u = (n X / -Z + 1) / 2, v likewise.
    """
    width, height = size
    x, y, z = centre
    u, v = (n * x / -z + 1) / 2, (n * y / -z + 1) / 2
    half = n * radius / np.sqrt(z * z - radius * radius) / 2  # the ball's half-width in u
    col, row, rx, ry = u * width, (1 - v) * height, half * width + 1, half * height + 1
    return (
        max(int(col - rx), 0),
        max(int(row - ry), 0),
        min(int(col + rx), width - 1),
        min(int(row + ry), height - 1),
    )


# --------------------------------------------------------------------------------------
# The course's glass scenes

# The glass ball of each room scene: centre and radius (the files' spGlass_I).
GLASS = {"refr1.scd": ((-2.6, -2.6, -52.0), 4.0), "refr2.scd": ((-2.6, -2.6, -32.0), 4.0)}


@pytest.mark.parametrize("name", sorted(GLASS))
def test_course_glass_ball_matches_the_reference(course_scene, name):
    scene = load_scene(course_scene(name))
    pixels = sample_pixels(SIZE, 60, box=course_box(SIZE, *GLASS[name]))
    compare(scene, SIZE, pixels=pixels)


@pytest.mark.parametrize("name", sorted(GLASS))
def test_course_glass_ball_without_transmission_matches_the_reference(course_scene, name):
    # Opaque, with opaque shadows: as the course's reference renders were made.
    scene = load_scene(course_scene(name))
    pixels = sample_pixels(SIZE, 30, box=course_box(SIZE, *GLASS[name]), seed=1)
    compare(scene, SIZE, pixels=pixels, transmission=False)


def test_dunkit_rings_match_the_reference(course_scene):
    # The rings (mt 0.4, mtn 1) let the spheres behind them through and cast lighter shadows.
    compare(load_scene(course_scene("dunkit.scd")), (32, 32))


def test_dunkit_without_transmission_matches_the_reference(course_scene):
    # Opaque rings, opaque shadows: what the course's reference image shows.
    compare(load_scene(course_scene("dunkit.scd")), (24, 24), transmission=False)


# --------------------------------------------------------------------------------------
# Scenes written here: a 53-degree view down -z from the origin, a floor and a back wall
# (radius-50 spheres), coloured balls to be seen through the glass, two lights.

COMMON = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .2 .2 .25))
(Light lamp (type 2) (color 4 4 4) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .5 .5 .45))
(Material glass (color .9 .95 1) (ma 0) (ml .05) (ms .5) (msp 60) (msm 0) (mr .1)
  (mt .85) (mtn 1.5))
(Material water (color .8 .9 1) (ma .02) (ml .1) (ms .3) (msp 30) (mr 0) (mt .7) (mtn 1.33))
(Material flint (color 1 1 1) (ma 0) (ml 0) (ms .4) (msp 80) (mr .05) (mt .9) (mtn 2.4))
(Material crystal (color .9 1 .95) (ma .1) (ml 0) (ms .3) (msp 50) (mr 0) (mt .9) (mtn 1.6))
(Material red (color .9 .2 .15) (ma .2) (ml .7) (ms .2) (msp 20) (mr 0))
(Material green (color .2 .8 .3) (ma .2) (ml .6) (ms .3) (msp 40) (mr 0))
(Material blue (color .2 .3 .9) (ma .2) (ml .6) (ms .1) (msp 10) (mr 0))
(Material stone (color .8 .75 .6) (ma .3) (ml .6) (ms 0) (mr 0))
(Sphere glass_ball (material glass))
(Sphere water_ball (material water))
(Sphere flint_ball (material flint))
(Sphere crystal_ball (material crystal))
(Sphere red_ball (material red))
(Sphere green_ball (material green))
(Sphere blue_ball (material blue))
(Sphere stone_ball (material stone))
(G room (I f stone_ball (S 50 50 50) (T 0 -51.2 -5)) (I w stone_ball (S 50 50 50) (T 0 0 -62))
  (I r red_ball (S .5 .5 .5) (T -.4 -.2 -7.5)) (I gr green_ball (S .7 .7 .7) (T 1.3 -.4 -8))
  (I b blue_ball (S .4 .4 .4) (T -1.3 .7 -7)))
(G lights (I a amb) (I l lamp (T 1 3 -1)) (I d sun (R -40 1 0 0) (R 20 0 1 0)))
"""

INLINE = {
    # A glass ball and a water ball before the room: both bend it, both cast lighter shadows.
    "glass_balls": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 glass_ball (S .8 .8 .8) (T -.5 -.2 -4)) (I g2 water_ball (S .6 .6 .6) (T .9 .3 -5)))
""",
    # A flattened, tilted ellipsoid of index 2.4: much of what enters it is totally
    # reflected at its far side.
    "tir_ellipsoid": """
(G g (I c cam) (I li lights) (I o room)
  (I e flint_ball (S 1.6 .5 .9) (R 35 0 0 1) (R 20 1 0 0) (T 0 0 -4.5)))
""",
    # A water ball seen through a glass ball, off the axis so both are also seen apart.
    "glass_through_glass": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 glass_ball (T -.2 0 -3.5)) (I g2 water_ball (S .5 .5 .5) (T .6 .2 -6)))
""",
    # The camera inside a ball of index 1.6, off its centre: about half the camera rays meet
    # the wall past the critical angle (sin up to .76/1.15 > 1/1.6). A water ball outside.
    # No mirror term: the rays trapped inside are costly enough for the reference.
    "camera_inside_glass": """
(G g (I c cam) (I li lights) (I o room)
  (I shell crystal_ball (S 1.15 1.15 1.15) (T .7 0 -.3))
  (I g2 water_ball (S .6 .6 .6) (T -.7 .2 -5)))
""",
}


@pytest.mark.parametrize("name", list(INLINE))
def test_inline_glass_scenes_match_the_reference(name):
    compare(parse_scene(COMMON + INLINE[name] + "(Render g)"), INLINE_SIZE)


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_each_depth_matches_the_reference(depth):
    # Each crossing of a glass surface is a bounce: depth 1 stops inside the glass.
    scene = parse_scene(COMMON + INLINE["glass_balls"] + "(Render g)")
    compare(scene, (16, 16), depth=depth)


@pytest.mark.parametrize("name", ["glass_balls", "tir_ellipsoid"])
def test_inline_glass_scenes_without_transmission_match_the_reference(name):
    scene = parse_scene(COMMON + INLINE[name] + "(Render g)")
    compare(scene, (16, 16), transmission=False)


def write_obj(path: Path, vertices, faces) -> None:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def test_closed_glass_meshes_match_the_reference(tmp_path: Path):
    # A flint octahedron (flat faces: entering and leaving decided by their winding, total
    # internal reflection at its far faces) and a faceted glass ball of 32 triangles.
    write_obj(tmp_path / "octahedron.obj", *octahedron())
    write_obj(tmp_path / "ball.obj", *sphere_mesh(1))
    text = (
        COMMON
        + """
(Include octa "octahedron.obj" (material flint))
(Include facets "ball.obj" (material glass))
(G g (I c cam) (I li lights) (I o room)
  (I m1 octa (S .9 .9 .9) (R 30 0 1 0) (R 20 1 0 0) (T -.7 -.1 -4))
  (I m2 facets (S .6 .7 .6) (R 40 0 0 1) (T .9 .3 -4.5)))
(Render g)
"""
    )
    scene = parse_scene(text, path=tmp_path / "meshes.scd")
    compare(scene, INLINE_SIZE)

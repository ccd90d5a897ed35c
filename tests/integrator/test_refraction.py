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

from raytracer.scene import load_scene, parse_scene
from tests.helpers import (
    COMMON,
    INLINE,
    INLINE_SIZE,
    compare,
    octahedron,
    sample_pixels,
    sphere_mesh,
)

SIZE = (48, 48)  # the course scenes (the size), on sampled pixels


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

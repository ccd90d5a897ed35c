"""Meshes against the scalar reference tracer: ``raytracer.render`` pixel by pixel.

The reference (:mod:`reference_tracer`) intersects triangles with plain Moller-Trumbore,
the renderer with a watertight test in a BVH; both shade with the flat face normal turned
to face the ray (SPEC.md section 6). Small scenes with OBJ files written here, and the
course's dunkit.scd and teapot.scd (skipped without ``../shared``), at tiny sizes.

Agreement is to rounding: 1e-9 without bounces, 1e-6 with them (the spawned rays start
from points that differ by the two tracers' offsets, ~1e-7 relative). A pixel may differ
by more only where the image jumps at one of its samples: a sample ray through a
silhouette or exactly through an edge shared by two triangles of different normals
(dunkit.scd has one on its image diagonal), where either answer is right. Such a pixel
must prove it: moving the sample grid by 1e-7 pixel changes the reference there by at
least half the disagreement (a smooth pixel changes by ~1e-8). Beyond that, the issue's
acceptance bar is checked as stated: linear colour within 2e-3 on at least 98% of the
pixels, and no NaN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.scene import load_scene, parse_scene
from tests.reference_tracer import render_reference

DEPTH0_TOLERANCE = 1e-9
BOUNCE_TOLERANCE = 1e-6
ACCEPT_TOLERANCE, ACCEPT_SHARE = 2e-3, 0.98  # the bar
NUDGE = 1e-7  # pixels: the sample-grid shift that finds the pixels where the image jumps


def compare(scene, size, spp, depth) -> np.ndarray:
    """Render with both tracers, check the agreement; return per-pixel max abs differences.

    Materials render opaque here (dunkit's rings have mt 0.4): these bars are for the
    mesh intersection itself; glass meshes are compared in tests/integrator/test_refraction.py.
    """
    image = raytracer.render(scene, size=size, spp=spp, depth=depth, transmission=False)
    reference = render_reference(scene, size=size, spp=spp, depth=depth, transmission=False)
    assert image.shape == reference.shape == (size[1], size[0], 3)
    assert not np.isnan(image).any() and np.isfinite(image).all()
    assert reference.max() > 0.05, "the scene must show something"
    diff = np.abs(image - reference).max(axis=2)
    share = np.mean(diff <= ACCEPT_TOLERANCE)
    assert share >= ACCEPT_SHARE, f"only {share:.1%} of the pixels within {ACCEPT_TOLERANCE}"

    tolerance = DEPTH0_TOLERANCE if depth == 0 else BOUNCE_TOLERANCE
    off = diff > tolerance
    if off.any():
        assert off.mean() <= 1 - ACCEPT_SHARE, f"{off.sum()} pixels beyond {tolerance}"
        jump = np.zeros_like(diff)
        for shift in ((NUDGE, 0.0), (-NUDGE, 0.0), (0.0, NUDGE), (0.0, -NUDGE)):
            moved = render_reference(
                scene, size=size, spp=spp, depth=depth, shift=shift, transmission=False
            )
            jump = np.maximum(jump, np.abs(moved - reference).max(axis=2))
        unexplained = off & (jump < diff / 2)
        rows, cols = np.nonzero(unexplained)
        assert not unexplained.any(), (
            f"{unexplained.sum()} pixels differ by more than {tolerance} where the image is "
            f"smooth, e.g. row, column {rows[0], cols[0]}: {diff[rows[0], cols[0]]:.3g}"
        )
    return diff


# --------------------------------------------------------------------------------------
# Scenes with meshes written here

# The octahedron |x| + |y| + |z| = 1, counter-clockwise seen from outside.
OCTAHEDRON = """\
v 1 0 0
v -1 0 0
v 0 1 0
v 0 -1 0
v 0 0 1
v 0 0 -1
f 1 3 5
f 3 2 5
f 2 4 5
f 4 1 5
f 3 1 6
f 2 3 6
f 4 2 6
f 1 4 6
"""
# The square [-1, 1]^2 of the plane y = 0, as two triangles.
QUAD = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3\nf 1 3 4\n"
TRIANGLE = "v -.5 -.5 0\nv .5 -.5 0\nv 0 .5 0\nf 1 2 3\n"

COMMON = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .2 .25 .3))
(Light sun (type 1) (color .7 .6 .5))
(Light lamp (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))
(Material gold (color .9 .7 .2) (ma .3) (ml .6) (ms .4) (msp 30) (msm .7) (mr .2))
(Material matte (color .3 .6 .9) (ma .4) (ml .7) (ms .1) (msp 5) (msm 0) (mr 0))
(Material chrome (color .9 .9 .9) (ma .05) (ml .1) (ms .6) (msp 80) (msm 1) (mr .8))
(Sphere ball (material matte))
(Sphere mirror (material chrome))
"""

# name: (OBJ text, the mesh's material, the groups; "g" is rendered)
SCENES = {
    # Two differently placed instances of one mesh, in a nested group, beside a sphere.
    "octahedra": (
        OCTAHEDRON,
        "gold",
        """
(G pair (I o1 mesh (R 30 0 1 0) (R 20 1 0 0) (T -.7 0 0))
  (I o2 mesh (S .6 .9 .6) (R -40 0 0 1) (T 1 .2 -1)))
(G g (I c cam (T 0 .2 0)) (I a amb) (I s sun (R -30 1 0 0) (R 20 0 1 0)) (I l lamp (T 2 3 1))
  (I p pair (T 0 0 -4)) (I b ball (S .5 .5 .5) (T .3 -.7 -3)))
""",
    ),
    # A reflective floor (mirrored in z, which turns its winding) under a sphere, which
    # shadows it and is reflected in it; seen from above.
    "quad_floor": (
        QUAD,
        "gold",
        """
(G g (I c cam (R -20 1 0 0) (T 0 1.5 1)) (I a amb) (I s sun (R -50 1 0 0) (R 30 0 1 0))
  (I l lamp (T -2 3 -2)) (I f mesh (S 3 1 -3) (T 0 -1 -4)) (I b ball (S .8 .8 .8) (T .3 -.2 -4)))
""",
    ),
    # A mirror sphere reflecting an octahedron behind the camera and one beside it.
    "mirror_ball": (
        OCTAHEDRON,
        "matte",
        """
(G g (I c cam) (I a amb) (I s sun (R -30 1 0 0) (R 20 0 1 0)) (I l lamp (T 0 2 .5))
  (I m mirror (S 1.4 1.4 1.4) (T 0 0 -3.5))
  (I o1 mesh (S 1.5 1.5 1.5) (R 25 1 1 0) (T .3 -.2 2.5))
  (I o2 mesh (S .6 .6 .6) (T -1.5 -.3 -2.2)))
""",
    ),
    # A triangle out of view, square to the light's rays, casts a triangular shadow on a sphere.
    "mesh_shadow": (
        TRIANGLE,
        "gold",
        """
(G g (I c cam) (I a amb) (I l lamp (T 0 3 0)) (I b ball (T 0 0 -4))
  (I t mesh (S .6 .6 .6) (R -45 1 0 0) (T .1 1.5 -1.5)))
""",
    ),
}


def inline_scene(tmp_path: Path, name: str):
    """Write the OBJ and the scene of ``SCENES[name]`` to ``tmp_path``; return the scene."""
    obj, material, groups = SCENES[name]
    (tmp_path / f"{name}.obj").write_text(obj)
    include = f'(Include mesh "{name}.obj" (material {material}))'
    path = tmp_path / f"{name}.scd"
    path.write_text(f"{COMMON}{include}\n{groups}(Render g)\n")
    return load_scene(path)


@pytest.mark.parametrize("depth", [0, 3])
@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("name", list(SCENES))
def test_inline_mesh_scenes_match_the_reference(tmp_path, name, spp, depth):
    compare(inline_scene(tmp_path, name), (20, 20), spp, depth)


def test_a_non_square_image_with_meshes_matches_the_reference(tmp_path):
    compare(inline_scene(tmp_path, "mirror_ball"), (17, 11), 1, depth=2)


def test_a_mesh_defined_in_the_scene_text_matches_the_reference(tmp_path):
    # parse_scene finds the OBJ beside the path it is given, as load_scene beside the file.
    (tmp_path / "quad.obj").write_text(QUAD)
    text = f"""{COMMON}(Include mesh "quad.obj" (material chrome))
(G g (I c cam) (I a amb) (I s sun (R -30 1 0 0)) (I l lamp (T 0 2 0))
  (I q mesh (R 70 1 0 0) (R 10 0 1 0) (T 0 0 -4)) (I b ball (S .4 .4 .4) (T .2 .1 -2.5)))
(Render g)"""
    compare(parse_scene(text, path=tmp_path / "inline.scd"), (16, 16), 4, depth=3)


# --------------------------------------------------------------------------------------
# The course's mesh scenes


@pytest.mark.parametrize("depth", [0, 3])
@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("size", [(12, 12), (24, 24)])
def test_dunkit_matches_the_reference(course_scene, size, spp, depth):
    # At 24 x 24 (and 12 x 12 with 2 x 2 samples: the same sample rays) the sample ray of
    # pixel (14, 14) runs exactly along an edge of the symmetric junction mesh: the two
    # tracers may pick either triangle, and their normals differ (~0.03 in colour).
    compare(load_scene(course_scene("dunkit.scd")), size, spp, depth)


@pytest.mark.parametrize(("size", "spp", "depth"), [((16, 16), 1, 0), ((16, 16), 1, 3)])
def test_teapot_matches_the_reference(course_scene, size, spp, depth):
    # 6320 triangles: the whole image, but tiny, keeps the scalar reference to ~0.2 s.
    compare(load_scene(course_scene("teapot.scd")), size, spp, depth)

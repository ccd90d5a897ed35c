"""Image textures (docs/textures.md): loading, the bilinear lookup, the mappings, renders.

Renders are compared with the scalar reference tracer (:mod:`reference_tracer`), whose
texture lookup is its own: to rounding (1e-9) without bounces, 1e-6 with them, as in
tests/shapes/mesh/test_meshes_reference.py. Small images written here: a 4 x 4 checker with a marked
corner, and maps that say where on a sphere north and the meridian are.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from types import SimpleNamespace

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene
from raytracer.shapes.base import TextureMapped
from raytracer.shapes.mesh_set import TriangleSet
from raytracer.shapes.sphere_set import SphereSet
from raytracer.world import textures
from raytracer.world.model import flatten
from tests.helpers import SHARED
from tests.reference_tracer import render_reference

MZINGER = SHARED / "cs148" / "students" / "mzinger+RayTracer"


def checker(path: Path) -> np.ndarray:
    """A 4 x 4 checker of two colours with a red top-left texel; returns it as floats."""
    image = np.zeros((4, 4, 3), np.uint8)
    odd = np.add.outer(np.arange(4), np.arange(4)) % 2 == 1
    image[~odd] = (40, 200, 90)
    image[odd] = (230, 230, 30)
    image[0, 0] = (255, 0, 0)
    iio.imwrite(path, image)
    return image / 255.0


# --------------------------------------------------------------------------------------
# The bilinear lookup


def naive(image, u, v):
    """The lookup of the module notes, one point at a time, written out."""
    h, w = image.shape[:2]
    x, y = u * w - 0.5, (1 - v) * h - 0.5
    i, j = math.floor(x), math.floor(y)
    a, b = x - i, y - j
    at = lambda jj, ii: image[jj % h, ii % w]  # noqa: E731
    return (1 - b) * ((1 - a) * at(j, i) + a * at(j, i + 1)) + b * (
        (1 - a) * at(j + 1, i) + a * at(j + 1, i + 1)
    )


def test_texel_centres_give_their_texels_and_v_1_is_the_top_row():
    image = np.random.default_rng(0).random((3, 5, 3))
    j, i = np.meshgrid(np.arange(3), np.arange(5), indexing="ij")
    u, v = (i.ravel() + 0.5) / 5, 1 - (j.ravel() + 0.5) / 3
    np.testing.assert_allclose(textures.bilinear(image, u, v).T, image.reshape(-1, 3), atol=1e-15)


def test_between_centres_it_blends_and_at_the_edges_it_wraps():
    image = np.zeros((2, 2, 3))
    image[0, 0] = 1.0  # top left, centred at (0.25, 0.75)
    got = textures.bilinear(image, np.array([0.5, 0.0, 1.0, 0.25, 1.25]), np.full(5, 0.75))[0]
    # Half way to the next column; the left edge is half way between the last column and
    # the first (wrapped), as is the right edge; 1.25 is 0.25.
    assert got.tolist() == [0.5, 0.5, 0.5, 1.0, 1.0]
    # Across the top edge the top row blends with the bottom one.
    assert textures.bilinear(image, np.array([0.25]), np.array([1.0]))[0].tolist() == [0.5]


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 5),
    st.integers(1, 5),
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=8),
)
def test_the_lookup_is_the_formula(height, width, points):
    image = np.random.default_rng(height * 7 + width).random((height, width, 3))
    u, v = (np.array(c) for c in zip(*points, strict=True))
    expected = np.array([naive(image, a, b) for a, b in points])
    np.testing.assert_allclose(textures.bilinear(image, u, v).T, expected, atol=1e-12)


# --------------------------------------------------------------------------------------
# Reading images


@pytest.mark.parametrize("extension", [".png", ".bmp"])
def test_images_read_as_linear_floats_in_0_1(tmp_path, extension):
    data = np.random.default_rng(1).integers(0, 256, (3, 4, 3), dtype=np.uint8)
    path = tmp_path / f"t{extension}"
    iio.imwrite(path, data)
    image = textures.load_image(path)
    assert image.dtype == np.float64 and image.shape == (3, 4, 3) and image.flags.c_contiguous
    np.testing.assert_array_equal(image, data / 255.0)


def test_jpeg_grey_alpha_and_16_bit_images(tmp_path):
    iio.imwrite(tmp_path / "t.jpg", np.full((8, 8, 3), 128, np.uint8))
    assert np.allclose(textures.load_image(tmp_path / "t.jpg"), 128 / 255, atol=2 / 255)
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 255, 7
    iio.imwrite(tmp_path / "a.png", rgba)
    assert textures.load_image(tmp_path / "a.png").reshape(-1, 3).tolist() == [[1, 0, 0]] * 4
    grey = np.array([[0, 51], [102, 255]], np.uint8)
    iio.imwrite(tmp_path / "g.png", grey)
    image = textures.load_image(tmp_path / "g.png")
    assert image.shape == (2, 2, 3) and image[0, 1].tolist() == [0.2, 0.2, 0.2]
    deep = np.array([[65535, 32768]], np.uint16)  # 16-bit grey
    iio.imwrite(tmp_path / "d.png", deep)
    np.testing.assert_allclose(textures.load_image(tmp_path / "d.png")[0, :, 0], [1, 32768 / 65535])
    iio.imwrite(tmp_path / "b.png", np.array([[False, True]]))  # 1 bit
    assert textures.load_image(tmp_path / "b.png")[0].tolist() == [[0, 0, 0], [1, 1, 1]]


def test_missing_and_unreadable_files_are_errors_where_they_are_named(tmp_path):
    where = Location("scene.scd", 3, 20)
    with pytest.raises(SceneError, match="cannot read texture file") as info:
        textures.load_image(tmp_path / "none.png", where=where)
    assert info.value.where == where
    (tmp_path / "bad.png").write_bytes(b"not an image at all")
    with pytest.raises(SceneError, match="cannot read texture file") as info:
        textures.load_image(tmp_path / "bad.png", where=where)
    assert info.value.where == where
    with pytest.raises(SceneError, match="cannot read texture file"):
        textures.load_image(tmp_path, where=where)  # a folder


# --------------------------------------------------------------------------------------
# The mappings


def test_the_sphere_mapping_is_in_object_space():
    # Rotate a sphere by 90 degrees about y and move it: the point that was at its +z
    # (the meridian u = 1/2) is now at +x of its centre; north stays north.
    rotate = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    world = np.concatenate([2 * rotate, [[5], [0], [0]]], axis=1)
    inverse = np.concatenate([rotate.T / 2, -(rotate.T / 2) @ [[5], [0], [0]]], axis=1)
    s = SphereSet(world[None], inverse[None], np.zeros(1, np.intp))
    assert isinstance(s, TextureMapped)
    points = np.array([[7.0, 5, 5, 5], [0, 2, -2, 0], [0, 0, 0, -2]])
    uv = s.texcoords(np.zeros(4, np.intp), points)
    assert uv[:, 0].tolist() == [0.5, 0.5]  # the meridian, on the equator
    assert uv[1, 1:3].tolist() == [1.0, 0.0]  # the poles
    assert uv[:, 3].tolist() == [0.75, 0.5]  # a quarter turn east (object +x)


def test_triangles_interpolate_their_corners_vt():
    corners = np.array([[[0.0, 0, 0], [2, 0, 0], [0, 2, 0]], [[0.0, 0, 1], [1, 0, 1], [0, 1, 1]]])
    uv = np.array([[[0.1, 0.2], [0.9, 0.2], [0.1, 0.8]], np.full((3, 2), np.nan)])
    t = TriangleSet(corners, np.zeros(2, np.intp), uv=uv)
    points = np.array([[1.0, 0.5, 0.2], [1.0, 0.5, 0.2], [0.0, 0.0, 1.0]])
    got = t.texcoords(np.array([0, 0, 1]), points)
    np.testing.assert_allclose(got[:, 0], [0.5, 0.5], atol=1e-15)  # the hypotenuse midpoint
    np.testing.assert_allclose(got[:, 1], [0.3, 0.35], atol=1e-15)
    assert np.isnan(got[:, 2]).all()
    assert np.isnan(TriangleSet(corners, np.zeros(2, np.intp)).texcoords([0], points[:, :1])).all()


def test_kinds_without_a_mapping_get_nan_and_so_the_mean_colour():
    class Flat:  # a set of some kind that has no texcoords method
        count = 2

    world = SimpleNamespace(shapes=(Flat(),), first_ids=lambda: [0])
    uv = textures.texcoords(world, np.array([0, 1]), np.zeros((3, 2)))
    assert np.isnan(uv).all()
    image = np.zeros((2, 2, 3))
    image[0, 0, 0] = 4.0
    table = textures.TextureTable((image,), np.array([0]))
    at = SimpleNamespace(material=np.array([0, 0]), prim=np.array([0, 1]), point=np.zeros((3, 2)))
    colors = table.colors(world, at, np.zeros((3, 2)))
    assert colors.T.tolist() == [[1.0, 0.0, 0.0]] * 2


# --------------------------------------------------------------------------------------
# Scenes, against the reference tracer

COMMON = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .7 .7 .7))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Material tex (texture "checker.png") (ma .4) (ml .6) (ms .3) (msp 12) (msm .5))
(Material plain (color .2 .4 .9) (ma .4) (ml .6) (ms .2) (msp 5))
"""
# A quad with vt in both corner forms, and the same quad without any.
QUAD = (
    "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
    "f 1/1/1 2/2/1 3/3/1\nf 1/1 3/3 4/4\n"
)
SCENES = {
    # An ellipsoid (tilted and squashed) and a round sphere, both textured, and a plain one.
    "spheres": """(Sphere s (material tex)) (Sphere p (material plain))
(G g (I c cam) (I a amb) (I su sun (R -40 1 0 0) (R 30 0 1 0)) (I l lamp (T 1 2 0))
  (I e s (R 40 0 1 0) (R 25 1 0 0) (S 1 1.4 .8) (T -.7 .1 -4.5)) (I r s (R 70 0 1 0) (T .9 .3 -4))
  (I q p (S .4 .4 .4) (T .2 -.8 -3)))""",
    # A textured quad seen at an angle behind a sphere that shadows it.
    "quad": """(Include q "quad.obj" (material tex)) (Sphere p (material plain))
(G g (I c cam) (I a amb) (I su sun (R -30 1 0 0)) (I l lamp (T 0 2 -1))
  (I f q (S 1.5 1.5 1.5) (R -50 1 0 0) (R 20 0 1 0) (T 0 -.3 -5))
  (I b p (S .5 .5 .5) (T .3 0 -3.5)))""",
}


def write_scene(tmp_path: Path, name: str):
    checker(tmp_path / "checker.png")
    (tmp_path / "quad.obj").write_text(QUAD)
    path = tmp_path / f"{name}.scd"
    path.write_text(f"{COMMON}{SCENES[name]}\n(Render g)\n")
    return load_scene(path)


@pytest.mark.parametrize(("depth", "tolerance"), [(0, 1e-9), (2, 1e-6)])
@pytest.mark.parametrize("name", list(SCENES))
def test_textured_scenes_match_the_reference(tmp_path, name, depth, tolerance):
    scene = write_scene(tmp_path, name)
    image = raytracer.render(scene, size=(24, 24), spp=1, depth=depth)
    reference = render_reference(scene, size=(24, 24), spp=1, depth=depth)
    assert reference.max() > 0.3 and np.isfinite(image).all()
    diff = np.abs(image - reference).max(axis=2)
    # A sample ray through a silhouette may rightly go either way (tests of meshes check
    # those pixels move with the sample grid); the rest agree to rounding.
    assert np.mean(diff <= tolerance) >= 0.99, np.sort(diff.ravel())[-5:]
    # The texture is there: several distinct colours on the textured surfaces.
    assert len(np.unique(image.round(3).reshape(-1, 3), axis=0)) > 50


def test_float32_stays_within_2_of_255(tmp_path):
    scene = write_scene(tmp_path, "spheres")
    a = raytracer.render(scene, size=(24, 24), spp=1, depth=0)
    b = raytracer.render(scene, size=(24, 24), spp=1, depth=0, dtype=np.float32)
    assert np.mean(np.abs(a - b).max(axis=2) <= 2 / 255) >= 0.99


def globe_map(path: Path) -> None:
    """An equirectangular map: the northern half red, the southern blue; a green meridian
    band round u = 1/2 (texel columns 7-8 of 16) and a white band 45 to 90 degrees east."""
    image = np.zeros((8, 16, 3), np.uint8)
    image[:4] = (255, 0, 0)
    image[4:] = (0, 0, 255)
    image[:, 7:9] = (0, 255, 0)
    image[:, 10:12] = (255, 255, 255)
    iio.imwrite(path, image)


def test_a_world_map_wraps_an_unrotated_sphere_north_up_meridian_to_plus_z(tmp_path):
    globe_map(tmp_path / "map.png")
    text = """(Material m (texture "map.png") (ma 1))
(Sphere s (material m)) (Light a (type 0) (color 1 1 1))
(Camera c (l -.6) (r .6) (b -.6) (t .6) (n 2))
(G g (I c1 c) (I a1 a) (I s1 s (T 0 0 -4))) (Render g)"""
    scene = parse_scene(text, path=tmp_path / "globe.scd")
    image = raytracer.render(scene, size=(32, 32), spp=1, depth=0)
    # The meridian faces the camera (+z), north is up, east (object +x) is to the right.
    assert image[16, 16, 1] > 0.9 and image[16, 16, 0] < 0.1
    assert image[8, 5].tolist() == [1.0, 0.0, 0.0] and image[22, 5].tolist() == [0.0, 0.0, 1.0]
    white = (image[12:21] > 0.9).all(axis=2)  # rows about the equator
    assert white[:, 24:].any() and not white[:, :16].any()


def test_a_textured_material_without_a_colour_is_not_black(tmp_path):
    checker(tmp_path / "checker.png")
    text = """(Material m (texture "checker.png") (ma 1))
(Sphere s (material m)) (Light a (type 0) (color 1 1 1))
(Camera c (l -.2) (r .2) (b -.2) (t .2) (n 1)) (G g (I c1 c) (I a1 a) (I s1 s (T 0 0 -4)))
(Render g)"""
    scene = parse_scene(text, path=tmp_path / "s.scd")
    assert scene.definitions["m"].color == (0.0, 0.0, 0.0)
    assert scene.definitions["m"].texture == tmp_path / "checker.png"
    assert raytracer.render(scene, size=(4, 4), spp=1).min() > 0.1


def test_a_mesh_without_vt_takes_the_mean_colour_with_a_warning(tmp_path):
    image = checker(tmp_path / "checker.png")
    (tmp_path / "bare.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n")
    path = tmp_path / "s.scd"
    path.write_text(
        '(Material m (texture "checker.png") (ma 1)) (Include t "bare.obj" (material m))'
        "(Light a (type 0) (color 1 1 1)) (Camera c (l -.1) (r .1) (b -.1) (t .1) (n 1))"
        "(G g (I c1 c) (I a1 a) (I t1 t (T 0 0 -3))) (Render g)"
    )
    with pytest.warns(SceneWarning, match=r"1 of the 1 triangles of mesh 't' have no texture"):
        world = flatten(load_scene(path))
    got = raytracer.render(world, size=(2, 2), spp=1)
    np.testing.assert_allclose(got.reshape(-1, 3), [image.reshape(-1, 3).mean(axis=0)] * 4)


def test_each_file_is_read_once_and_untextured_worlds_have_no_table(tmp_path):
    checker(tmp_path / "checker.png")
    text = """(Material a (texture "checker.png")) (Material b (texture "./checker.png"))
(Material c (color 1 1 1)) (Sphere s (material a)) (Camera cam)
(G g (I c1 cam) (I s1 s)) (Render g)"""
    world = flatten(parse_scene(text, path=tmp_path / "s.scd"))
    assert len(world.textures.images) == 1 and world.textures.of_material.tolist() == [0, 0, -1]
    untextured = text.replace('(texture "checker.png")', "").replace(
        '(texture "./checker.png")', ""
    )
    plain = flatten(parse_scene(untextured, path=tmp_path / "s.scd"))
    assert plain.textures is None


def test_texture_errors_are_located(tmp_path):
    path = tmp_path / "s.scd"
    body = "(Sphere s (material m)) (Camera cam) (G g (I c1 cam) (I s1 s)) (Render g)"
    path.write_text(f'(Material m\n   (texture "gone.png"))\n{body}')
    with pytest.raises(SceneError, match=r"texture 'gone\.png' not found") as info:
        load_scene(path)
    assert info.value.where == Location(str(path), 2, 13)
    (tmp_path / "junk.png").write_bytes(b"\x89PNG but not really")
    path.write_text(f'(Material m (texture "junk.png"))\n{body}')
    with pytest.raises(SceneError, match="cannot read texture file") as info:
        raytracer.render(load_scene(path), size=(2, 2))
    assert info.value.where == Location(str(path), 1, 22)
    path.write_text(f"(Material m (texture 5))\n{body}")
    with pytest.raises(SceneError, match=r'expected a file name in double quotes, e.g. "file.png"'):
        load_scene(path)


# --------------------------------------------------------------------------------------
# The student's scene (../shared)


@pytest.fixture
def cs148_scene():
    path = MZINGER / "cs148.scd"
    if not path.is_file():
        pytest.skip(f"the student file {path} is not available")
    return load_scene(path)


@pytest.mark.shared
def test_the_globe_and_the_cube_of_cs148_render(cs148_scene):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        image = raytracer.render(cs148_scene, size=(64, 64), spp=4)
    # The globe (left, below the centre) is mostly white ocean with black land; the cube
    # (right) shows its coloured faces.
    globe = image[34:56, 6:28]
    assert (globe.max(axis=2) > 0.5).mean() > 0.3 and (globe.max(axis=2) < 0.1).mean() > 0.1
    cube = image[30:46, 40:56]
    assert len(np.unique((cube * 8).astype(int).reshape(-1, 3), axis=0)) > 8


@pytest.mark.shared
def test_cs148_matches_the_reference(cs148_scene):
    image = raytracer.render(cs148_scene, size=(20, 20), spp=1, depth=0)
    reference = render_reference(cs148_scene, size=(20, 20), spp=1, depth=0)
    assert np.mean(np.abs(image - reference).max(axis=2) <= 1e-9) >= 0.98


def test_an_image_too_large_to_hold_is_refused_before_it_is_decoded(tmp_path, monkeypatch):
    checker(tmp_path / "checker.png")
    monkeypatch.setattr(textures, "MAX_TEXTURE_PIXELS", 15)
    with pytest.raises(SceneError, match="too large: 16 pixels, and the limit is 15"):
        textures.load_image(tmp_path / "checker.png")

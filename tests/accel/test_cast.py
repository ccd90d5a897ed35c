"""raytracer.accel.cast: the public ray cast, component-major like the shading terms."""

import numpy as np
import pytest

import raytracer
from raytracer.integrator import shading
from raytracer.scene import parse_scene
from raytracer.world.model import flatten

BALL = """
(Material m (color 1 .5 .25) (ml 1))
(Sphere s (radius 2) (material m))
(Camera c)
(G g (I c1 c) (I s1 s (T 0 0 -10)))
(Render g)
"""


@pytest.fixture(scope="module")
def world():
    return flatten(parse_scene(BALL))


def test_rays_as_columns_give_hits_as_columns(world):
    hit = raytracer.cast_rays(world, [0, 0, 0], [[0, 0, 0.1], [0, 1, 0], [-1, 0, -1]])
    assert hit.t.shape == hit.prim.shape == (3,)
    assert hit.point.shape == hit.normal.shape == (3, 3)
    assert hit.prim.tolist() == [0, -1, 0]
    assert hit.t[0] == 8.0 and hit.t[1] == np.inf
    assert np.isnan(hit.point[:, 1]).all() and hit.material[1] == -1
    np.testing.assert_allclose(np.linalg.norm(hit.normal[:, [0, 2]], axis=0), 1.0)


def test_an_image_of_rays_keeps_its_shape_and_shades_as_it_is(world):
    # A (3, H, W) image of directions: every field comes back (H, W) or (3, H, W), and
    # the shading terms take it with no transposes.
    h, w = 5, 7
    y, x = np.mgrid[-0.2 : 0.2 : h * 1j, -0.2 : 0.2 : w * 1j]
    directions = np.stack([x, y, -np.ones_like(x)])
    hit = raytracer.cast_rays(world, np.zeros(3), directions)
    assert hit.t.shape == (h, w) and hit.normal.shape == (3, h, w)
    to_light = -hit.view
    cos = np.sum(hit.normal * to_light, axis=0)
    color = world.materials.color[hit.material].transpose(2, 0, 1)
    image = shading.lambert(color, cos, ml=np.ones((h, w)), intensity=np.ones((3, 1, 1)))
    assert image.shape == (3, h, w)
    # Head on, at the image centre, the lit colour is the material colour.
    np.testing.assert_allclose(image[:, h // 2, w // 2], [1.0, 0.5, 0.25])


def test_normals_face_the_ray_and_outward_says_where_they_were_flipped(world):
    inside = raytracer.cast_rays(world, [0, 0, -10], [[0], [0], [1]])
    outside = raytracer.cast_rays(world, [0, 0, 0], [[0], [0], [-1]])
    assert inside.normal[:, 0].tolist() == [0.0, 0.0, -1.0] and inside.outward[0] == -1
    assert outside.normal[:, 0].tolist() == [0.0, 0.0, 1.0] and outside.outward[0] == 1
    outward = inside.normal * inside.outward
    assert outward[:, 0].tolist() == [0.0, 0.0, 1.0]


def test_zero_directions_and_t_max(world):
    hit = raytracer.cast_rays(world, [0, 0, 0], [[0, 0], [0, 0], [0, -1]], t_max=[1.0, 5.0])
    assert hit.prim.tolist() == [-1, -1]  # a zero direction; a hit beyond t_max
    hit = raytracer.cast_rays(world, [0, 0, 0], [[0], [0], [-1]], t_max=9.0)
    assert hit.prim.tolist() == [0]


def test_rows_instead_of_columns_are_refused(world):
    with pytest.raises(ValueError, match=r"\(3, \.\.\.\)"):
        raytracer.cast_rays(world, [0, 0, 0], np.ones((4, 2)))
    with pytest.raises(ValueError, match="one point per direction"):
        raytracer.cast_rays(world, np.zeros((3, 2)), np.ones((3, 5)))

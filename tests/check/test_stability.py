"""The pixels the contract leaves undecided (raytracer/check/stability.py)."""

import numpy as np
import pytest

import raytracer
from raytracer.check import check
from raytracer.check.stability import moved_world, unstable_pixels
from raytracer.core.settings import RenderSettings
from raytracer.io.images import to_8bit

from .independent import plant

PLAIN = """(Material m (color .8 .5 .2) (ma .3) (ml .7)) (Sphere s (material m))
  (Light a (type 0) (color .3 .3 .3)) (Light p (type 2) (color 2 2 2)) (Camera c)
  (G g (I c1 c) (I a1 a) (I p1 p (T 2 3 0)) (I s1 s (T .1 0 5))) (Render g)"""


def test_moving_the_viewport_moves_every_sample_by_that_many_pixels():
    world = raytracer.flatten(raytracer.parse_scene(PLAIN))
    settings = RenderSettings(size=(20, 16), spp=1)
    image = raytracer.render(world, settings)
    moved = raytracer.render(moved_world(world, settings, 1.0, 2.0), settings)
    np.testing.assert_allclose(moved[:-2, :-1], image[2:, 1:], atol=1e-9)


def test_a_smooth_scene_has_few_undecided_pixels():
    world = raytracer.flatten(raytracer.parse_scene(PLAIN))
    settings = RenderSettings(size=(32, 32))
    unstable = unstable_pixels(world, settings, to_8bit(raytracer.render(world, settings)))
    assert unstable.mean() < 0.02


@pytest.mark.shared
def test_another_implementations_glass_passes_though_it_differs_on_undecided_pixels(
    course_scene,
):
    # The scalar reference tracer and this renderer part on a few pixels of refr1's glass,
    # where a millionth of a pixel changes the image: more than the allowance at 24x24.
    scene = raytracer.load_scene(course_scene("refr1.scd"))
    world = raytracer.flatten(scene)
    image = to_8bit(plant(scene, None, (24, 24)))
    result = check(world, image)
    assert result.difference.pixels_off_count > result.difference.allowed
    assert result.passed and result.difference.excused > 0

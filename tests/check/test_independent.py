"""The check on images it has never seen: mistakes planted in the scalar reference tracer.

tests/check/independent.py makes each catalogued mistake in another implementation of the
contract (textbook quadratics and epsilon offsets instead of this renderer's error bounds),
the way a student would in that code. The check must pass that implementation's correct
image with no mistake, and name each planted mistake first.
"""

from pathlib import Path

import pytest

import raytracer
from raytracer.check import check
from raytracer.integrator.mistakes import NAMES
from raytracer.io.images import to_8bit

from .independent import plant

SCENE = Path(__file__).parents[1] / "data" / "mistakes" / "showcase.scd"
SIZE = (24, 24)


@pytest.fixture(scope="module")
def scene():
    return raytracer.load_scene(SCENE)


@pytest.fixture(scope="module")
def world(scene):
    return raytracer.flatten(scene)


def test_another_implementations_correct_image_passes_with_no_mistake(scene, world):
    result = check(world, to_8bit(plant(scene, None, SIZE)))
    assert result.passed and result.mistakes == []


@pytest.mark.parametrize("name", NAMES)
def test_a_mistake_planted_in_another_implementation_is_named_first(scene, world, name):
    result = check(world, to_8bit(plant(scene, name, SIZE)))
    assert not result.passed
    assert result.mistakes[0].name == name

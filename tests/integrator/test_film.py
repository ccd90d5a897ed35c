"""The film: the box filter of SPEC.md section 2 and the 8-bit encoding of section 4."""

import numpy as np
import pytest

from raytracer.integrator.camera import Tile
from raytracer.integrator.film import box_reduce
from raytracer.io.images import to_8bit


def reference_box(samples, tile, k):
    """Each pixel the plain mean of its k x k sub-pixels, by explicit loops."""
    sub = samples.reshape(3, tile.height * k, tile.width * k)
    out = np.zeros((tile.height, tile.width, 3))
    for y in range(tile.height):
        for x in range(tile.width):
            block = sub[:, y * k : (y + 1) * k, x * k : (x + 1) * k]
            out[y, x] = block.reshape(3, -1).sum(axis=1) / (k * k)
    return out


@pytest.mark.parametrize("k", [1, 2, 3, 4])
@pytest.mark.parametrize("width, height", [(1, 1), (5, 3), (2, 7)])
def test_box_reduce_is_the_plain_mean_of_each_block(k, width, height):
    tile = Tile(4, 9, width, height)  # the offset must not matter
    samples = np.random.default_rng(k * 100 + width).normal(size=(3, width * height * k * k))
    got = box_reduce(samples, tile, k)
    assert got.shape == (height, width, 3) and got.dtype == np.float64
    np.testing.assert_allclose(got, reference_box(samples, tile, k), rtol=1e-14, atol=1e-15)


def test_box_reduce_by_hand():
    # One 2 x 1 tile at k = 2: sub-pixel rows [0 1 2 3] and [4 5 6 7] (flat index order).
    samples = np.stack([np.arange(8.0), 10 * np.arange(8.0), np.zeros(8)])
    got = box_reduce(samples, Tile(0, 0, 2, 1), 2)
    # Pixel 0 holds samples 0, 1, 4, 5; pixel 1 holds 2, 3, 6, 7.
    assert got[0, 0].tolist() == [2.5, 25.0, 0.0]
    assert got[0, 1].tolist() == [4.5, 45.0, 0.0]


def test_one_sample_per_pixel_is_the_pixel_itself():
    samples = np.random.default_rng(1).random((3, 12))
    got = box_reduce(samples, Tile(0, 0, 4, 3), 1)
    assert np.array_equal(got, samples.reshape(3, 3, 4).transpose(1, 2, 0))


def test_box_reduce_does_not_touch_its_input():
    samples = np.random.default_rng(2).random((3, 16))
    before = samples.copy()
    box_reduce(samples, Tile(0, 0, 2, 2), 2)
    assert np.array_equal(samples, before)


def test_to_8bit_by_hand():
    values = np.array([-1.0, 0.0, 0.51 / 255, 0.49 / 255, 0.2, 0.5, 1.0, 1.5, np.inf, -np.inf])
    # round(clip(c, 0, 1) * 255): 0.2 * 255 = 51, 0.5 * 255 = 127.5 -> 128.
    assert to_8bit(values).tolist() == [0, 0, 1, 0, 51, 128, 255, 255, 255, 0]


def test_to_8bit_turns_nan_into_black():
    assert to_8bit(np.array([np.nan, 0.5, np.nan])).tolist() == [0, 128, 0]


def test_to_8bit_is_round_of_clip_times_255():
    rng = np.random.default_rng(5)
    image = rng.uniform(-0.5, 1.5, size=(9, 7, 3))
    got = to_8bit(image)
    assert got.dtype == np.uint8 and got.shape == image.shape
    expected = np.array([round(min(max(c, 0.0), 1.0) * 255) for c in image.ravel()])
    assert np.array_equal(got.ravel(), expected)


def test_every_level_is_reachable_and_monotone():
    levels = np.arange(256) / 255.0
    assert to_8bit(levels).tolist() == list(range(256))
    ramp = np.linspace(-0.1, 1.1, 10001)
    assert np.all(np.diff(to_8bit(ramp).astype(int)) >= 0)

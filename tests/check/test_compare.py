"""Reading students' images and the pass rule (raytracer/check/compare.py)."""

import imageio.v3 as iio
import numpy as np
import pytest

from raytracer.check.compare import (
    UnusableImage,
    allowed_pixels,
    difference,
    matches,
    read_image,
)


@pytest.fixture
def rgb():
    return np.random.default_rng(0).integers(0, 256, (6, 5, 3), dtype=np.uint8)


def test_alpha_is_dropped_and_grey_repeated(tmp_path, rgb):
    iio.imwrite(tmp_path / "a.png", np.concatenate([rgb, np.full((6, 5, 1), 9, np.uint8)], 2))
    assert np.array_equal(read_image(tmp_path / "a.png")[0], rgb)
    iio.imwrite(tmp_path / "g.png", rgb[..., 0])
    grey, linear = read_image(tmp_path / "g.png")
    assert linear is None and np.array_equal(grey, np.repeat(rgb[..., :1], 3, axis=2))


def test_a_16_bit_image_is_scaled_to_8_bits(tmp_path, rgb):
    iio.imwrite(tmp_path / "g16.png", rgb[..., 0].astype(np.uint16) * 257)
    assert np.array_equal(read_image(tmp_path / "g16.png")[0][..., 0], rgb[..., 0])


def test_npy_images_keep_their_float_values(tmp_path):
    image = np.full((2, 3, 3), 1.5, np.float32)
    np.save(tmp_path / "f.npy", image)
    rgb8, linear = read_image(tmp_path / "f.npy")
    assert (rgb8 == 255).all() and np.array_equal(linear, image)
    np.save(tmp_path / "bad.npy", np.zeros((2, 3)))
    with pytest.raises(UnusableImage, match=r"\(H, W, 3\)"):
        read_image(tmp_path / "bad.npy")


def test_the_pass_rule_counts_pixels_off_by_more_than_one_level(rgb):
    other = rgb.astype(int)
    other[0, 0] += 1  # within a level: not off
    assert difference(rgb, np.clip(other, 0, 255).astype(np.uint8)).pixels_off_count == 0
    worse = np.clip(other + 2, 0, 255).astype(np.uint8)
    d = difference(rgb, worse)
    assert d.pixels_off_count == int((np.abs(worse.astype(int) - rgb).max(axis=2) > 1).sum())
    assert d.max_error == pytest.approx(np.abs(worse.astype(int) - rgb).max() / 255)
    assert allowed_pixels(30) == 4 and allowed_pixels(10_000) == 10
    assert matches(rgb, rgb) and not matches(rgb, worse)

"""The hand-written PNG and PPM encoders (image_io.py), read back by imageio's decoders."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.io.images import png_bytes, to_8bit, write_image


@settings(max_examples=40, deadline=None)
@given(height=st.integers(1, 40), width=st.integers(1, 40), seed=st.integers(0, 2**32 - 1))
def test_png_round_trips_through_a_standard_decoder(height, width, seed):
    rgb = np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)
    assert np.array_equal(iio.imread(png_bytes(rgb), extension=".png"), rgb)


def test_written_png_and_ppm_hold_the_8_bit_image(tmp_path):
    image = np.random.default_rng(1).random((9, 14, 3)) * 1.2  # some values clip
    for name in ("out.png", "out.ppm"):
        write_image(tmp_path / name, image)
        assert np.array_equal(iio.imread(tmp_path / name), to_8bit(image)), name
    assert (tmp_path / "out.ppm").read_bytes().startswith(b"P6\n14 9\n255\n")

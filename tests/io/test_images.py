"""The hand-written PNG and PPM encoders (image_io.py), read back by imageio's decoders."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.io import images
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


# --------------------------------------------------------------------------------------
# The format table: float formats read back, a toy format registered from outside


def read_pfm(path):
    """A portable float map read back: its header, then rows bottom first."""
    data = path.read_bytes()
    kind, size, scale, pixels = data.split(b"\n", 3)
    assert kind == b"PF"
    width, height = map(int, size.split())
    dtype = "<f4" if float(scale) < 0 else ">f4"
    return np.frombuffer(pixels, dtype=dtype).reshape(height, width, 3)[::-1]


def float_image():
    rng = np.random.default_rng(3)
    image = rng.uniform(-0.5, 2.5, (5, 7, 3))  # beyond [0, 1]: float formats keep it
    image[0, 0] = [0.25, 0.5, 0.75]
    return image


def test_pfm_holds_the_float_image_row_zero_at_the_top(tmp_path):
    image = float_image()
    images.write_image(tmp_path / "i.pfm", image)
    assert np.array_equal(read_pfm(tmp_path / "i.pfm"), image.astype(np.float32))


def test_exr_holds_the_float_image(tmp_path):
    openexr = pytest.importorskip("OpenEXR")
    image = float_image()
    images.write_image(tmp_path / "i.exr", image)
    with openexr.File(str(tmp_path / "i.exr")) as exr:
        got = exr.channels()["RGB"].pixels
    assert np.array_equal(got, image.astype(np.float32))


def test_exr_without_its_package_is_refused_before_rendering(tmp_path, monkeypatch):
    monkeypatch.setattr(images, "_importable", lambda module: False)
    with pytest.raises(ValueError, match=r"pip install 'raytracer\[exr\]'"):
        images.check_output_path(tmp_path / "i.exr")


def test_a_format_registered_from_outside_is_written_and_listed(tmp_path, monkeypatch):
    monkeypatch.setattr(images, "_FORMATS", dict(images._FORMATS))

    def write_mean(f, image):  # a toy format: the image's mean colour as text
        f.write(" ".join(f"{c:.3f}" for c in image.reshape(-1, 3).mean(axis=0)).encode())

    images.register(images.ImageFormat("MEAN", (".mean",), write_mean, "float"))
    images.write_image(tmp_path / "i.mean", np.full((2, 2, 3), 0.5))
    assert (tmp_path / "i.mean").read_text() == "0.500 0.500 0.500"
    assert ".mean" in images.describe_formats()
    from raytracer.cli.main import build_parser

    assert ".mean" in build_parser().format_help()
    with pytest.raises(ValueError, match=r"use one of .*\.mean"):
        images.check_output_path(tmp_path / "i.nope")

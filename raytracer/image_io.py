"""Writing images: 8-bit PNG, JPEG and PPM, or the float image as ``.npy``.

The format follows the file name's extension (SPEC.md section 4). Files are
written to a temporary file beside the target and renamed over it only when
complete, so a failed or interrupted render never leaves a half-written file
and never clobbers an existing one.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from raytracer.errors import RenderWarning
from raytracer.film import to_8bit

FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".ppm": "PPM", ".npy": "NPY"}


def check_output_path(path: str | Path) -> str:
    """The format for ``path``; ValueError if the extension or the folder is wrong.

    Called before rendering, so that a typo costs nothing.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        known = ", ".join(sorted(FORMATS))
        raise ValueError(f"cannot tell the image format of '{path}': use one of {known}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"cannot write '{path}': folder '{folder}' does not exist")
    if path.is_dir():
        raise ValueError(f"cannot write '{path}': it is a folder")
    return FORMATS[suffix]


def prepare_writer(path: str | Path) -> None:
    """Import what writing ``path`` will need, so that the write itself is quick.

    Writes a 1x1 image of the same format to memory: the first write through
    imageio imports Pillow and picks a plugin, which costs about 30 ms once.
    """
    import io

    import imageio.v3 as iio

    iio.imwrite(io.BytesIO(), np.zeros((1, 1, 3), np.uint8), extension=Path(path).suffix.lower())


def write_image(path: str | Path, image: NDArray) -> None:
    """Write an ``(H, W, 3)`` linear-colour image, atomically.

    Parameters
    ----------
    path : str or Path
        Ends in ``.png``, ``.jpg``/``.jpeg``, ``.ppm`` (8-bit, no gamma) or ``.npy``
        (float32, not clipped, row 0 at the top).
    image : (H, W, 3) float
    """
    fmt = check_output_path(path)
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=folder)
    try:
        # mkstemp makes the file private (0600); give it the mode any new file gets.
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            if fmt == "NPY":
                np.save(f, _as_float32(image))
            else:
                import imageio.v3 as iio  # only when writing 8-bit files

                options = {}
                if fmt == "PNG":
                    # zlib level 1: renders compress about as well as at the default
                    # 6 (0.1% larger here) in half the time.
                    options["compress_level"] = 1
                iio.imwrite(f, to_8bit(image), extension=path.suffix.lower(), **options)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _as_float32(image: NDArray) -> NDArray:
    """float32 for ``.npy``; values beyond float32's range are capped, with a warning."""
    limit = np.finfo(np.float32).max
    if np.any(np.abs(image) > limit):
        warnings.warn(
            "some pixel values exceed float32's range and were capped at ±3.4e38",
            RenderWarning,
            stacklevel=3,
        )
        image = np.clip(image, -limit, limit)
    return image.astype(np.float32)

"""Writing images: 8-bit PNG, JPEG and PPM, or the float image as ``.npy``, ``.pfm``, ``.exr``.

The format follows the file name's extension (docs/contract.md section 4), looked up
in a table of :class:`ImageFormat` entries, one per format, each with its writer; a
new format is one :func:`register` call (the command line's help and the error for
an unknown extension are made from the table). Files are
written to a temporary file beside the target and renamed over it only when
complete (:class:`raytracer.io.outputs.Outputs`), so a failed or interrupted render
never leaves a half-written file and never clobbers an existing one.
"""

from __future__ import annotations

import os
import struct
import sys
import warnings
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import RenderWarning
from raytracer.io.files import short_name
from raytracer.io.outputs import NAME_MAX, Outputs

# The widest and tallest image of the animation formats (a GIF's sides are 16-bit
# numbers); an image format's own is its ImageFormat.max_side.
MAX_SIDES = {"GIF": 65_535}


@dataclass(frozen=True)
class ImageFormat:
    """One image file format: its extensions and how an image is written in it.

    Attributes
    ----------
    name : str
        What messages call it (``"PNG"``).
    suffixes : tuple of str
        Its file name extensions, lower case with the dot (``(".jpg", ".jpeg")``).
    write : callable
        ``write(file, image)``: the ``(H, W, 3)`` float linear-colour image to an
        open binary file.
    kind : str
        What it holds, for the help: ``"8-bit"`` (``round(clip(c, 0, 1) * 255)``,
        linear, as the course did) or ``"float"`` (float32, not clipped).
    max_side : int or None
        The widest and tallest image it holds (None: more than ``--size`` allows).
    requires : (str, str) or None
        ``(module, extra)``: a module the writer imports that an optional extra
        provides (``pip install 'raytracer[extra]'``), checked before rendering;
        None: always available.
    """

    name: str
    suffixes: tuple[str, ...]
    write: Callable[[BinaryIO, NDArray], None]
    kind: str
    max_side: int | None = None
    requires: tuple[str, str] | None = None


_FORMATS: dict[str, ImageFormat] = {}


def register(fmt: ImageFormat) -> None:
    """Add an image format to the table, under each of its extensions."""
    for suffix in fmt.suffixes:
        _FORMATS[suffix.lower()] = fmt


def formats() -> list[ImageFormat]:
    """The registered formats, each once, in the order they were registered."""
    return list(dict.fromkeys(_FORMATS.values()))


def describe_formats() -> str:
    """The formats for the command line's help: ``.png, .jpg/.jpeg, ... (8-bit ...); ...``."""
    groups = {"8-bit": "8-bit, linear, clipped", "float": "float32, not clipped"}
    parts = []
    for kind, what in groups.items():
        names = ["/".join(f.suffixes) for f in formats() if f.kind == kind]
        if names:
            parts.append(f"{', '.join(names)} ({what})")
    return "; ".join(parts)


def to_8bit(image: NDArray) -> NDArray:
    """Quantise linear colour to 8 bits: ``round(clip(c, 0, 1) * 255)``.

    NaN (which the renderer never produces) would become 0 rather than garbage.

    Examples
    --------
    >>> to_8bit(np.array([-1.0, 0.5, 2.0])).tolist()
    [0, 128, 255]
    """
    clipped = np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0)
    return np.rint(clipped * 255.0).astype(np.uint8)


def check_output_path(path: str | Path, size: tuple[int, int] | None = None) -> str:
    """The format for ``path``; ValueError if the extension or the folder is wrong.

    Called before rendering, so that a typo costs nothing; with ``size``
    (``(width, height)``), an image too wide or tall for the format is refused too.
    """
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        known = ", ".join(sorted(_FORMATS))
        raise ValueError(f"cannot tell the image format of '{path}': use one of {known}")
    if fmt.requires is not None and not _importable(fmt.requires[0]):
        module, extra = fmt.requires
        raise ValueError(
            f"cannot write '{path}': {fmt.name} images need the '{module}' package"
            f" (pip install 'raytracer[{extra}]')"
        )
    name_bytes = len(os.fsencode(path.name))
    if name_bytes > NAME_MAX:
        raise ValueError(
            f"cannot write '{short_name(str(path))}': its name is {name_bytes:,} bytes long, and"
            f" a file name may have at most {NAME_MAX}"
        )
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"cannot write '{path}': folder '{folder}' does not exist")
    if path.is_dir():
        raise ValueError(f"cannot write '{path}': it is a folder")
    check_sides(path, fmt.name, size, fmt.max_side)
    return fmt.name


def _importable(module: str) -> bool:
    import importlib.util

    return module in sys.modules or importlib.util.find_spec(module) is not None


def check_sides(
    path: str | Path, fmt: str, size: tuple[int, int] | None, most: int | None = None
) -> None:
    """ValueError, naming --size, if ``fmt`` cannot hold an image of ``size`` (None: any).

    ``most`` is the format's largest side (by default that of :data:`MAX_SIDES`).
    """
    most = MAX_SIDES.get(fmt) if most is None else most
    if size is not None and most is not None and max(size) > most:
        raise ValueError(
            f"cannot write '{path}': a {fmt} image is at most {most:,} pixels wide and tall,"
            f" and --size is {size[0]}x{size[1]}; choose a smaller --size or write a .png"
        )


def prepare_writer(path: str | Path) -> None:
    """Import what writing ``path`` will need, so that the write itself is quick.

    Writes a 1x1 image of the same format to memory: the first write through
    imageio imports Pillow and picks a plugin, a cost paid once.
    """
    import io

    import imageio.v3 as iio

    iio.imwrite(io.BytesIO(), np.zeros((1, 1, 3), np.uint8), extension=Path(path).suffix.lower())


def write_image(path: str | Path, image: NDArray, *, outputs: Outputs | None = None) -> None:
    """Write an ``(H, W, 3)`` linear-colour image, atomically.

    Parameters
    ----------
    path : str or Path
        Its extension picks the format (:func:`formats`): ``.png``, ``.jpg``/``.jpeg``,
        ``.ppm`` (8-bit, no gamma), ``.npy``, ``.pfm``, ``.exr`` (float32, not
        clipped). A symbolic link is written through: the file it leads to is replaced.
    image : (H, W, 3) float
    outputs : Outputs or None
        Stage the file there, to be renamed into place with the others at its
        :meth:`~raytracer.io.outputs.Outputs.commit`; None writes it now.
    """
    check_output_path(path)
    path = Path(path)
    if outputs is None:
        with Outputs() as single:
            write_image(path, image, outputs=single)
            single.commit()
        return
    with outputs.open(path) as f:
        try:
            _FORMATS[path.suffix.lower()].write(f, image)
        except (OSError, ValueError, TypeError) as error:  # the encoder's own refusal
            raise ValueError(f"cannot write '{path}': the encoder says {error}") from None


def png_bytes(rgb: NDArray) -> bytes:
    """An 8-bit RGB PNG file (ISO/IEC 15948): signature, header, one data chunk, end.

    Every scanline uses the *Up* filter (each byte minus the one above it), which
    suits renders' smooth gradients, and zlib at level 1. Written here rather
    than through imageio: importing imageio and Pillow is a noticeable share of
    a small render's whole run, and this is a few lines of the standard library,
    quicker than Pillow's encoder and about as small at level 1 (see
    docs/performance.md).

    Parameters
    ----------
    rgb : (H, W, 3) uint8

    Returns
    -------
    bytes

    Examples
    --------
    >>> png_bytes(np.zeros((1, 1, 3), np.uint8))[1:4]
    b'PNG'
    """
    height, width, _ = rgb.shape
    flat = rgb.reshape(height, 3 * width)
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 2  # filter type Up; the row above the first counts as zeros
    rows[:1, 1:] = flat[:1]
    np.subtract(flat[1:], flat[:-1], out=rows[1:, 1:])  # modulo 256, as PNG wants

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return b"".join(
        [
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", header),
            chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)),
            chunk(b"IEND", b""),
        ]
    )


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


# --------------------------------------------------------------------------------------
# The built-in formats


def _write_png(f: BinaryIO, image: NDArray) -> None:
    f.write(png_bytes(to_8bit(image)))


def _write_ppm(f: BinaryIO, image: NDArray) -> None:
    rgb = to_8bit(image)
    f.write(b"P6\n%d %d\n255\n" % (rgb.shape[1], rgb.shape[0]) + rgb.tobytes())


def _write_jpeg(f: BinaryIO, image: NDArray) -> None:
    import imageio.v3 as iio  # only for JPEG, which needs an encoder

    iio.imwrite(f, to_8bit(image), extension=".jpg")


def _write_npy(f: BinaryIO, image: NDArray) -> None:
    np.save(f, _as_float32(image))


def _write_pfm(f: BinaryIO, image: NDArray) -> None:
    """Portable float map: ``PF``, the size, ``-1.0`` (little-endian), rows bottom first."""
    rgb = _as_float32(image)
    f.write(b"PF\n%d %d\n-1.0\n" % (rgb.shape[1], rgb.shape[0]))
    f.write(np.ascontiguousarray(rgb[::-1], dtype="<f4").tobytes())


def _write_exr(f: BinaryIO, image: NDArray) -> None:
    """OpenEXR through the Academy Software Foundation's ``OpenEXR`` package (float32 RGB)."""
    import tempfile

    import OpenEXR

    rgb = np.ascontiguousarray(_as_float32(image))
    # The library writes to a path: a private temporary file, copied into the staged one.
    with tempfile.TemporaryDirectory() as folder:
        name = os.path.join(folder, "image.exr")
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, {"RGB": rgb}) as exr:
            exr.write(name)
        with open(name, "rb") as written:
            f.write(written.read())


for _format in (
    ImageFormat("PNG", (".png",), _write_png, "8-bit"),
    # libjpeg's JPEG_MAX_DIMENSION
    ImageFormat("JPEG", (".jpg", ".jpeg"), _write_jpeg, "8-bit", max_side=65_500),
    ImageFormat("PPM", (".ppm",), _write_ppm, "8-bit"),
    ImageFormat("NPY", (".npy",), _write_npy, "float"),
    ImageFormat("PFM", (".pfm",), _write_pfm, "float"),
    ImageFormat("EXR", (".exr",), _write_exr, "float", requires=("OpenEXR", "exr")),
):
    register(_format)

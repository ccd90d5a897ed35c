"""Image textures: the colour C of a hit looked up in a picture (docs/textures.md).

A material with ``(texture "file.png")`` (or an MTL material with ``map_Kd``)
takes its object colour C (docs/contract.md section 3) from an image instead of
``(color r g b)``: wherever C appears in the Phong sum (the ambient and
Lambertian terms, and the specular colour's ``msm`` share) the image's colour at
the hit is used.

* Images are read with Pillow (PNG, JPEG, BMP and what else it reads), once
  per file however many materials name it, as float64 in [0, 1]: 8-bit values
  over 255 (16-bit grey over 65535), taken as linear colour as the output is
  (docs/contract.md section 4: no sRGB decoding either way). Grey images give
  grey colours; palettes, CMYK and YCbCr go through Pillow's conversion to RGB;
  an alpha channel is dropped; an animation gives its first frame, the only one
  decoded. The size in each file's header is checked against one budget of
  texels for the whole scene (:class:`TextureBudget`) before it is decoded.
* Texture coordinates ``(u, v)`` come from the kind of primitive hit
  (:class:`~raytracer.shapes.base.TextureMapped`): a mesh interpolates its OBJ's
  ``vt`` coordinates with the hit's barycentrics, a sphere maps longitude and
  latitude in its object space. A kind without a mapping, and a triangle whose
  corners have no ``vt``, take the texture's mean colour.
* Lookup is bilinear between the four texels round ``(u, v)``. Texel ``(i, j)``
  (column i from the left, row j from the top) has its centre at
  ``u = (i + 0.5) / W``, ``v = 1 - (j + 0.5) / H``: ``v = 1`` is the top of the
  image (row 0) and ``v = 0`` the bottom, as in OBJ files. Coordinates wrap:
  the image repeats with period 1 in u and in v, so ``u = 1.25`` reads as 0.25,
  and between the last column and the first (or the last row and the first)
  the lookup blends the two.

:func:`table` builds a world's :class:`TextureTable` when it is flattened; it
is None for a world without textures, and the integrator then does nothing
more than test that (scenes without textures render exactly as before).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError

if TYPE_CHECKING:
    from raytracer.core.hits import SurfaceHits
    from raytracer.shapes.base import ShapeSet


class PrimitiveKinds(Protocol):
    """What texture look-ups read of a world (:class:`raytracer.world.model.World`)."""

    shapes: tuple[ShapeSet, ...]

    def first_ids(self) -> list[int]:
        """The global id of each kind's first primitive."""
        ...


__all__ = [
    "MAX_TEXTURE_PIXELS",
    "TextureBudget",
    "TextureTable",
    "as_float",
    "bilinear",
    "load_image",
    "table",
]

# The most texels the textures of one scene may hold together: kept as their 8 bits,
# 3 bytes each, 96 MiB (16-bit grey 192 MiB; float TIFFs 768 MiB); decoding one
# takes about 11 bytes a texel more for a moment.
# The largest maps students used have 8.5 million; four of those fit.
MAX_TEXTURE_PIXELS = 32 * 2**20

# How each Pillow mode becomes RGB (docs/textures.md, "Reading images"): "convert"
# through Pillow's own conversion (palettes looked up, CMYK and YCbCr turned into
# RGB, grey tripled, alpha dropped); "scale" as numbers divided by the largest value
# of their type; "clip" as floats clipped to [0, 1]. Any other mode is refused.
_MODES = {
    **dict.fromkeys(
        ("1", "L", "LA", "La", "P", "PA", "RGB", "RGBA", "RGBa", "RGBX", "CMYK", "YCbCr"),
        "convert",
    ),
    **dict.fromkeys(("I;16", "I;16L", "I;16B", "I;16N"), "scale"),
    "F": "clip",
}


@dataclass
class TextureBudget:
    """The texels the textures of one scene may still take (:data:`MAX_TEXTURE_PIXELS`).

    Attributes
    ----------
    left : int
        Texels not yet taken.
    files : int
        Textures read so far.
    """

    left: int = field(default_factory=lambda: MAX_TEXTURE_PIXELS)
    files: int = 0


def load_image(
    path: str | Path,
    *,
    where: Location | None = None,
    budget: TextureBudget | None = None,
    compact: bool = False,
) -> NDArray:
    """Read an image file as linear colour.

    Parameters
    ----------
    path : str or Path
        A PNG, JPEG, BMP or other file Pillow reads.
    where : Location or None
        Where the file is named (the ``(texture ...)`` sub-command, or an MTL
        ``map_Kd`` line): a file that is missing or cannot be decoded is
        reported there.
    budget : TextureBudget or None
        The texels the scene's textures may still take; this image's are taken
        from it (None: a budget of its own, :data:`MAX_TEXTURE_PIXELS`).
    compact : bool
        Keep 8- and 16-bit texels as they are (uint8 or uint16, 3 or 6 bytes a
        texel instead of 24), to be read through :func:`as_float`, which gives
        exactly the values returned without it.

    Returns
    -------
    (H, W, 3) float64
        Values in [0, 1], row 0 at the top; C-contiguous. The first frame of an
        animation (GIF, APNG). With ``compact``, uint8 or uint16 for such files.

    Raises
    ------
    SceneError
        The file is missing, unreadable, not an image, holds no pixels, holds more
        texels than the budget has left (told from its header, before it is
        decoded), or its pixels are of a kind not read (32-bit integers, ...).
    """
    import io
    import warnings

    from PIL import Image

    from raytracer.core.limits import MAX_INCLUDE_BYTES
    from raytracer.io.files import read_regular

    budget = TextureBudget() if budget is None else budget
    # Read as bytes (a regular file of bounded size), then decoded from memory.
    raw = read_regular(path, limit=MAX_INCLUDE_BYTES, what="texture file", where=where)
    try:
        with warnings.catch_warnings():
            # Pillow's own guard warns from 89 million pixels; the budget below is lower.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(io.BytesIO(raw))  # the header only: nothing decoded yet
        width, height = image.size
        _check_budget(path, width * height, budget, where)
        kind = _MODES.get(image.mode)
        if kind is None:
            raise SceneError(
                f"texture file '{path}' has pixels of a kind not read (Pillow mode "
                f"{image.mode!r}); save it as 8-bit RGB, or 8- or 16-bit grey",
                where,
            )
        # Only the first frame of an animation is decoded (the one open now).
        if kind == "convert":
            image = image.convert("RGB")
        data = np.asarray(image)
        del image
    except SceneError:
        raise
    except Image.DecompressionBombError:
        raise SceneError(
            f"texture file '{path}' is too large: its header declares more than "
            f"{2 * Image.MAX_IMAGE_PIXELS:,} pixels, and the limit is {budget.left:,}"
            " (docs/security.md); scale it down",
            where,
        ) from None
    except Exception as error:  # Pillow raises many kinds for undecodable files
        lines = str(error).splitlines()
        reason = getattr(error, "strerror", None) or (lines[0] if lines else type(error).__name__)
        raise SceneError(f"cannot read texture file '{path}': {reason}", where) from None
    budget.left -= width * height
    budget.files += 1
    return _as_rgb(data, path, where, compact=compact)


def as_float(texels: NDArray) -> NDArray:
    """Texels as float64 in [0, 1]: unsigned integers over their largest value, floats as they are.

    Examples
    --------
    >>> as_float(np.array([0, 51, 255], np.uint8)).tolist()
    [0.0, 0.2, 1.0]
    """
    if texels.dtype.kind == "u":
        return texels / float(np.iinfo(texels.dtype).max)
    return np.asarray(texels, dtype=np.float64)


def _check_budget(path, pixels: int, budget: TextureBudget, where) -> None:
    """Refuse an image whose texels the budget cannot take, before it is decoded."""
    if pixels <= budget.left:
        return
    if budget.files == 0:
        taken = ""
    else:
        taken = f" for the scene's textures together, {budget.left:,} left after {budget.files}"
        taken += " other(s)" if budget.files > 1 else " other"
    raise SceneError(
        f"texture file '{path}' is too large: {pixels:,} pixels, and the limit is"
        f" {MAX_TEXTURE_PIXELS if budget.files else budget.left:,}{taken} (docs/security.md);"
        " scale it down",
        where,
    )


def _as_rgb(data: NDArray, path, where, *, compact: bool = False) -> NDArray:
    """An image array Pillow gives (``(H, W)`` or ``(H, W, 3)``) as ``(H, W, 3)`` float64.

    With ``compact``, unsigned integers stay as they are (:func:`as_float` reads them).
    """
    if data.ndim == 2:
        data = data[:, :, None]
    if data.ndim != 3 or data.shape[2] not in (1, 3) or 0 in data.shape:
        raise SceneError(
            f"texture file '{path}' is not an image of pixels (array of shape {data.shape})",
            where,
        )
    # Grey becomes three equal channels.
    rgb = data[:, :, [0, 0, 0]] if data.shape[2] == 1 else data
    if compact and rgb.dtype.kind == "u":
        return np.ascontiguousarray(rgb)
    out = np.ascontiguousarray(rgb, dtype=np.float64)
    if rgb.dtype.kind == "u":
        out /= float(np.iinfo(rgb.dtype).max)  # 0 .. max is 0 .. 1 already
    elif rgb.dtype.kind != "b":
        np.nan_to_num(out, copy=False)
        np.clip(out, 0.0, 1.0, out=out)
    return out


def bilinear(image: NDArray, u: NDArray, v: NDArray) -> NDArray:
    """Bilinear lookup of an image at texture coordinates, wrapping (see the module notes).

    Parameters
    ----------
    image : (H, W, 3) float, uint8 or uint16
        Row 0 at the top; integers are read through :func:`as_float`.
    u, v : (N,) float
        Texture coordinates; every value is finite.

    Returns
    -------
    (3, N) float64
        The colour at each ``(u, v)``.

    Notes
    -----
    With ``x = u W - 1/2`` and ``y = (1 - v) H - 1/2`` (texel centres at whole
    numbers), ``i = floor(x)``, ``j = floor(y)``, ``a = x - i``, ``b = y - j``,
    the colour is ``(1-a)(1-b) T[j, i] + a(1-b) T[j, i+1] + (1-a) b T[j+1, i]
    + a b T[j+1, i+1]``, indices taken modulo the image size.

    Examples
    --------
    >>> image = np.zeros((2, 2, 3))
    >>> image[0, 0] = 1.0  # the top-left texel, centred at (0.25, 0.75)
    >>> bilinear(image, np.array([0.25, 0.5, 0.75]), np.array([0.75, 0.75, 0.25]))[0].tolist()
    [1.0, 0.5, 0.0]
    """
    height, width = image.shape[:2]
    x = np.asarray(u, dtype=np.float64) * width - 0.5
    y = (1.0 - np.asarray(v, dtype=np.float64)) * height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    a, b = x - x0, y - y0
    # np.mod of floats is exact, and its result lies in [0, size): a valid index.
    i0 = np.mod(x0, width).astype(np.intp)
    j0 = np.mod(y0, height).astype(np.intp)
    i1 = i0 + 1
    i1[i1 == width] = 0
    j1 = j0 + 1
    j1[j1 == height] = 0
    flat = image.reshape(-1, 3)

    def texel(index: NDArray) -> NDArray:
        return as_float(flat[index])  # the same float64 values as a float image's

    top = (1 - a)[:, None] * texel(j0 * width + i0) + a[:, None] * texel(j0 * width + i1)
    bottom = (1 - a)[:, None] * texel(j1 * width + i0) + a[:, None] * texel(j1 * width + i1)
    return ((1 - b)[:, None] * top + b[:, None] * bottom).T


@dataclass(frozen=True)
class TextureTable:
    """The textures of a world, and which material uses which.

    Attributes
    ----------
    images : tuple of (H, W, 3) uint8, uint16 or float64
        Each texture file once, its texels as read (:func:`as_float` gives their
        values in [0, 1]).
    of_material : (M,) intp
        The texture of each material id, ``-1`` for an untextured material.
    paths : tuple of Path
        The file each image was read from.
    """

    images: tuple[NDArray, ...]
    of_material: NDArray
    paths: tuple[Path, ...] = ()
    # Worked out when first needed: most hits have texture coordinates.
    _means: dict = field(default_factory=dict, compare=False, repr=False)

    def mean(self, k: int) -> NDArray:
        """The plain mean of texture ``k``'s texels, ``(3,)``: the colour of unmapped hits."""
        if k not in self._means:
            self._means[k] = as_float(self.images[k]).reshape(-1, 3).mean(axis=0)
        return self._means[k]

    def colors(self, world: PrimitiveKinds, at: SurfaceHits, color: NDArray) -> NDArray:
        """The object colour C of each hit: ``color`` with textured hits' replaced.

        Parameters
        ----------
        world : PrimitiveKinds
            The world the hits are in (its kinds map points to texture coordinates).
        at : SurfaceHits
        color : (3, N) float
            Each hit's material colour.

        Returns
        -------
        (3, N) float
            In ``color``'s dtype; ``color`` itself when no hit is on a textured material.
        """
        texture = self.of_material[at.material]
        hit = np.flatnonzero(texture >= 0)
        if not hit.size:
            return color
        uv = texcoords(world, at.prim[hit], at.point[:, hit])
        out = color.copy()
        texture = texture[hit]
        for k in np.unique(texture):
            mine = np.flatnonzero(texture == k)
            values = np.empty((3, mine.size))
            u, v = uv[0, mine], uv[1, mine]
            mapped = np.isfinite(u) & np.isfinite(v)
            if not mapped.all():
                values[:, ~mapped] = self.mean(int(k))[:, None]
            if mapped.any():
                values[:, mapped] = bilinear(self.images[k], u[mapped], v[mapped])
            out[:, hit[mine]] = values
        return out


def texcoords(world: PrimitiveKinds, prim: NDArray, points: NDArray) -> NDArray:
    """Texture coordinates of hits by global primitive id, ``(2, N)``; NaN where unmapped.

    Each kind's set answers for its own primitives when it implements
    :class:`~raytracer.shapes.base.TextureMapped`; the others' hits stay NaN.
    """
    from raytracer.shapes.base import TextureMapped

    uv = np.full((2, prim.size), np.nan)
    for first, shapes in zip(world.first_ids(), world.shapes, strict=True):
        if not isinstance(shapes, TextureMapped):
            continue
        mine = np.flatnonzero((prim >= first) & (prim < first + shapes.count))
        if mine.size:
            uv[:, mine] = shapes.texcoords(prim[mine] - first, points[:, mine])
    return uv


def table(materials: Sequence) -> TextureTable | None:
    """The textures the materials name, each file read once; None if none has one.

    Parameters
    ----------
    materials : sequence of raytracer.scene.model.Material
        In material-id order. A material's ``texture`` (a path, or None) and
        ``texture_where`` (where the file is named) are read.

    Raises
    ------
    SceneError
        A texture file is missing or unreadable, at the place that names it.
    """
    of_material = np.full(len(materials), -1, dtype=np.intp)
    seen: dict[str, int] = {}
    images: list[NDArray] = []
    paths: list[Path] = []
    budget = TextureBudget()  # one for the whole scene
    for i, material in enumerate(materials):
        path = getattr(material, "texture", None)
        if path is None:
            continue
        key = _file_key(Path(path))
        if key not in seen:
            seen[key] = len(images)
            where = getattr(material, "texture_where", None)
            images.append(load_image(path, where=where, budget=budget, compact=True))
            paths.append(Path(path))
        of_material[i] = seen[key]
    if not images:
        return None
    return TextureTable(tuple(images), of_material, tuple(paths))


def _file_key(path: Path) -> str:
    """One key per file, however its path is spelled (``a/../b.png`` and ``b.png``)."""
    try:
        return str(path.resolve())
    except (OSError, RuntimeError):
        return str(path)

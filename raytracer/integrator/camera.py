"""Camera rays through the four-corner viewport (docs/contract.md section 2).

Pixel ``(x, y)`` of a ``W x H`` image, with ``k x k`` samples, has sample
``(i, j)`` at

    u = (x + (i + 0.5) / k) / W,    v = 1 - (y + (j + 0.5) / k) / H

on the viewport ``P(u, v) = (1-u)[(1-v) LL + v UL] + u[(1-v) LR + v UR]``; its
ray leaves the eye towards P. With jitter, ``0.5`` becomes a uniform random
number per sample, a function of the seed and the sample's place in the image.

A tile's samples are laid out as a sub-pixel image of ``(h k) x (w k)``; the
*sample index* of a ray is its flat position in that image, which is what the
film reduces (:mod:`raytracer.integrator.film`). Rays are generated in blocks of
``BLOCK x BLOCK`` sub-pixels rather than row by row, so that consecutive rays
are neighbours on screen: the BVH traverses runs of consecutive rays as packets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core import sampling, vecmath
from raytracer.world.model import CameraRig

BLOCK = 8


@dataclass(frozen=True)
class Tile:
    """A rectangle of pixels: columns ``x0 .. x0 + width``, rows ``y0 .. y0 + height``."""

    x0: int
    y0: int
    width: int
    height: int

    @property
    def pixels(self) -> int:
        """Number of pixels."""
        return self.width * self.height


def block_order(rows: int, cols: int, block: int = BLOCK) -> NDArray:
    """Flat indices of a ``rows x cols`` grid, block by block, each block row-major.

    Examples
    --------
    >>> block_order(2, 4, block=2).tolist()
    [0, 1, 4, 5, 2, 3, 6, 7]
    """
    # Pad the grid to whole blocks, read it block by block, drop the padding.
    padded_rows, padded_cols = -(-rows // block) * block, -(-cols // block) * block
    grid = np.full((padded_rows, padded_cols), -1, dtype=np.intp)
    grid[:rows, :cols] = np.arange(rows * cols).reshape(rows, cols)
    blocks = grid.reshape(padded_rows // block, block, padded_cols // block, block)
    order = blocks.transpose(0, 2, 1, 3).ravel()
    return order[order >= 0]


def camera_rays(
    rig: CameraRig,
    tile: Tile,
    image_size: tuple[int, int],
    k: int,
    *,
    dtype=np.float64,
    jitter_seed: int | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """The primary rays of every sample of every pixel of a tile.

    Parameters
    ----------
    rig : CameraRig
        Eye and viewport corners.
    tile : Tile
        Which pixels.
    image_size : (int, int)
        ``(W, H)`` of the whole image.
    k : int
        Samples per pixel edge (``k * k`` per pixel).
    dtype : numpy dtype
        Of the returned arrays.
    jitter_seed : int or None
        Jitter the samples inside their grid cells, with offsets drawn from this
        seed and each sample's place in the whole image (so any tiling gives the
        same rays, :mod:`raytracer.core.sampling`); None for the regular grid of docs/contract.md.

    Returns
    -------
    origin : (3, 1) float
        The eye, shared by every ray.
    direction : (3, N) float
        Unit directions, ``N = tile.pixels * k * k``; zero where the viewport
        point coincides with the eye.
    sample : (N,) intp
        Each ray's flat index in the tile's ``(height k) x (width k)`` sub-pixels.

    Examples
    --------
    >>> from raytracer.world.model import CameraRig
    >>> rig = CameraRig(np.zeros(3), *(np.array(c, float) for c in
    ...     [(-1, -1, -1), (1, -1, -1), (-1, 1, -1), (1, 1, -1)]))
    >>> o, d, s = camera_rays(rig, Tile(0, 0, 1, 1), (1, 1), 1)
    >>> d.ravel().tolist(), s.tolist()
    ([0.0, 0.0, -1.0], [0])
    """
    width, height = image_size
    sub_rows, sub_cols = tile.height * k, tile.width * k
    sample = block_order(sub_rows, sub_cols)
    row, col = np.divmod(sample, sub_cols)
    if jitter_seed is None:
        # u depends on the sub-pixel column only and v on the row: compute them
        # once per column and row, then look them up per sample.
        x, i = np.divmod(np.arange(sub_cols), k)
        y, j = np.divmod(np.arange(sub_rows), k)
        u = ((tile.x0 + x + (i + 0.5) / k) / width).take(col)
        v = (1.0 - (tile.y0 + y + (j + 0.5) / k) / height).take(row)
    else:
        y, j = np.divmod(row, k)
        x, i = np.divmod(col, k)
        # The sample's flat index among all W k x H k sub-pixels of the image.
        index = ((tile.y0 + y) * k + j) * (width * k) + (tile.x0 + x) * k + i
        u = (tile.x0 + x + (i + sampling.uniform(jitter_seed, 0, index)) / k) / width
        v = 1.0 - (tile.y0 + y + (j + sampling.uniform(jitter_seed, 1, index)) / k) / height

    # P(u, v) - e, with the bilinear form of docs/contract.md rewritten around the lower left
    # corner: LL + u (LR - LL) + v (UL - LL) + u v (LL - LR - UL + UR), whose last
    # term vanishes for the usual parallelogram viewport. Computed in float64
    # whatever the render precision.
    ll, lr, ul, ur, eye = (
        np.asarray(c, dtype=np.float64)
        for c in (rig.lower_left, rig.lower_right, rig.upper_left, rig.upper_right, rig.eye)
    )
    along_u, along_v, twist = lr - ll, ul - ll, ll - lr - ul + ur
    offset = np.empty((3, len(sample)))
    for axis in range(3):
        component = offset[axis]
        np.multiply(u, along_u[axis], out=component)
        component += v * along_v[axis]
        component += ll[axis] - eye[axis]
        if twist[axis] != 0:
            component += u * v * twist[axis]
    direction, _ = vecmath.safe_normalize(offset)
    eye = eye[:, None]
    return eye.astype(dtype), direction.astype(dtype), sample

"""The film: a tile's samples to pixels (box filter).

A tile's samples form a sub-pixel image of ``(h k) x (w k)``; each pixel is the
plain mean of its ``k x k`` block (docs/contract.md section 2). Encoding to 8 bits
is the output's concern: :func:`raytracer.io.images.to_8bit`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.integrator.camera import Tile


def box_reduce(samples: NDArray, tile: Tile, k: int) -> NDArray:
    """Average each pixel's ``k x k`` samples.

    Parameters
    ----------
    samples : (3, tile.height * k * tile.width * k) float
        Sample colours by sample index (flat sub-pixel position).
    tile : Tile
    k : int
        Samples per pixel edge.

    Returns
    -------
    (tile.height, tile.width, 3) float64

    Examples
    --------
    >>> s = np.arange(4.0)[None].repeat(3, axis=0)  # one pixel, 2 x 2 samples
    >>> box_reduce(s, Tile(0, 0, 1, 1), 2)[0, 0].tolist()
    [1.5, 1.5, 1.5]
    """
    grid = samples.reshape(3, tile.height, k, tile.width, k)
    if k == 1:  # one sample per pixel: nothing to average
        pixels = grid[:, :, 0, :, 0]
    else:
        pixels = grid.mean(axis=(2, 4))
    return np.ascontiguousarray(pixels.transpose(1, 2, 0), dtype=np.float64)

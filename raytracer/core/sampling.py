"""Random numbers for sample jitter that depend on the sample, not on the tiling.

A jittered sample's offset is a function of the seed and of the sample's place
in the whole image, so that the image is the same however it is cut into tiles
and whichever worker renders a tile (a per-tile generator would tie the noise
to the tile grid, which follows ``--workers`` and ``--memory``). The function is
a counter-based hash, splitmix64 (Steele, Lea and Flood 2014, the generator
behind Java's ``SplittableRandom``), evaluated on whole arrays of counters.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def _splitmix64(x: NDArray) -> NDArray:
    """The splitmix64 finaliser on uint64 arrays (wrapping arithmetic)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _MIX1
    x = (x ^ (x >> np.uint64(27))) * _MIX2
    return x ^ (x >> np.uint64(31))


def uniform(seed: int, stream: int, index: NDArray) -> NDArray:
    """Uniform numbers in ``[0, 1)``, one per index, reproducible from the index alone.

    Parameters
    ----------
    seed : int
        The render's seed.
    stream : int
        Which independent sequence (e.g. 0 for the horizontal offset, 1 for the
        vertical one).
    index : (N,) integer array
        Counters, e.g. the flat index of each sample in the whole image.

    Returns
    -------
    (N,) float64

    Examples
    --------
    >>> a = uniform(7, 0, np.arange(5))
    >>> bool(np.all((a >= 0) & (a < 1))), bool(np.all(uniform(7, 0, np.arange(5)) == a))
    (True, True)
    """
    key = _splitmix64(np.array([seed, stream], dtype=np.uint64))
    x = _splitmix64(np.asarray(index).astype(np.uint64) ^ key[0])
    x = _splitmix64(x ^ key[1])
    # The top 53 bits as a double in [0, 1).
    return (x >> np.uint64(11)).astype(np.float64) * 2.0**-53


def point_keys(points: NDArray) -> NDArray:
    """A 64-bit key per point from the bits of its coordinates, ``(3, M) -> (M,)`` uint64.

    Counters for random numbers that belong to a place (a shading point) rather
    than to a position in a batch: the same point gives the same key in every
    tile and worker.

    Examples
    --------
    >>> p = np.array([[0.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    >>> k = point_keys(p)
    >>> bool(k[0] != k[1]), bool(np.all(point_keys(p.copy()) == k))
    (True, True)
    """
    bits = np.ascontiguousarray(points, dtype=np.float64).view(np.uint64)
    key = _splitmix64(bits[0])
    key = _splitmix64(key ^ bits[1])
    return _splitmix64(key ^ bits[2])

"""Statistical tests of the random parts (as Nori and Mitsuba test their samplers).

:func:`raytracer.core.sampling.uniform` feeds the jittered camera samples and the
jittered area-light samples; both must be uniform over their cells and independent of
how the image is cut into tiles. Each test is a chi-squared test at a fixed seed (so it
passes or fails the same way on every run) with a significance level small enough that
a correct sampler fails it about once in 10^6 seeds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from raytracer.core import sampling
from raytracer.integrator.camera import Tile, camera_rays
from raytracer.world.model import CameraRig

ALPHA = 1e-6


def chi2_uniform(values: np.ndarray, bins: int) -> float:
    """The p-value of the hypothesis that ``values`` in [0, 1) are uniform over ``bins``."""
    counts = np.bincount(np.minimum((values * bins).astype(int), bins - 1), minlength=bins)
    return float(stats.chisquare(counts).pvalue)


@pytest.mark.parametrize("seed", [0, 1, 2**63 - 1])
@pytest.mark.parametrize("stream", [0, 1, 7])
def test_uniform_is_uniform(seed, stream):
    u = sampling.uniform(seed, stream, np.arange(200_000))
    assert u.min() >= 0.0 and u.max() < 1.0
    assert chi2_uniform(u, 100) > ALPHA


def test_streams_and_neighbours_are_independent():
    # Pairs (u_i, u_{i+1}) and (stream 0, stream 1) fill the unit square evenly: a 2-D
    # chi-squared test on a 16 x 16 grid.
    index = np.arange(300_000)
    for a, b in [
        (sampling.uniform(3, 0, index[:-1]), sampling.uniform(3, 0, index[1:])),
        (sampling.uniform(3, 0, index), sampling.uniform(3, 1, index)),
    ]:
        cell = (a * 16).astype(int) * 16 + (b * 16).astype(int)
        counts = np.bincount(cell, minlength=256)
        assert stats.chisquare(counts).pvalue > ALPHA


def test_point_keys_spread_over_their_range():
    rng = np.random.default_rng(0)
    keys = sampling.point_keys(rng.normal(size=(3, 100_000)))
    top = (keys >> np.uint64(56)).astype(int)  # the top byte of each key
    assert stats.chisquare(np.bincount(top, minlength=256)).pvalue > ALPHA


def unit_camera() -> CameraRig:
    """The eye at the origin, the viewport z = -1 from (0, 0) to (1, 1): P(u, v) = (u, v, -1)."""
    ll, lr, ul, ur = (np.array([x, y, -1.0]) for x, y in [(0, 0), (1, 0), (0, 1), (1, 1)])
    return CameraRig(np.zeros(3), ll, lr, ul, ur)


def test_jittered_camera_samples_are_uniform_over_their_cells():
    width, height, k = 64, 48, 3
    tile = Tile(0, 0, width, height)
    _, d, sample = camera_rays(unit_camera(), tile, (width, height), k, jitter_seed=5)
    # With P(u, v) = (u, v, -1) and the eye at the origin, d is P(u, v) normalised.
    u, v = -d[0] / d[2], -d[1] / d[2]
    row, col = np.divmod(sample, width * k)
    # Each sample lies in its own sub-pixel cell (to the rounding of the normalisation) ...
    offset_u = u * width * k - col
    offset_v = (1.0 - v) * height * k - row
    for offset in (offset_u, offset_v):
        assert offset.min() > -1e-9 and offset.max() < 1 + 1e-9
    # ... uniformly placed in it.
    assert chi2_uniform(np.clip(offset_u, 0, 1 - 1e-12), 50) > ALPHA
    assert chi2_uniform(np.clip(offset_v, 0, 1 - 1e-12), 50) > ALPHA


def test_jitter_does_not_depend_on_the_tiling():
    width, height, k = 20, 12, 2
    rig = unit_camera()
    whole = camera_rays(rig, Tile(0, 0, width, height), (width, height), k, jitter_seed=9)[1]
    pieces = [
        camera_rays(rig, tile, (width, height), k, jitter_seed=9)[1]
        for tile in (Tile(0, 0, 7, 12), Tile(7, 0, 13, 5), Tile(7, 5, 13, 7))
    ]
    # The same set of rays, bit for bit, whichever way the image is cut.
    key = lambda d: sorted(map(tuple, d.T))  # noqa: E731
    assert key(whole) == key(np.concatenate(pieces, axis=1))

"""raytracer.core.hits: the hit records, and where spawned rays leave a surface from."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.core.hits import Hits, SurfaceHits, offset_origin


def points(*ps, dtype=np.float64):
    """Points as a component-major (3, N) array."""
    return np.array(ps, dtype=dtype).T


def test_offset_origin_moves_off_the_surface_to_the_side_the_ray_goes():
    # point + band * normal for rays leaving on the normal's side: every coordinate with
    # a normal component moves that way, and the move along the normal is the band, up
    # to the rounding of the addition.
    p = points((1.0, -2.0, 1e8), (0.0, 0.0, 0.0), (3.0, 4.0, 5.0))
    n = points((0.0, 0.0, 1.0), (0.6, -0.8, 0.0), (-1.0, 0.0, 0.0))
    band = np.array([1e-7, 1e-12, 1e-3])
    moved = offset_origin(p, n, band, n)
    step = (moved - p) * np.sign(n)
    assert np.all(step[n != 0] > 0)
    assert np.all(moved[n == 0] == p[n == 0])
    rounding = np.finfo(np.float64).eps * np.abs(p).max(axis=0)
    along = np.sum((moved - p) * n, axis=0)
    assert np.all(np.abs(along - band) <= rounding + 1e-15 * band)
    # Rays that cross the surface (transmitted) leave from the other side.
    through = offset_origin(p, n, band, -n)
    assert np.all(np.sum((through - p) * n, axis=0) < 0)


def test_a_ray_in_the_tangent_plane_leaves_on_the_normal_side():
    p, n = points((0.0, 0.0, 0.0)), points((0.0, 0.0, 1.0))
    moved = offset_origin(p, n, np.array([1e-9]), points((1.0, 0.0, 0.0)))
    assert moved[:, 0].tolist() == [0.0, 0.0, 1e-9]


def record(n=4, seed=0):
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=(3, n))
    normal /= np.linalg.norm(normal, axis=0)
    return SurfaceHits(
        t=np.ones(n),
        prim=np.arange(n),
        material=np.zeros(n, dtype=np.intp),
        point=rng.normal(size=(3, n)),
        normal=normal,
        geometric=normal,
        outward=np.ones(n),
        band=np.full(n, 1e-6),
        view=-normal,
    )


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_spawn_picks_each_rays_side_by_its_direction(seed, same_side_known):
    at = record(seed=seed)
    rng = np.random.default_rng(seed + 1)
    w = rng.normal(size=(3, at.size))
    origin = at.spawn(w)
    side = np.sign(np.sum((origin - at.point) * at.geometric, axis=0))
    assert np.array_equal(side, np.where(np.sum(w * at.geometric, axis=0) >= 0, 1.0, -1.0))
    if same_side_known:
        # Rays known to go back to the incoming side skip the test: always that side.
        origin = at.spawn(w, same_side=True)
        assert np.all(np.sum((origin - at.point) * at.geometric, axis=0) > 0)


def test_spawn_from_some_hits_gathers_them():
    at = record()
    idx = np.array([1, 3])
    w = at.geometric[:, idx]
    assert np.array_equal(at.spawn(w, idx), at.point[:, idx] + at.band[idx] * at.geometric[:, idx])


def test_hits_take_keeps_the_chosen_rays_in_order():
    hits = Hits(np.array([1.0, np.inf, 3.0]), np.array([4, -1, 2]))
    kept = hits.take(np.array([0, 2]))
    assert kept.t.tolist() == [1.0, 3.0] and kept.prim.tolist() == [4, 2]
    assert hits.take(np.arange(3)).t is hits.t  # all of them: no copy


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_offset_origin_keeps_the_dtype(dtype):
    p = points((1.0, 2.0, 3.0), dtype=dtype)
    n = points((0.0, 0.0, 1.0), dtype=dtype)
    assert offset_origin(p, n, np.array([1e-3], dtype=dtype), n).dtype == dtype

"""The aggregate answers exactly what brute force answers (ROBUSTNESS.md HC11, aggregate.py).

A box test may only let extra rays through, never lose one, so the primitive tests
decide every hit either way and the BVH's ``(t, prim)`` must be *bitwise* those of brute
force, ties included (the lowest id wins, dense.py). Checked on random scenes of
1..200 spheres, round and ellipsoidal, tiny and huge, overlapping, some coincident
(exact ties), with random rays, axis-parallel rays with ``+0.0``/``-0.0`` components,
near-zero components, and origins exactly on node-box faces (HC11), in float64 and
float32, for every choice of accelerators (``Aggregate(accelerate=True/None/False)``).

The BVH's own build and traversal (accel.py) are checked in ``test_accel.py``; the
dense helpers (``chunks``, ``first_minimum``) here.

Hypothesis draws the structure of each scene (size, mix, scales, segments) and a seed;
the bulk (positions, directions) comes from a numpy generator with that seed.
"""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel import bvh as accel
from raytracer.accel import dense
from raytracer.accel.aggregate import Aggregate, shapes_of
from raytracer.accel.tree import SORT_MIN, Tree
from raytracer.core.hits import NO_HIT
from raytracer.core.rays import Rays, ShadowBatch
from tests.helpers import (
    make_segments,
    make_world,
    node_boxes,
    normalize,
    random_rays,
    random_scene,
    segments,
)

SCENES = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def every_hit(world, o, d, t_min, t_max):
    """``(P, N)`` distances of every ray on every primitive, from the kernels alone."""
    t_all = np.full((world.primitive_count, d.shape[1]), np.inf, dtype=d.dtype)
    for shape in shapes_of(world):
        t_all[shape.ids] = shape.intersect_all(o, d, t_min, t_max)
    return t_all


def expected_closest(world, o, d, t_min, t_max):
    """Brute force from the kernels, independently of the aggregate: ``(t, prim)``.

    Every ray against every primitive; the smallest t, and on a tie the lowest id.
    """
    t_all = every_hit(world, o, d, t_min, t_max)
    prim = np.argmin(t_all, axis=0)  # argmin returns the first (lowest id) of equal values
    t = t_all[prim, np.arange(d.shape[1])]
    return t, np.where(np.isfinite(t), prim, NO_HIT)


@SCENES
@given(
    count=st.integers(1, 200),
    ellipsoid_share=st.sampled_from([0.0, 0.3, 1.0]),
    radius_exp=st.sampled_from([(-3.0, 3.0), (-1.0, 0.0), (2.0, 5.0)]),
    spread_exp=st.sampled_from([(-1.0, 1.0), (0.0, 3.0), (3.5, 4.0)]),
    duplicate_share=st.sampled_from([0.0, 0.2]),
    segment=segments,
    dtype=st.sampled_from([np.float64, np.float32]),
    seed=st.integers(0, 2**32 - 1),
)
@example(
    count=1,
    ellipsoid_share=0.0,
    radius_exp=(0.0, 0.0),
    spread_exp=(0.0, 0.0),
    duplicate_share=0.0,
    segment="open",
    dtype=np.float64,
    seed=0,
)
@example(
    count=200,
    ellipsoid_share=0.3,
    radius_exp=(-3.0, 3.0),
    spread_exp=(0.0, 3.0),
    duplicate_share=0.2,
    segment="both",
    dtype=np.float64,
    seed=1,
)
def test_bvh_equals_brute_force(
    count, ellipsoid_share, radius_exp, spread_exp, duplicate_share, segment, dtype, seed
):
    """``intersect_closest`` gives the very same ``t`` and ``prim`` with and without the BVH.

    ``accelerate=True`` (BVH for everything), ``None`` (the default: big spheres tested
    densely beside the tree) and ``False`` (brute force) all equal an independent brute
    force over the kernels, ties to the lowest id; ``intersect_any`` equals "some hit".
    """
    rng = np.random.default_rng(seed)
    maps = random_scene(rng, count, ellipsoid_share, radius_exp, spread_exp, duplicate_share)
    world = make_world(maps, dtype)
    tree = Aggregate(world, accelerate=True)
    default = Aggregate(world)
    brute = Aggregate(world, accelerate=False)
    assert all(part.tree for part in tree.parts)
    assert not any(part.tree for part in brute.parts)
    o, d = random_rays(rng, 1000, maps, node_boxes(tree), dtype)
    t_min, t_max = make_segments(rng, segment, 1000, dtype)
    with np.errstate(invalid="raise", divide="raise", over="raise"):
        want_t, want_prim = expected_closest(world, o, d, t_min, t_max)
        for name, aggregate in [("bvh", tree), ("default", default), ("brute", brute)]:
            got = aggregate.intersect_closest(Rays(o, d, t_min, t_max))
            assert got.t.dtype == dtype
            bad = (got.t != want_t) | (got.prim != want_prim)
            assert not bad.any(), (
                f"{name}: {bad.sum()} rays differ, e.g. ray {np.flatnonzero(bad)[0]}: "
                f"t {got.t[bad][0]!r} vs {want_t[bad][0]!r}, prim {got.prim[bad][0]} vs "
                f"{want_prim[bad][0]}"
            )
            blocked = aggregate.intersect_any(ShadowBatch(o, d, t_min, t_max))
            assert np.array_equal(blocked, np.isfinite(want_t)), name


@SCENES
@given(count=st.integers(2, 60), seed=st.integers(0, 2**32 - 1))
def test_bvh_equals_brute_force_with_a_shared_origin(count, seed):
    """Camera rays share one ``(3, 1)`` origin: the packet path; still bitwise equal.

    Shadow rays from a point light share one too. Of no particular light, the tree
    sorts them by direction first; as a point light's (``light_position``), they go
    through its light buffer where it pays. Either way each ray must be answered in its
    own place, with its own segment and its own excluded primitive.
    """
    rng = np.random.default_rng(seed)
    maps = random_scene(rng, count, 0.3, (-2.0, 1.0), (0.0, 2.0), 0.2)
    world = make_world(maps)
    eye = np.array([[0.0], [0.0], [3 * np.abs(maps[:, :, 3]).max() + 10]])
    target = rng.uniform(-1, 1, (3, 1024)) * np.abs(maps[:, :, 3]).max()
    d = normalize(target - eye)
    want_t, want_prim = expected_closest(world, eye, d, 0.0, np.inf)
    aggregate = Aggregate(world, accelerate=True)
    got = aggregate.intersect_closest(Rays(eye, d))
    assert np.array_equal(got.t, want_t) and np.array_equal(got.prim, want_prim)

    t_max = np.linalg.norm(target - eye, axis=0) * rng.uniform(0.2, 1.5, d.shape[1])
    exclude = np.where(rng.random(d.shape[1]) < 0.5, want_prim, rng.integers(-1, count, d.shape[1]))
    t_all = every_hit(world, eye, d, 0.0, t_max)
    some = exclude >= 0
    t_all[exclude[some], np.flatnonzero(some)] = np.inf
    want = np.isfinite(t_all).any(axis=0)
    trees = [part for part in aggregate.parts if isinstance(part, Tree)]
    assert trees and d.shape[1] >= SORT_MIN
    # Of no particular light: traversed, sorted by direction (no buffer is looked up).
    with mock.patch.object(accel, "direction_order", wraps=accel.direction_order) as order:
        blocked = aggregate.intersect_any(ShadowBatch(eye, d, 0.0, t_max, exclude=exclude))
    assert order.called
    assert not any(part.buffers for part in trees)
    assert np.array_equal(blocked, want)
    # As a point light's rays: each tree looks up (and caches) that light's buffer.
    batch = ShadowBatch(eye, d, 0.0, t_max, light_position=eye, exclude=exclude)
    blocked = aggregate.intersect_any(batch)
    # (the first tree sees every ray; a later one only those still unblocked)
    assert list(trees[0].buffers) == [(True, eye.tobytes(), 0.0)]
    assert np.array_equal(blocked, want)


def test_coincident_spheres_tie_to_the_lowest_id():
    """Ties: three copies of one sphere (ids 1..3) behind a decoy; id 1 always wins."""
    decoy = np.concatenate([0.5 * np.eye(3), [[40.0], [0.0], [0.0]]], axis=1)
    copy = np.concatenate([np.diag([1.0, 2.0, 0.5]), [[0.0], [0.0], [-5.0]]], axis=1)
    maps = np.array([decoy, copy, copy, copy] + [decoy + [[0, 0, 0, i]] * 1 for i in range(20)])
    world = make_world(maps)
    o = np.zeros((3, 64))
    d = normalize(np.vstack([np.linspace(-0.1, 0.1, 64), np.zeros(64), -np.ones(64)]))
    for accelerate in (True, None, False):
        hits = Aggregate(world, accelerate=accelerate).intersect_closest(Rays(o, d))
        assert (hits.prim == 1).all(), accelerate


# --------------------------------------------------------------------------------------
# The dense helpers (dense.py)


@pytest.mark.parametrize("n", [0, 1, 5, 64, 1000])
@pytest.mark.parametrize(
    "per_item", [0, 1, 3, dense.CHUNK_ELEMENTS // 7, 10 * dense.CHUNK_ELEMENTS]
)
def test_chunks_cover_the_range_in_order_with_bounded_work(n, per_item):
    """Consecutive slices covering ``range(n)`` once, each of about
    ``CHUNK_ELEMENTS / per_item`` items (at least one), all full but the last."""
    parts = list(dense.chunks(n, per_item))
    step = max(1, dense.CHUNK_ELEMENTS // max(per_item, 1))
    assert all(isinstance(part, slice) and part.step is None for part in parts)
    assert [i for part in parts for i in range(n)[part]] == list(range(n))
    sizes = [part.stop - part.start for part in parts]
    if n:
        assert all(size == step for size in sizes[:-1]) and 0 < sizes[-1] <= step
    else:
        assert parts == [slice(0, 0)]
    assert len(parts) == max(1, -(-n // step))


def test_chunks_follow_a_shapes_own_chunk_size():
    class Small:
        chunk_elements = 10

    assert [(p.start, p.stop) for p in dense.chunks(7, 3, Small())] == [(0, 3), (3, 6), (6, 7)]
    # Without a shape, or one that asks for nothing: CHUNK_ELEMENTS.
    assert [(p.start, p.stop) for p in dense.chunks(7, 3, object())] == [(0, 7)]
    assert list(dense.chunks(0)) == [slice(0, 0)]


@given(
    rows=st.integers(1, 6),
    cols=st.integers(1, 40),
    seed=st.integers(0, 2**32 - 1),
)
def test_first_minimum_is_argmin_along_the_first_axis(rows, cols, seed):
    """The smallest value of each column and its first row (the lowest id on a tie),
    with ``inf`` for misses: exactly ``min`` and ``argmin`` along axis 0."""
    rng = np.random.default_rng(seed)
    # Few distinct values, so ties (and all-inf columns) are common.
    t = rng.choice([0.5, 1.0, 2.0, np.inf], (rows, cols))
    nearest, row = dense.first_minimum(t)
    assert nearest.tolist() == t.min(axis=0).tolist()
    assert row.tolist() == np.argmin(t, axis=0).tolist()
    assert row.dtype == np.intp
    nearest[:] = -1  # a copy, not a view of the input
    assert (t >= 0).all()


# --------------------------------------------------------------------------------------
# Transparent shadows: the product of mt over every crossing on a segment


def glass_cloud(rng, count):
    """A scene of ``count`` spheres, each of one of four materials (mt 0, .3, .6, 1)."""
    from raytracer.scene import parse_scene
    from raytracer.world.model import flatten

    spheres = []
    for i in range(count):
        c = rng.uniform(-6, 6, size=3)
        r = rng.uniform(0.3, 1.5)
        spheres.append(f"(I s{i} b{i % 4} (S {r} {r} {r}) (T {c[0]} {c[1]} {c[2]}))")
    text = "".join(
        f"(Material m{k} (ml 1) (mt {mt})) (Sphere b{k} (material m{k}))"
        for k, mt in enumerate((0, 0.3, 0.6, 1))
    )
    text += f"(Camera c) (G g (I c1 c (T 0 0 30)) {' '.join(spheres)}) (Render g)"
    world = flatten(parse_scene(text))
    centres = world.shapes[0].world_from_object[:, :, 3]
    radii = np.linalg.norm(world.shapes[0].world_from_object[:, :, 0], axis=1)
    return world, centres, radii


def expected_transmittance(world, centres, radii, o, d, t_min, t_max):
    """Scalar reference: every root of every sphere in the open segment, one by one."""
    mt = world.materials.mt[world.shapes[0].material]
    out = np.ones(d.shape[1])
    for i in range(d.shape[1]):
        origin = o[:, min(i, o.shape[1] - 1)]
        for c, r, m in zip(centres, radii, mt, strict=True):
            f = origin - c
            b = f @ d[:, i]
            disc = b * b - (f @ f - r * r)
            if disc <= 0:
                continue
            for t in (-b - np.sqrt(disc), -b + np.sqrt(disc)):
                if t_min[i] < t < t_max[i]:
                    out[i] *= m
    return out


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 60), shared=st.booleans())
@example(seed=3, count=60, shared=True)
@example(seed=4, count=60, shared=False)
def test_transmittance_is_the_product_of_mt_over_every_crossing(seed, count, shared):
    _transmittance_case(seed, count, shared)


def _transmittance_case(seed, count, shared):
    """Compare the aggregate with the scalar reference; returns the expected values."""
    rng = np.random.default_rng(seed)
    world, centres, radii = glass_cloud(rng, count)
    n = 200
    o = rng.uniform(-9, 9, size=(3, 1 if shared else n))
    d = normalize(rng.normal(size=(3, n)))
    t_min = np.zeros(n)
    t_max = rng.uniform(1, 25, size=n)
    expected = expected_transmittance(world, centres, radii, o, d, t_min, t_max)
    mt = world.materials.mt
    for accelerate in (None, True, False):
        aggregate = Aggregate(world, accelerate=accelerate)
        light = {"light_position": o} if shared else {}
        got = aggregate.transmittance(ShadowBatch(o, d, t_min, t_max, **light), mt)
        # Roots within rounding of the segment's ends may count either way.
        np.testing.assert_allclose(got, expected, atol=1e-12, err_msg=f"accelerate={accelerate}")
    return expected


def test_the_transmittance_property_sees_blocked_and_dimmed_rays():
    # Not vacuous: in a crowd of 60 spheres some rays are blocked, some only dimmed.
    for shared in (True, False):
        expected = _transmittance_case(seed=3, count=60, shared=shared)
        assert (expected == 0).any() and ((expected > 0) & (expected < 1)).any()


def test_transmittance_ignores_the_excluded_primitive_and_counts_spheres_twice():
    world, centres, radii = glass_cloud(np.random.default_rng(0), 1)
    c, r = centres[0], radii[0]
    mt = np.array([0.0, 0.3, 0.6, 1.0])
    world_mt = mt[world.shapes[0].material[0]]
    # A ray through the centre: two crossings.
    o = (c - np.array([0.0, 0.0, 3 * r]))[:, None]
    d = np.array([[0.0], [0.0], [1.0]])
    aggregate = Aggregate(world)
    through = aggregate.transmittance(ShadowBatch(o, d, 0.0, 6 * r), world.materials.mt)
    assert through[0] == world_mt**2
    ignored = ShadowBatch(o, d, 0.0, 6 * r, exclude=np.array([0]))
    assert aggregate.transmittance(ignored, world.materials.mt)[0] == 1.0

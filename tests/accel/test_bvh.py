"""The BVH's build and traversal (accel.py), on their own.

``accel.traverse`` is checked against exact rational arithmetic: every ``(ray, leaf)``
whose closed box the ray's segment meets must be reported (ROBUSTNESS.md HC11), for
random and coherent rays, per-ray and shared origins; cutting the traversal fronts into
small steps changes nothing; rays in box faces and zero direction components are
handled as the slab test's limits. The build puts every primitive in one leaf whose
box holds it. That the aggregate's answers equal brute force is ``test_aggregate.py``.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from raytracer.accel import bvh as accel
from tests.helpers import make_segments, make_world, normalize, random_rays, random_scene, segments

# --------------------------------------------------------------------------------------
# accel.traverse against exact arithmetic


def exact_meets(o, d, lo, hi, t_min, t_max) -> bool:
    """Does the segment ``o + t d``, ``t_min <= t <= t_max``, meet the closed box? Exactly."""
    enter = Fraction(t_min)
    leave = None if math.isinf(t_max) else Fraction(t_max)
    for k in range(3):
        ok, dk = Fraction(float(o[k])), float(d[k])
        a, b = Fraction(float(lo[k])), Fraction(float(hi[k]))
        if dk == 0:
            if not a <= ok <= b:
                return False
            continue
        t0, t1 = (a - ok) / Fraction(dk), (b - ok) / Fraction(dk)
        near, far = min(t0, t1), max(t0, t1)
        enter = max(enter, near)
        leave = far if leave is None else min(leave, far)
    return leave is None or enter <= leave


def coherent_rays(rng, n, maps, dtype):
    """Camera-like rays: origins near one point, directions in a cone 1e-3 wide.

    These travel as packets in ``traverse`` (interval slab tests); a few of them are
    made exactly axis-parallel, with signed zero components.
    """
    centres = maps[:, :, 3].T
    extent = np.abs(centres).max() + np.abs(maps[:, :, :3]).sum(axis=2).max()
    eye = rng.uniform(-2, 2, (3, 1)) * extent
    o = eye + rng.normal(size=(3, n)) * 1e-6 * extent
    base = normalize(centres[:, rng.integers(len(maps))][:, None] - eye)
    d = normalize(base + 1e-3 * rng.normal(size=(3, n)))
    if rng.random() < 0.5:
        k = np.argmax(np.abs(base[:, 0]))
        d = np.where(rng.random((3, n)) < 0.5, 0.0, -0.0)
        d[k] = np.sign(base[k, 0])
    return o.astype(dtype), d.astype(dtype)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    count=st.integers(1, 80),
    coherent=st.booleans(),
    shared_origin=st.booleans(),
    segment=segments,
    seed=st.integers(0, 2**32 - 1),
)
def test_traverse_never_rejects_a_box_the_ray_meets(count, coherent, shared_origin, segment, seed):
    """Conservative box tests (pbrt's ``tFar (1 + 2 gamma_3)``): no false rejections.

    For every ray and every leaf the exact (rational) slab test says the segment meets,
    ``traverse`` reports the pair: random rays (axis-parallel ones with signed zeros,
    near-zero components, rays travelling in box faces, HC11) and coherent camera-like
    ones (the packet path), per-ray or shared origins. Entries are never NaN.
    """
    rng = np.random.default_rng(seed)
    maps = random_scene(rng, count, 0.5, (-2.0, 1.0), (-1.0, 1.5), 0.1)
    world = make_world(maps)
    lo, hi = world.shapes[0].bounds()
    bvh = accel.build(lo, hi)
    n = 64
    if coherent:
        o, d = coherent_rays(rng, n, maps, np.float64)
    else:
        o, d = random_rays(rng, n, maps, (bvh.lo, bvh.hi), np.float64)
    if shared_origin:
        o = o[:, :1]
    t_min, t_max = make_segments(rng, segment, n, np.float64)
    with np.errstate(invalid="raise", divide="raise", over="raise"):
        pairs = accel.traverse(bvh, o, accel.safe_inverse(d), t_min, t_max)
    assert not np.isnan(pairs.enter).any()
    reported = set(zip(pairs.ray.tolist(), pairs.leaf.tolist(), strict=True))
    for leaf in bvh.leaves:
        for i in range(n):
            if (i, leaf) in reported:
                continue
            origin = o[:, 0] if shared_origin else o[:, i]
            meets = exact_meets(origin, d[:, i], bvh.lo[leaf], bvh.hi[leaf], t_min[i], t_max[i])
            assert not meets, (
                f"ray {i} (o={origin.tolist()}, d={d[:, i].tolist()}, segment "
                f"{t_min[i]!r}..{t_max[i]!r}) meets leaf {leaf} "
                f"[{bvh.lo[leaf].tolist()}, {bvh.hi[leaf].tolist()}] but was rejected"
            )


def camera_rays(maps, side):
    """``side x side`` rays from an eye beyond the scene through a grid across it,
    row by row: consecutive rays are coherent (packets)."""
    reach = np.abs(maps[:, :, 3]).max()
    # Far and to one side: a narrow beam whose direction components keep their signs.
    eye = np.array([[2 * reach], [2 * reach], [20 * reach + 10]])
    u, v = np.meshgrid(np.linspace(-reach, reach, side), np.linspace(-reach, reach, side))
    target = np.stack([u.ravel(), v.ravel(), np.zeros(side * side)])
    return eye, normalize(target - eye)


def test_traverse_in_small_steps_finds_the_same_pairs(monkeypatch):
    """Fronts cut into pieces of STEP_PAIRS (for the cache) lose and add no pair."""
    rng = np.random.default_rng(7)
    maps = random_scene(rng, 120, 0.3, (-2.0, 0.0), (0.0, 1.5), 0.0)
    world = make_world(maps)
    bvh = accel.build(*world.shapes[0].bounds())
    found = 0
    for o, d in [
        random_rays(rng, 3000, maps, (bvh.lo, bvh.hi), np.float64),
        camera_rays(maps, 64),
    ]:
        inverse = accel.safe_inverse(d)
        segment = (np.zeros(d.shape[1]), np.full(d.shape[1], np.inf))
        whole = accel.traverse(bvh, o, inverse, *segment)
        monkeypatch.setattr(accel, "STEP_PAIRS", 7)
        pieces = accel.traverse(bvh, o, inverse, *segment)
        monkeypatch.undo()
        found += len(whole.ray)
        assert sorted(zip(whole.ray, whole.leaf, whole.enter, strict=True)) == sorted(
            zip(pieces.ray, pieces.leaf, pieces.enter, strict=True)
        )
    assert found > 7 * 20  # many steps were cut into pieces


@pytest.mark.parametrize("zero", [0.0, -0.0])
def test_ray_in_a_box_face_counts_as_inside(zero):
    """HC11: a ray travelling exactly in a face is inside (same as 1 ulp inward), ±0.0 alike."""
    lo, hi = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 1.0, 1.0]])
    bvh = accel.build(lo, hi)
    face = bvh.lo[0, 1]
    for y in (face, np.nextafter(face, 1.0)):
        o = np.array([[-1.0], [y], [0.5]])
        d = np.array([[1.0], [zero], [0.0]])
        pairs = accel.traverse(bvh, o, accel.safe_inverse(d), np.zeros(1), np.full(1, np.inf))
        assert pairs.ray.tolist() == [0], y
    o = np.array([[-1.0], [np.nextafter(face, -1.0)], [0.5]])  # 1 ulp outside: a miss
    pairs = accel.traverse(
        bvh,
        o,
        accel.safe_inverse(np.array([[1.0], [zero], [0.0]])),
        np.zeros(1),
        np.full(1, np.inf),
    )
    assert pairs.ray.size == 0


def test_safe_inverse_keeps_the_sign_of_zero_and_stays_finite():
    """HC11: ``1/+-0`` would be ``+-inf`` and ``0 * inf = NaN``; the safe inverse is finite."""
    d = np.array([[0.0, -0.0, 5e-324, -1e-200, 1.0]]).repeat(3, axis=0)
    inv = accel.safe_inverse(d)
    assert np.isfinite(inv).all()
    assert (np.sign(inv[0]) == [1, -1, 1, -1, 1]).all()
    assert inv[0, -1] == 1.0


@settings(max_examples=25, deadline=None)
@given(
    count=st.integers(1, 300),
    leaf_size=st.integers(1, 8),
    seed=st.integers(0, 2**32 - 1),
)
def test_build_puts_every_primitive_in_one_leaf_that_holds_its_box(count, leaf_size, seed):
    rng = np.random.default_rng(seed)
    lo = rng.normal(size=(count, 3)) * 10.0 ** rng.uniform(-1, 3)
    if count > 1 and rng.random() < 0.3:  # coincident boxes: split at the middle
        lo[count // 2 :] = lo[0]
    hi = lo + 10.0 ** rng.uniform(-3, 1, (count, 1)) * rng.random((count, 3))
    bvh = accel.build(lo, hi, leaf_size=leaf_size)
    leaves = bvh.leaves
    assert (bvh.count[leaves] <= leaf_size).all() and (bvh.count[leaves] > 0).all()
    assert sorted(bvh.order.tolist()) == list(range(count))
    for leaf in leaves:
        prims = bvh.order[bvh.start[leaf] : bvh.start[leaf] + bvh.count[leaf]]
        assert sorted(bvh.leaf_prims[leaf][bvh.leaf_prims[leaf] >= 0].tolist()) == sorted(
            prims.tolist()
        )
        assert (bvh.lo[leaf] <= lo[prims]).all() and (hi[prims] <= bvh.hi[leaf]).all()
    inner = np.flatnonzero(bvh.child >= 0)
    for node in inner:  # a node's box holds its children's
        for child in (bvh.child[node], bvh.child[node] + 1):
            assert (bvh.lo[node] <= bvh.lo[child]).all() and (bvh.hi[child] <= bvh.hi[node]).all()


def test_big_primitives_are_the_few_with_a_large_share_of_the_area():
    """Boxes with more than 1/16 of the surface area of the box of all (here a cube of
    side 2000, area 24e6: 1.5e6): at most ``most`` of them, else none."""
    small = np.arange(20.0)[:, None] * [1.0, 0.0, 0.0]
    lo = np.vstack(
        [
            small,
            [[-1000.0, -1000.0, -1.0]],  # walls spanning the cube
            [[-10.0, -1000.0, -1000.0]],
            [[0.0, 0.0, 0.0]],  # a flat square 900 wide: area 1.62e6
            [[0.0, 0.0, 5.0]],  # and one 850 wide: 1.445e6
        ]
    )
    hi = np.vstack(
        [
            small + 0.5,
            [[1000.0, 1000.0, 1.0]],
            [[10.0, 1000.0, 1000.0]],
            [[900.0, 900.0, 0.0]],
            [[850.0, 850.0, 5.0]],
        ]
    )
    assert accel.big_primitives(lo, hi, 16).tolist() == [20, 21, 22]
    assert accel.big_primitives(lo, hi, 3).tolist() == [20, 21, 22]
    assert accel.big_primitives(lo, hi, 2).size == 0  # too many to be "a few"
    assert accel.big_primitives(small, small + 0.5, 16).size == 0  # like sizes: none

"""The BVH answers exactly what brute force answers (ROBUSTNESS.md HC11, accel.py).

A box test may only let extra rays through, never lose one, so the primitive tests
decide every hit either way and the BVH's ``(t, prim)`` must be *bitwise* those of brute
force, ties included (the lowest id wins, intersect.py). Checked on random scenes of
1..200 spheres, round and ellipsoidal, tiny and huge, overlapping, some coincident
(exact ties), with random rays, axis-parallel rays with ``+0.0``/``-0.0`` components,
near-zero components, and origins exactly on node-box faces (HC11), in float64 and
float32.

``accel.traverse`` itself is checked against exact rational arithmetic: every
``(ray, leaf)`` whose closed box the ray's segment meets must be reported.

Hypothesis draws the structure of each scene (size, mix, scales, segments) and a seed;
the bulk (positions, directions) comes from a numpy generator with that seed.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from sphere_worlds import make_world

from raytracer import accel
from raytracer.intersect import NO_HIT, Geometry
from raytracer.shapes import kinds_of

SCENES = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def normalize(v):
    return v / np.linalg.norm(v, axis=0)


def random_rotations(rng, n):
    q, r = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]


def random_scene(rng, count, ellipsoid_share, radius_exp, spread_exp, duplicate_share):
    """``(S, 3, 4)`` maps: round spheres (axis-aligned or rotated) and ellipsoids.

    Radii ``10**U(radius_exp)``, centres ``+- 10**U(spread_exp)`` per axis (so the
    scene mixes tiny and huge, overlapping and nested spheres); a share of the spheres
    are exact copies of earlier ones (ties), some concentric ones share a centre.
    """
    maps = []
    for _ in range(count):
        if maps and rng.random() < duplicate_share:
            maps.append(maps[rng.integers(len(maps))].copy())
            continue
        r = 10.0 ** rng.uniform(*radius_exp)
        centre = rng.choice([-1.0, 1.0], 3) * 10.0 ** rng.uniform(*spread_exp, 3)
        if maps and rng.random() < 0.1:
            centre = maps[rng.integers(len(maps))][:, 3].copy()  # concentric
        kind = rng.random()
        if kind < ellipsoid_share:
            linear = random_rotations(rng, 1)[0] * (r * 10.0 ** rng.uniform(-1.5, 1.5, 3))
        elif kind < (1 + ellipsoid_share) / 2:
            linear = r * np.eye(3)
        else:
            linear = r * random_rotations(rng, 1)[0]
        maps.append(np.concatenate([linear, centre[:, None]], axis=1))
    return np.array(maps)


def node_boxes(geometry: Geometry):
    """Every node box of every BVH in the geometry, ``(lo, hi)`` each ``(K, 3)``."""
    boxes = [(p.bvh.lo, p.bvh.hi) for p in geometry.parts if p.bvh is not None]
    return np.concatenate([b[0] for b in boxes]), np.concatenate([b[1] for b in boxes])


def random_rays(rng, n, maps, boxes, dtype):
    """``(origins, directions)``, ``(3, n)`` each, of five kinds (a fifth each).

    Random rays through the scene; rays aimed at sphere centres (coincident spheres
    tie there); axis-parallel rays with randomly signed zero components; rays with
    near-zero components (1e-200, -5e-324); and rays starting exactly on a node-box
    face (or one float either side of it), travelling inside the face plane (HC11).
    """
    centres = maps[:, :, 3].T
    extent = np.abs(centres).max() + np.abs(maps[:, :, :3]).sum(axis=2).max()
    o = rng.uniform(-1.5, 1.5, (3, n)) * extent
    d = random = normalize(rng.normal(size=(3, n)))
    kind = np.arange(n) % 5
    aim = centres[:, rng.integers(len(maps), size=n)]
    d = np.where(kind == 1, normalize(aim - o), d)
    axis = rng.integers(0, 3, n)
    axial = np.where(rng.random((3, n)) < 0.5, 0.0, -0.0)
    axial[axis, np.arange(n)] = rng.choice([-1.0, 1.0], n)
    d = np.where(kind == 2, axial, d)
    tiny = random.copy()
    tiny[axis, np.arange(n)] = rng.choice([1e-200, -5e-324, 0.0, -0.0], n)
    d = np.where(kind == 3, normalize(tiny), d)
    # Origins on node-box faces, moving inside the face plane.
    lo, hi = boxes
    node = rng.integers(len(lo), size=n)
    face = np.where(rng.random(n) < 0.5, lo[node, axis], hi[node, axis])
    step = rng.integers(-1, 2, n)  # one float below, on, or above the face
    face = np.where(step < 0, np.nextafter(face, -np.inf), face)
    face = np.where(step > 0, np.nextafter(face, np.inf), face)
    on_face = kind == 4
    inside = lo[node] + rng.random((n, 3)) * (hi[node] - lo[node])
    o = np.where(on_face, inside.T, o)
    o[axis[on_face], np.flatnonzero(on_face)] = face[on_face]
    planar = random.copy()
    planar[axis, np.arange(n)] = np.where(rng.random(n) < 0.5, 0.0, -0.0)
    planar = normalize(planar)
    d = np.where(on_face, planar, d)
    return o.astype(dtype), d.astype(dtype)


def every_hit(world, o, d, t_min, t_max):
    """``(P, N)`` distances of every ray on every primitive, from the kernels alone."""
    t_all = np.full((world.spheres.count, d.shape[1]), np.inf, dtype=d.dtype)
    for kind in kinds_of(world):
        t_all[kind.ids] = kind.intersect_all(o, d, t_min, t_max)
    return t_all


def expected_closest(world, o, d, t_min, t_max):
    """Brute force from the kernels, independently of Geometry: ``(t, prim)``.

    Every ray against every primitive; the smallest t, and on a tie the lowest id.
    """
    t_all = every_hit(world, o, d, t_min, t_max)
    prim = np.argmin(t_all, axis=0)  # argmin returns the first (lowest id) of equal values
    t = t_all[prim, np.arange(d.shape[1])]
    return t, np.where(np.isfinite(t), prim, NO_HIT)


segments = st.sampled_from(["open", "t_min", "t_max", "both"])


def make_segments(rng, kind, n, dtype):
    t_min = np.zeros(n)
    t_max = np.full(n, np.inf)
    if kind in ("t_min", "both"):
        t_min = np.where(rng.random(n) < 0.5, 10.0 ** rng.uniform(-16, 2, n), 0.0)
    if kind in ("t_max", "both"):
        t_max = t_min + 10.0 ** rng.uniform(-3, 4, n)
    return t_min.astype(dtype), t_max.astype(dtype)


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
    """``closest`` gives the very same ``t`` and ``prim`` with and without the BVH.

    ``accelerate=True`` (BVH for everything), ``None`` (the default: big spheres tested
    densely beside the tree) and ``False`` (brute force) all equal an independent brute
    force over the kernels, ties to the lowest id; ``occluded`` equals "some hit".
    """
    rng = np.random.default_rng(seed)
    maps = random_scene(rng, count, ellipsoid_share, radius_exp, spread_exp, duplicate_share)
    world = make_world(maps, dtype)
    tree = Geometry(world, accelerate=True)
    default = Geometry(world)
    brute = Geometry(world, accelerate=False)
    o, d = random_rays(rng, 1000, maps, node_boxes(tree), dtype)
    t_min, t_max = make_segments(rng, segment, 1000, dtype)
    with np.errstate(invalid="raise", divide="raise", over="raise"):
        want_t, want_prim = expected_closest(world, o, d, t_min, t_max)
        for name, geometry in [("bvh", tree), ("default", default), ("brute", brute)]:
            got = geometry.closest(o, d, t_min, t_max)
            assert got.t.dtype == dtype
            bad = (got.t != want_t) | (got.prim != want_prim)
            assert not bad.any(), (
                f"{name}: {bad.sum()} rays differ, e.g. ray {np.flatnonzero(bad)[0]}: "
                f"t {got.t[bad][0]!r} vs {want_t[bad][0]!r}, prim {got.prim[bad][0]} vs "
                f"{want_prim[bad][0]}"
            )
            blocked = geometry.occluded(o, d, t_min, t_max)
            assert np.array_equal(blocked, np.isfinite(want_t)), name


@SCENES
@given(count=st.integers(2, 60), seed=st.integers(0, 2**32 - 1))
def test_bvh_equals_brute_force_with_a_shared_origin(count, seed):
    """Camera rays share one ``(3, 1)`` origin: the packet path; still bitwise equal.

    Shadow rays from a point light share one too, and ``occluded`` sorts them by
    direction first: it must still answer each ray in its own place, with its own
    segment and its own excluded primitive.
    """
    rng = np.random.default_rng(seed)
    maps = random_scene(rng, count, 0.3, (-2.0, 1.0), (0.0, 2.0), 0.2)
    world = make_world(maps)
    eye = np.array([[0.0], [0.0], [3 * np.abs(maps[:, :, 3]).max() + 10]])
    target = rng.uniform(-1, 1, (3, 1024)) * np.abs(maps[:, :, 3]).max()
    d = normalize(target - eye)
    want_t, want_prim = expected_closest(world, eye, d, 0.0, np.inf)
    geometry = Geometry(world, accelerate=True)
    got = geometry.closest(eye, d)
    assert np.array_equal(got.t, want_t) and np.array_equal(got.prim, want_prim)

    t_max = np.linalg.norm(target - eye, axis=0) * rng.uniform(0.2, 1.5, d.shape[1])
    exclude = np.where(rng.random(d.shape[1]) < 0.5, want_prim, rng.integers(-1, count, d.shape[1]))
    t_all = every_hit(world, eye, d, 0.0, t_max)
    some = exclude >= 0
    t_all[exclude[some], np.flatnonzero(some)] = np.inf
    blocked = geometry.occluded(eye, d, 0.0, t_max, exclude=exclude)
    assert np.array_equal(blocked, np.isfinite(t_all).any(axis=0))


def test_coincident_spheres_tie_to_the_lowest_id():
    """Ties: three copies of one sphere (ids 1..3) behind a decoy; id 1 always wins."""
    decoy = np.concatenate([0.5 * np.eye(3), [[40.0], [0.0], [0.0]]], axis=1)
    copy = np.concatenate([np.diag([1.0, 2.0, 0.5]), [[0.0], [0.0], [-5.0]]], axis=1)
    maps = np.array([decoy, copy, copy, copy] + [decoy + [[0, 0, 0, i]] * 1 for i in range(20)])
    world = make_world(maps)
    o = np.zeros((3, 64))
    d = normalize(np.vstack([np.linspace(-0.1, 0.1, 64), np.zeros(64), -np.ones(64)]))
    for accelerate in (True, None, False):
        hits = Geometry(world, accelerate=accelerate).closest(o, d)
        assert (hits.prim == 1).all(), accelerate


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
    lo, hi = world.spheres.bounds()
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
    bvh = accel.build(*world.spheres.bounds())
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

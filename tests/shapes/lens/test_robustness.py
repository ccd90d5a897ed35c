"""Numerical robustness of the lens kernel (:mod:`raytracer.shapes.lens_kernel`), as properties.

The bar, as for spheres (ROBUSTNESS.md), on the lens of radius 1 under random affine maps
(rotations, non-uniform and mirrored scales, translations):

* L1  a hit lies on the lens's surface (``max_i |p - c_i| = 1``, the balls' centres
      ``c_i = (0, 0, +-k)``) to ``64 u (|o'| + |t| |d'| + 1)`` in object units;
* L2  hit or miss and the distance agree with exact arithmetic (mpmath on the exact float
      inputs) wherever the exact answer is not within rounding of a change: a ray grazing
      a face, through the rim (entry = exit), or starting on the surface;
* L3  a ray spawned from a hit outwards (``w . n > 0``, grazing ones included) never
      hits the lens again; one spawned inwards always finds the far side (no leak);
* L4  the hard cases: the student's thin lens (r = 10, w = 0.2), w = 1e-3 r, w = 2r (the
      whole ball), rays along the axis and through the rim, at and near it;
* L5  scale invariance x1e-3 and x1e3; no NaN for any input, zero directions and -0.0
      included (the kernel runs under ``invalid``/``divide``/``over`` = "raise").
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel.aggregate import Aggregate
from raytracer.core.hits import offset_origin
from raytracer.core.rays import Rays
from raytracer.scene import parse_scene
from raytracer.shapes import lens_kernel
from raytracer.shapes.lens import Lenses, LensSet
from raytracer.world.model import flatten

U64 = 2.0**-53
DPS = 60
NAN_SOURCES = {"invalid": "raise", "divide": "raise", "over": "raise"}
ORACLE = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BULK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# The student's lens (r 10, w 0.2), a thinner one (w = 1e-3 r), the default, the ball.
K_CASES = [0.99, 1 - 5e-4, 0.75, 0.0]


def lenses(world_from_object, k) -> Lenses:
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    full = np.concatenate([w, np.tile([0.0, 0.0, 0.0, 1.0], (len(w), 1, 1))], axis=1)
    inverse = np.linalg.inv(full)[:, :3]
    (shape,) = LensSet(
        w, inverse, np.zeros(len(w), int), k=np.asarray(k, float).reshape(-1)
    ).shapes(0)
    return shape


def random_map(rng, scale=(0.2, 5.0), shift=5.0) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = rng.uniform(*scale, 3) * rng.choice([-1.0, 1.0], 3)
    return np.concatenate([q @ np.diag(s), rng.uniform(-shift, shift, (3, 1))], axis=1)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def _object_ray(inverse, o, d):
    """The object-space ray, exactly, as mpmath vectors."""
    m = [[mp.mpf(float(x)) for x in row] for row in inverse]
    o = [mp.mpf(float(x)) for x in o]
    d = [mp.mpf(float(x)) for x in d]
    oo = [sum(m[i][j] * o[j] for j in range(3)) + m[i][3] for i in range(3)]
    dd = [sum(m[i][j] * d[j] for j in range(3)) for i in range(3)]
    return oo, dd


def exact_lens(inverse, k, o, d, t_min=0.0, t_max=mp.inf):
    """The exact nearest crossing ``t`` (or None) and how far the answer is from changing.

    Returns ``(t, slack)``: ``slack`` is the smallest of the (relative) discriminants, the
    span's length and ``t - t_min``, each as a length along the object-space ray: the
    kernel may answer either way when it is within rounding.
    """
    with mp.workdps(DPS):
        oo, dd = _object_ray(inverse, o, d)
        a = sum(x * x for x in dd)
        spans, slack = [], mp.inf
        for cz in (mp.mpf(float(k)), -mp.mpf(float(k))):
            f = [oo[0], oo[1], oo[2] - cz]
            b = sum(f[i] * dd[i] for i in range(3))
            c = sum(x * x for x in f) - 1
            disc = b * b - a * c
            # sqrt(disc) / a: the half chord, in t; small means grazing.
            slack = min(slack, mp.sqrt(abs(disc)) / a)
            if disc < 0:
                return None, slack
            spans.append(((-b - mp.sqrt(disc)) / a, (-b + mp.sqrt(disc)) / a))
        entry = max(spans[0][0], spans[1][0])
        exit_ = min(spans[0][1], spans[1][1])
        slack = min(slack, abs(exit_ - entry), abs(entry - t_min), abs(exit_ - t_min))
        if entry > exit_:
            return None, slack
        t = entry if entry > t_min else exit_
        if not (t > t_min and t < t_max):
            return None, slack
        return t, slack


def surface_residual(inverse, k, o, d, t) -> float:
    """``max_i |p - c_i| - 1`` at the exact point ``o + t d`` (world), in object units."""
    with mp.workdps(DPS):
        oo, dd = _object_ray(inverse, o, d)
        p = [oo[i] + mp.mpf(float(t)) * dd[i] for i in range(3)]
        reach = [
            mp.sqrt(p[0] ** 2 + p[1] ** 2 + (p[2] - s * mp.mpf(float(k))) ** 2) for s in (1, -1)
        ]
        return float(max(reach) - 1)


def assert_band_is_honest(shape, k, o, d, t):
    """The reported point is within half its band of its face (first order, world units)."""
    s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), np.array([t]))
    inverse = inverse_of(shape)
    with mp.workdps(DPS):
        p = [mp.mpf(float(x)) for x in s.point[:, 0]]
        m = [[mp.mpf(float(x)) for x in row] for row in inverse]
        p_obj = [sum(m[i][j] * p[j] for j in range(3)) + m[i][3] for i in range(3)]
        # Q = |p - c|^2 - 1 of the face the normal says; |L^T grad Q| converts to world.
        distance = mp.inf
        for cz in (mp.mpf(float(k)), -mp.mpf(float(k))):
            f = [p_obj[0], p_obj[1], p_obj[2] - cz]
            q = sum(x * x for x in f) - 1
            grad = np.array([2 * float(x) for x in f])
            distance = min(distance, abs(q) / np.linalg.norm(inverse[:, :3].T @ grad))
    assert float(distance) <= s.band[0] / 2


def rounding_scale(inverse, o, d, t) -> float:
    """``|o'| + |t| |d'| + 1``: the size of what the kernel adds up, in object units."""
    oo = inverse[:, :3] @ o + inverse[:, 3]
    dd = inverse[:, :3] @ d
    return float(np.linalg.norm(oo) + abs(t) * np.linalg.norm(dd) + 1)


# --------------------------------------------------------------------------------------
# Strategies


@st.composite
def lens_rays(draw, *, k=None):
    """A lens under a random map, and a ray from outside aimed at a point near it."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kk = draw(st.sampled_from(K_CASES)) if k is None else k
    m = random_map(rng)
    shape = lenses(m, kk)
    rim = np.sqrt((1 - kk) * (1 + kk))
    # Aim at a point of the lens's box, a little beyond it sometimes (misses).
    target_obj = rng.uniform(-1.3, 1.3, 3) * [rim, rim, 1 - kk]
    target = m[:, :3] @ target_obj + m[:, 3]
    distance = 10.0 ** rng.uniform(-0.5, 3)
    d = unit(rng.normal(size=3))
    o = target - distance * 5 * d
    return shape, m, kk, o, d


def cast(shape, o, d, t_min=0.0, t_max=np.inf):
    o = np.asarray(o, dtype=np.float64).reshape(3, -1)
    d = np.asarray(d, dtype=np.float64).reshape(3, -1)
    n = d.shape[1]
    with np.errstate(**NAN_SOURCES):
        return shape.intersect_all(
            o, d, np.broadcast_to(t_min, (n,)), np.broadcast_to(t_max, (n,))
        )[0]


def inverse_of(shape):
    return shape.object_cm[:, :, 0]


# --------------------------------------------------------------------------------------
# L1, L2: hits on the surface; the nearest crossing, as exact arithmetic says


@ORACLE
@given(case=lens_rays())
def test_hits_lie_on_the_surface_and_are_the_exact_nearest_crossing(case):
    shape, _, k, o, d = case
    inverse = inverse_of(shape)
    t = float(cast(shape, o, d)[0])
    t_exact, slack = exact_lens(inverse, k, o, d)
    scale = rounding_scale(inverse, o, d, t if np.isfinite(t) else 0.0)
    dd = np.linalg.norm(inverse[:, :3] @ d)
    tol = 64 * U64 * scale / dd  # in t
    if np.isfinite(t):
        assert abs(surface_residual(inverse, k, o, d, t)) <= 64 * U64 * scale
        assert_band_is_honest(shape, k, o, d, t)
    if float(slack) <= 1e3 * tol:
        return  # within rounding of grazing, the rim or the start: either answer
    if t_exact is None:
        assert np.isinf(t)
    else:
        assert np.isfinite(t)
        # The root is well separated (slack): its error is the rounding over the slope.
        assert abs(t - float(t_exact)) <= tol * (1 + scale / (float(slack) * dd))


@ORACLE
@given(case=lens_rays(), window=st.sampled_from(["open", "from inside", "short"]))
def test_t_is_the_nearest_crossing_in_range(case, window):
    shape, _, k, o, d = case
    inverse = inverse_of(shape)
    t_first = float(cast(shape, o, d)[0])
    if not np.isfinite(t_first):
        return
    if window == "from inside":  # start past the entry: the exit is next
        t_min, t_max = t_first * (1 + 1e-9), np.inf
    elif window == "short":  # end before the entry: nothing
        t_min, t_max = 0.0, t_first * (1 - 1e-9)
    else:
        t_min, t_max = 0.0, np.inf
    t = float(cast(shape, o, d, t_min, t_max)[0])
    t_exact, slack = exact_lens(inverse, k, o, d, mp.mpf(t_min), mp.mpf(t_max))
    scale = rounding_scale(inverse, o, d, t_first)
    tol = 64 * U64 * scale / np.linalg.norm(inverse[:, :3] @ d)
    if float(slack) <= 1e3 * tol:
        return
    assert (t_exact is None) == np.isinf(t)
    if t_exact is not None:
        assert abs(t - float(t_exact)) <= tol * (1 + scale / float(slack))


# --------------------------------------------------------------------------------------
# L3: spawned rays


def spawn_directions(normal, rng, n):
    """Directions with ``w . n > 0``: uniform, grazing down to 1e-16, and along n."""
    w = unit(rng.normal(size=(3, n)))
    cos = normal @ w
    w = np.where(cos < 0, w - 2 * cos * normal[:, None], w)
    tangent = unit(w - (normal @ w) * normal[:, None])
    grazing = unit(tangent + 10.0 ** rng.uniform(-16, -1, n) * normal[:, None])
    w = np.where(np.arange(n) % 3 == 0, grazing, w)
    w[:, -1] = normal
    return w[:, (normal @ w) > 0]


@BULK
@given(case=lens_rays(), seed=st.integers(0, 2**32 - 1))
def test_rays_leaving_a_hit_outwards_never_hit_the_lens_again(case, seed):
    shape, _, _, o, d = case
    t = cast(shape, o, d)
    if not np.isfinite(t[0]):
        return
    s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), t)
    normal = s.normal[:, 0]
    if normal @ d > 0:
        normal = -normal  # the side the ray came from (it started inside)
    w = spawn_directions(normal, np.random.default_rng(seed), 60)
    n = w.shape[1]
    origin = offset_origin(
        np.repeat(s.point, n, axis=1),
        np.repeat(normal[:, None], n, axis=1),
        np.repeat(s.band, n),
        w,
    )
    again = shape.intersect_all(origin, w, np.repeat(s.band, n), np.full(n, np.inf))[0]
    if s.normal[:, 0] @ d < 0:  # the ray arrived from outside: a convex lens is behind it
        assert np.isinf(again).all(), f"{np.isfinite(again).sum()} of {n} re-hits"
    else:  # from inside, going back in: the far side, never at the point left
        assert np.all(again > 1e3 * s.band[0])


@BULK
@given(case=lens_rays(), seed=st.integers(0, 2**32 - 1))
def test_rays_entering_at_a_hit_always_find_the_far_side(case, seed):
    shape, _, k, o, d = case
    t = cast(shape, o, d)
    if not np.isfinite(t[0]):
        return
    s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), t)
    outward = s.normal[:, 0]
    if outward @ d >= 0:
        return  # the ray started inside
    inward = -outward
    rng = np.random.default_rng(seed)
    w = spawn_directions(inward, rng, 30)
    w = w[:, inward @ w > 1e-3]  # not grazing: those may leave at once near the rim
    n = w.shape[1]
    origin = offset_origin(
        np.repeat(s.point, n, axis=1),
        np.repeat(outward[:, None], n, axis=1),
        np.repeat(s.band, n),
        w,
    )
    inverse = inverse_of(shape)
    through = shape.intersect_all(origin, w, np.repeat(s.band, n), np.full(n, np.inf))[0]
    for i in range(n):
        t_exact, slack = exact_lens(inverse, k, origin[:, i], w[:, i], mp.mpf(float(s.band[0])))
        if t_exact is not None and float(slack) > 1e-9:
            assert np.isfinite(through[i]), "a ray inside the lens leaked out"


def test_spawned_rays_through_the_aggregate_never_rehit():
    """End to end: SurfaceHits.spawn from a lens, back out and through it."""
    text = (
        "(Material m (ml 1)) (Lens l (radius 10) (width 0.2) (material m)) (Camera c) "
        "(G g (I c1 c) (I l1 l (S 1 2 .5) (R 30 1 1 0) (T 0 0 -5))) (Render g)"
    )
    world = flatten(parse_scene(text))
    aggregate = Aggregate(world)
    rng = np.random.default_rng(0)
    d = unit(np.array([[0.0], [0.0], [-1.0]]) + rng.uniform(-0.1, 0.1, (3, 200)))
    rays = Rays(np.zeros((3, 1)), d)
    hits = aggregate.intersect_closest(rays)
    keep = np.flatnonzero(hits.prim >= 0)
    assert keep.size > 100
    rays, hits = Rays(np.zeros((3, 1)), d[:, keep]), hits.take(keep)
    at = aggregate.surface(rays, hits)
    back = unit(at.normal + 0.5 * unit(rng.normal(size=at.normal.shape)))
    back = np.where(np.einsum("ij,ij->j", back, at.geometric) > 0, back, at.normal)
    again = aggregate.intersect_closest(Rays(at.spawn(back), back, at.band, np.inf))
    assert np.all(again.prim == -1)
    # Through the lens: the exit, well past the entry.
    through = aggregate.intersect_closest(
        Rays(at.spawn(rays.direction), rays.direction, at.band, np.inf)
    )
    assert np.all(through.prim == 0) and np.all(through.t > 1e-3)


# --------------------------------------------------------------------------------------
# L4: the hard cases


@pytest.mark.parametrize("k", K_CASES)
@settings(max_examples=40, deadline=None)
@given(
    delta=st.floats(-12, -2).map(lambda e: 10.0**e),
    phi=st.floats(0, 2 * np.pi),
    side=st.sampled_from([-1.0, 1.0]),
)
def test_axis_parallel_rays_at_the_rim_hit_inside_and_miss_outside(k, delta, phi, side):
    r = 10.0  # scaled up, as the student's lens: rim sqrt(w (r - w/4))
    shape = lenses(np.c_[r * np.eye(3), np.zeros(3)], k)
    rim = r * np.sqrt((1 - k) * (1 + k))
    d = np.array([0.0, 0.0, -side])
    for sign in (-1, 1):
        radius = rim * (1 + sign * delta)
        o = np.array([radius * np.cos(phi), radius * np.sin(phi), 5 * r * side])
        t = float(cast(shape, o, d)[0])
        if delta < 1e-9:
            assert not np.isnan(t)
            continue
        if sign > 0:
            assert np.isinf(t)
            continue
        assert np.isfinite(t)
        # No leak: the ray continued from the entry meets the far face.
        s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), np.array([t]))
        origin = offset_origin(s.point, s.normal, s.band, d.reshape(3, 1))
        exit_ = cast(shape, origin, d, s.band[0])
        assert np.isfinite(exit_[0]) and exit_[0] > s.band[0]


@pytest.mark.parametrize("k", K_CASES)
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_rays_through_the_rim_itself_are_finite(k, seed):
    rng = np.random.default_rng(seed)
    shape = lenses(np.c_[10 * np.eye(3), np.zeros(3)], k)
    rim = 10 * np.sqrt((1 - k) * (1 + k))
    phi = rng.uniform(0, 2 * np.pi, 200)
    through = np.stack([rim * np.cos(phi), rim * np.sin(phi), np.zeros(200)])
    d = unit(rng.normal(size=(3, 200)))
    o = through - 30 * d
    with np.errstate(**NAN_SOURCES):
        t = shape.intersect_pairs(np.zeros(200, int), o, d, np.zeros(200), np.full(200, np.inf))
    assert not np.isnan(t).any()
    hit = np.flatnonzero(np.isfinite(t))
    if hit.size:
        with np.errstate(**NAN_SOURCES):
            s = shape.surface(np.zeros(hit.size, int), o[:, hit], d[:, hit], t[hit])
        assert np.isfinite(s.point).all() and np.isfinite(s.band).all()
        np.testing.assert_allclose(np.linalg.norm(s.normal, axis=0), 1, rtol=1e-12)


def test_the_thin_lens_is_thin_where_the_contract_says():
    # w = 1e-3 r: the faces along the axis at +-w/2, to the last bits.
    r, w = 1e3, 1.0
    shape = lenses(np.c_[r * np.eye(3), [1.0, 2.0, 3.0]], 1 - w / (2 * r))
    t_in = cast(shape, (1, 2, 3 + 10), (0, 0, -1))[0]
    t_out = cast(shape, (1, 2, 3 - 10), (0, 0, 1))[0]
    assert t_in == pytest.approx(10 - w / 2, abs=1e-12 * r)
    assert t_out == pytest.approx(10 - w / 2, abs=1e-12 * r)


def test_rays_along_the_axis_from_either_ball_centre():
    shape = lenses(np.c_[np.eye(3), np.zeros(3)], 0.75)  # faces at z = +-0.25
    expected = {(0.75, 1.0): np.inf, (0.75, -1.0): 0.5, (-0.75, 1.0): 0.5, (-0.75, -1.0): np.inf}
    expected |= {(0.0, 1.0): 0.25, (0.0, -1.0): 0.25}
    for (z, dz), t in expected.items():
        assert cast(shape, (0, 0, z), (-0.0, 0, dz))[0] == t


# --------------------------------------------------------------------------------------
# L5: scale invariance, no NaN


@BULK
@given(case=lens_rays(), scale=st.sampled_from([1e-3, 1e3]))
def test_scaling_the_scene_scales_the_distances(case, scale):
    shape, m, k, o, d = case
    t = float(cast(shape, o, d)[0])
    inverse = inverse_of(shape)
    _, slack = exact_lens(inverse, k, o, d)
    big = m * scale
    t_scaled = float(cast(lenses(big, k), o * scale, d)[0])
    if float(slack) < 1e-6 * max(1.0, abs(t)):
        return  # a grazing ray: rounding differs with the scale
    assert np.isfinite(t) == np.isfinite(t_scaled)
    if np.isfinite(t):
        assert t_scaled / scale == pytest.approx(t, rel=1e-11)


@settings(max_examples=200, deadline=None)
@given(
    o=st.tuples(*[st.sampled_from([0.0, -0.0, 0.25, -0.75, 0.75, 1.0, 1e8, -1e-300])] * 3),
    d=st.tuples(*[st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-300, 0.6])] * 3),
    k=st.sampled_from(K_CASES),
)
@example(o=(0.0, 0.0, 0.0), d=(0.0, 0.0, 0.0), k=0.75)
@example(o=(0.0, 0.0, 0.75), d=(-0.0, 0.0, 1.0), k=0.75)
def test_no_input_gives_nan(o, d, k):
    shape = lenses(np.c_[np.eye(3), np.zeros(3)], k)
    o, d = np.array(o).reshape(3, 1), np.array(d).reshape(3, 1)
    t = cast(shape, o, d)
    assert not np.isnan(t).any()
    if np.isfinite(t[0]):
        with np.errstate(**NAN_SOURCES):
            s = shape.surface(np.array([0]), o, d, t)
        assert (
            np.isfinite(s.point).all() and np.isfinite(s.normal).all() and np.isfinite(s.band).all()
        )


def test_the_band_is_a_few_ulps_of_the_point():
    rng = np.random.default_rng(2)
    m = random_map(rng)
    shape = lenses(m, 0.9)
    o = m[:, 3] + 20 * unit(rng.normal(size=3))
    d = unit(rng.uniform(-0.05, 0.05, (3, 300)) + (m[:, 3] - o)[:, None] / 20)
    t = shape.intersect_pairs(
        np.zeros(300, int), o.reshape(3, 1), d, np.zeros(300), np.full(300, np.inf)
    )
    hit = np.isfinite(t)
    assert hit.mean() > 0.1
    s = lens_kernel.surface(
        np.repeat(m[None], hit.sum(), 0),
        np.repeat(inverse_of(shape)[None], hit.sum(), 0),
        np.full(hit.sum(), 0.9),
        o.reshape(3, 1),
        d[:, hit],
        t[hit],
    )
    size = np.abs(s.point).max(axis=0) + np.abs(m).max() * 5
    assert np.all(s.band > 0) and np.all(s.band < 1e3 * U64 * size)

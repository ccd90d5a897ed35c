"""Numerical robustness of the superquadric kernel, as properties (issue 15, ROBUSTNESS.md).

The kernel (:mod:`raytracer.shapes.superquadric_kernel`) promises, in its module notes:

* ``log G`` is evaluated to within ``ERROR_LOG_GAUGE u`` near the surface (measured
  below 8 u against mpmath);
* every reported ``t`` has ``|lG(o' + t d')| <= 2 ERROR_LOG_GAUGE u + TOLERANCE_ULPS eps
  |d lG/dt| (|o'| / |d'| + |t|)`` in exact arithmetic on the float inputs (checked with
  mpmath);
* the root is the first one: compared with the reference's dense scan
  (``tests/shapes/superquadric/reference.py``), and where the two disagree, mpmath decides:
  the earlier of the two must be on the surface (a crossing the scan stepped over, or
  a touch) if the kernel reported it, and a mere touch (a grazing ray, never more than
  1e-9 inside) if the kernel passed it by;
* rays spawned from a hit with ``SurfaceHits.spawn`` never hit the surface at their own
  point, and never hit a convex superquadric at all when they leave it outwards;
* the hard cases of issue 15: exponents 0.1 .. 4 (both), grazing rays, rays along the
  axes (onto the tips), through edges and corners, from inside; scale invariance
  x1e-3 and x1e3; float32 finite; no NaN ever.

Rays are built in object space around the unit solid (the kernel's frame) unless a test
is about the maps; magnitudes are drawn log-uniformly; bulk data inside an example
comes from a numpy generator seeded by hypothesis.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel.aggregate import Aggregate
from raytracer.core.rays import Rays
from raytracer.scene import parse_scene
from raytracer.shapes import superquadric_kernel as kernel
from raytracer.world.model import flatten
from tests.shapes.superquadric import reference as reference

U64 = 2.0**-53
EPS64 = 2.0**-52
DPS = 50
UNIT = np.eye(3, 4)[None]
PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Exponents 0.1 .. 4, log-uniform, with the classes' borders and ends pinned.
exponent = st.one_of(
    st.sampled_from([0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 4.0]),
    st.floats(math.log(0.1), math.log(4.0)).map(math.exp),
)
seeds = st.integers(0, 2**32 - 1)


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def exact_log_gauge(o, d, t, e: float, n: float) -> mp.mpf:
    """``log G`` at ``o + t d``, exactly from the floats (``a, c`` as the kernel has them)."""
    a, c = (float(v) for v in kernel.exponents(e, n))
    with mp.workdps(DPS):
        x = [
            abs(mp.mpf(float(oi)) + mp.mpf(float(t)) * mp.mpf(float(di)))
            for oi, di in zip(o, d, strict=True)
        ]
        if not any(x):
            return mp.mpf("-inf")
        q = (x[0] ** a + x[1] ** a) ** (1 / mp.mpf(a))
        return mp.log((q**c + x[2] ** c) ** (1 / mp.mpf(c)))


def cast(o, d, e, n, t_min=0.0, t_max=np.inf, dtype=np.float64) -> float:
    """The kernel's first root for one object-space ray on the unit solid."""
    a, c = kernel.exponents(np.array([e]), np.array([n]))
    o, d = np.asarray(o, dtype).reshape(3, 1), np.asarray(d, dtype).reshape(3, 1)
    t = kernel.intersect(UNIT.astype(dtype), a.astype(dtype), c.astype(dtype), o, d, t_min, t_max)
    return float(t[0])


def surface_point(direction, e, n) -> np.ndarray:
    """The point of the surface along ``direction`` from the centre (bisection on F)."""
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    lo, hi = 0.0, 2.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if reference.implicit(u * mid, e, n) < 0:
            lo = mid
        else:
            hi = mid
    return u * lo


def residual_bound(o, d, t, e, n) -> float:
    """The module's bound on ``|lG|`` at a reported root."""
    a, c = kernel.exponents(np.array([e]), np.array([n]))
    _, slope = kernel._lg_and_slope(
        [np.array([v]) for v in o], [np.array([v]) for v in d], np.array([t]), a, c, 1e-300
    )
    size = np.abs(o).max() / np.abs(d).max() + abs(t)
    scale = kernel.TOLERANCE_ULPS * EPS64 * abs(float(slope[0])) * size
    return 2 * kernel.ERROR_LOG_GAUGE * U64 + 2 * scale


def deepest_inside(o, d, e, n, t, width, count=201) -> float:
    """The smallest exact ``lG`` on ``[t - width, t + width]``: how far the ray gets in."""
    return float(
        min(exact_log_gauge(o, d, s, e, n) for s in np.linspace(t - width, t + width, count))
    )


def on_surface(o, d, e, n, t) -> bool:
    """Whether ``o + t d`` is on the surface within the bound (a crossing, or a touch)."""
    return abs(float(exact_log_gauge(o, d, t, e, n))) <= residual_bound(o, d, t, e, n)


def agrees_with_the_scan(o, d, e, n, t_min=0.0) -> None:
    """The kernel's first root against the reference's dense scan, mpmath deciding."""
    t = cast(o, d, e, n, t_min)
    found = reference.first_root(np.asarray(o, float), np.asarray(d, float), e, n, t_min, np.inf)
    r = np.inf if found is None else found
    if math.isinf(t) and math.isinf(r):
        return
    if abs(t - r) <= 1e-9 * (1 + abs(r)):
        return
    span = max(1.0, abs(r) if math.isfinite(r) else abs(t))
    if t < r:  # the kernel saw a root the scan stepped over: it must be on the surface
        assert on_surface(o, d, e, n, t), f"kernel root {t} is off the surface (scan: {r})"
    else:  # the kernel passed a root by: it must be a touch, not a way in
        depth = deepest_inside(o, d, e, n, r, 1e-6 * span)
        assert depth > -1e-9, f"kernel {t} missed the root at {r} (lG down to {depth:.3g})"


@PROPERTY
@given(
    exponent, exponent, seeds, st.integers(0, 2), st.sampled_from([0.0, 1e-12, 1e-200]),
    st.floats(-1e-3, 1e-3),
)  # fmt: skip
def test_log_gauge_is_within_its_error_near_the_surface(e, n, seed, flat, small, off):
    # Near the surface, on the creases (a zero coordinate) and near the axes (two).
    rng = np.random.default_rng(seed)
    u = rng.normal(size=3)
    u[rng.permutation(3)[:flat]] *= small
    p = surface_point(u, e, n) * (1 + off)
    a, c = kernel.exponents(np.array([e]), np.array([n]))
    logs = [np.log(np.maximum(np.abs(np.array([v])), np.finfo(float).tiny)) for v in p]
    computed = float(kernel.log_gauge(*logs, a, c)[1][0])
    exact = float(exact_log_gauge(p, np.zeros(3), 0.0, e, n))
    assert abs(computed - exact) <= 8 * U64 < kernel.ERROR_LOG_GAUGE * U64


# --------------------------------------------------------------------------------------
# Rays


def ray_at(target, rng: np.random.Generator, distance: float):
    """A ray from ``distance`` away in a random direction, through ``target``."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    origin = np.asarray(target) + distance * u
    d = np.asarray(target) - origin
    return origin, d / np.linalg.norm(d)


@PROPERTY
@given(exponent, exponent, seeds, st.floats(-1, 3), st.floats(0.3, 1.3))
def test_hits_lie_on_the_surface_within_the_bound(e, n, seed, log_distance, radial):
    rng = np.random.default_rng(seed)
    target = surface_point(rng.normal(size=3), e, n) * radial
    o, d = ray_at(target, rng, 10.0**log_distance)
    t = cast(o, d, e, n)
    if math.isfinite(t):
        residual = abs(float(exact_log_gauge(o, d, t, e, n)))
        assert residual <= residual_bound(o, d, t, e, n), (t, residual)


@PROPERTY
@given(exponent, exponent, seeds, st.floats(-0.5, 2), st.floats(0.5, 1.5))
@example(1.0, 1.0, 0, 1.0, 0.999)
@example(0.1, 0.1, 1, 1.0, 1.0)
@example(4.0, 4.0, 2, 0.5, 1.0)
def test_the_first_root_is_found(e, n, seed, log_distance, radial):
    rng = np.random.default_rng(seed)
    target = surface_point(rng.normal(size=3), e, n) * radial
    o, d = ray_at(target, rng, 10.0**log_distance)
    agrees_with_the_scan(o, d, e, n)


@PROPERTY
@given(exponent, exponent, seeds, st.integers(0, 5))
def test_rays_through_the_creases_edges_and_corners(e, n, seed, where):
    # Targets on the planes x = 0, y = 0, z = 0 (the creases of exponents above 2, the
    # edges of small ones) and on the diagonals (the corners of box-like solids).
    rng = np.random.default_rng(seed)
    u = rng.normal(size=3)
    if where < 3:
        u[where] = 0.0
    else:
        u = np.sign(u) * (1 + 1e-3 * rng.normal(size=3))
    o, d = ray_at(surface_point(u, e, n), rng, 3.0)
    agrees_with_the_scan(o, d, e, n)


@PROPERTY
@given(exponent, exponent, st.integers(0, 2), st.sampled_from([1.0, -1.0]), st.floats(1.01, 1e3))
def test_rays_along_the_axes_hit_the_tips(e, n, axis, side, distance):
    # The solid reaches the box's faces only at (+-1, 0, 0), (0, +-1, 0), (0, 0, +-1).
    o = np.zeros(3)
    o[axis] = side * distance
    d = -np.sign(o)
    d[d == 0] = -0.0  # a negative zero in the direction changes nothing
    t = cast(o, d, e, n)
    assert abs(t - (distance - 1.0)) <= 8 * EPS64 * distance


@PROPERTY
@given(exponent, exponent, seeds, st.floats(0.05, 0.97))
def test_rays_from_inside_find_the_way_out(e, n, seed, depth):
    rng = np.random.default_rng(seed)
    o = surface_point(rng.normal(size=3), e, n) * depth
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    t = cast(o, d, e, n)
    assert math.isfinite(t)  # the solid is bounded
    agrees_with_the_scan(o, d, e, n)
    if e <= 2 and n <= 2:  # convex: the way out is the only root
        assert math.isinf(cast(o + t * d + 1e-6 * d, d, e, n))


@PROPERTY
@given(exponent, exponent, seeds, st.floats(0.5, 5.0), st.floats(-1e-6, 1e-6))
def test_grazing_rays_count_either_way_and_stay_on_the_surface(e, n, seed, reach, offset):
    # Along the tangent plane of a surface point, moved in or out by a hair.
    rng = np.random.default_rng(seed)
    p = surface_point(rng.normal(size=3), e, n)
    g = reference.gradient(p, e, n)
    g /= np.linalg.norm(g)
    tangent = np.cross(g, rng.normal(size=3))
    tangent /= np.linalg.norm(tangent)
    o = p + offset * g - reach * tangent
    t = cast(o, tangent, e, n)
    assert not math.isnan(t)
    if math.isfinite(t):
        assert abs(float(exact_log_gauge(o, tangent, t, e, n))) <= residual_bound(
            o, tangent, t, e, n
        )


# --------------------------------------------------------------------------------------
# Maps, scales and spawned rays (through the scene format and the aggregate)


def one_superquadric(e, n, transforms: str):
    text = (
        "(Material m (ml 1)) (Camera c)"
        f" (Superquadric q (exponents {e:.17g} {n:.17g}) (material m))"
        f" (G g (I c1 c) (I q1 q {transforms})) (Render g)"
    )
    return flatten(parse_scene(text))


def transforms_of(rng: np.random.Generator, scale: float) -> str:
    """Random non-uniform scales (mirrored or not), rotations and a translation."""
    s = scale * 10.0 ** rng.uniform(-0.5, 0.5, size=3) * rng.choice([-1.0, 1.0], size=3)
    axis = rng.normal(size=3)
    t = rng.normal(size=3) * 3 * scale

    def numbers(*values):
        return " ".join(f"{float(v):.17g}" for v in values)

    angle = rng.uniform(-180, 180)
    return f"(S {numbers(*s)}) (R {numbers(angle, *axis)}) (T {numbers(*t)})"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(exponent, exponent, seeds, st.sampled_from([1e-3, 1.0, 1e3]))
def test_spawned_rays_never_hit_at_their_own_point(e, n, seed, scale):
    rng = np.random.default_rng(seed)
    world = one_superquadric(e, n, transforms_of(rng, scale))
    aggregate = Aggregate(world)
    m = world.of_kind("superquadric").world_from_object[0]
    targets = m[:, :3] @ np.stack([surface_point(rng.normal(size=3), e, n) for _ in range(8)]).T
    targets += m[:, 3:]
    origins = m[:, 3:] + 30 * scale * rng.normal(size=(3, 1))
    d = targets - origins
    d /= np.linalg.norm(d, axis=0)
    rays = Rays(origins, d)
    hits = aggregate.intersect_closest(rays)
    hit = np.flatnonzero(hits.prim == 0)
    if not hit.size:
        return
    rays = Rays(origins, d[:, hit])
    at = aggregate.surface(rays, hits.take(hit))
    size = np.abs(at.point).max() + scale
    for _ in range(4):
        w = rng.normal(size=(3, hit.size))
        w /= np.linalg.norm(w, axis=0)
        origin = at.spawn(w)
        again = aggregate.intersect_closest(Rays(origin, w, at.band, np.inf))
        rehit = again.prim == 0
        # Never at the point it leaves (within a millionth of the solid's size) ...
        assert np.all(~rehit | (again.t > 1e-7 * size)), again.t[rehit]
        # ... and never at all leaving a convex solid outwards.
        outwards = np.sum(w * at.geometric, axis=0) * at.outward > 0
        if e <= 2 and n <= 2:
            assert not np.any(rehit & outwards), again.t[rehit & outwards]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(exponent, exponent, seeds)
def test_scale_invariance(e, n, seed):
    rng = np.random.default_rng(seed)
    placement = transforms_of(rng, 1.0)
    u = rng.normal(size=(3, 16))
    base = None
    for k in (1e-3, 1.0, 1e3):
        world = one_superquadric(e, n, placement + f" (S {k:g} {k:g} {k:g})")
        (shape,) = world.of_kind("superquadric").shapes(0)
        m = world.of_kind("superquadric").world_from_object[0]
        origin = m[:, 3:] + 20 * k * np.ones((3, 1))
        d = (m[:, 3:] + k * u) - origin
        d /= np.linalg.norm(d, axis=0)
        t = shape.intersect_all(origin, d, np.zeros(16), np.full(16, np.inf))[0] / k
        if base is None:
            base = t
            continue
        both = np.isfinite(t) & np.isfinite(base)
        assert np.allclose(t[both], base[both], rtol=1e-9, atol=0)
        # Hit or miss agree but for grazing rays (none among these, in practice).
        assert (np.isfinite(t) == np.isfinite(base)).mean() >= 0.9


@PROPERTY
@given(exponent, exponent, seeds, st.floats(-1, 2))
def test_float32_is_finite_and_near_float64(e, n, seed, log_distance):
    rng = np.random.default_rng(seed)
    target = surface_point(rng.normal(size=3), e, n) * rng.uniform(0.5, 1.2)
    o, d = ray_at(target, rng, 10.0**log_distance)
    t32 = cast(o, d, e, n, dtype=np.float32)
    assert not math.isnan(t32)
    t64 = cast(o, d, e, n)
    if math.isfinite(t32) and math.isfinite(t64):
        # Far apart only where the two precisions see different roots (grazing, thin).
        assert abs(t32 - t64) <= 1e-3 * (1 + t64) or on_surface(o, d, e, n, t64)


@PROPERTY
@given(
    exponent,
    exponent,
    st.lists(
        st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e300, 3.0]), min_size=6, max_size=6
    ),
    st.sampled_from([(0.0, np.inf), (1.0, 1.0), (2.0, 1.0), (0.0, 0.0)]),
)
def test_degenerate_rays_never_give_nan(e, n, values, segment):
    o, d = np.array(values[:3]), np.array(values[3:])
    t = cast(o, d, e, n, *segment)
    assert not math.isnan(t)
    if not d.any():
        assert math.isinf(t)

"""Numerical robustness of the torus kernel, as properties (ROBUSTNESS.md HC21, B12).

:mod:`raytracer.shapes.torus_kernel` solves a quartic in closed form and polishes it;
these properties hold it to exact arithmetic (mpmath, ``DPS`` digits, from the exact
binary values of the float inputs, so an "error" is always the kernel's own):

* the nearest root in range is found: hit or miss agrees with the exact roots, and
  the distance is accurate to the documented bound, except where two roots are closer
  than ``AMBIGUOUS`` (object units, outer radius 1: a ray within ~1e-14 of tangency),
  which may count as a hit or a miss (SPEC.md section 9);
* hit points ``o + t d`` lie on the surface to ``16 u (1 + |o|)`` (object units);
* a ray spawned from a hit (``offset_origin``, the rule ``SurfaceHits.spawn`` applies)
  never re-hits the torus at its own point: a torus is not convex, so a spawned ray may
  legitimately meet it again, but never nearer than the chord ``2 rho sin(alpha)`` of
  the ball of radius ``rho`` (the torus's reach, ``min(r, R - r)``) tangent at the
  point, which holds no surface point (Federer); rays spawned inwards always find the
  far wall; and through the aggregate, ``SurfaceHits.spawn`` and shadow queries agree;
* the hard cases of issue 15: rays along the axis and through the hole, rays grazing
  (tangent to) the tube, a torus seen edge-on from 1e4 radii, very thin tori
  (``r = 1e-3 R``), spindle and horn tori, scale invariance x1e-3 and x1e3, float32
  worlds, and degenerate rays, all without NaN or floating-point exceptions.

Bulk data inside one example comes from a numpy generator seeded by hypothesis, so a
failure still shrinks to a reproducible seed. The kernels run under
``invalid``/``divide``/``over`` = "raise".
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.hits import offset_origin
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.scene import parse_scene
from raytracer.shapes import torus_kernel
from raytracer.world.model import flatten

U64 = 2.0**-53
DPS = 40
NAN_SOURCES = {"invalid": "raise", "divide": "raise", "over": "raise"}
# Two exact roots closer than this (object units) are a grazing ray's double root.
AMBIGUOUS = 1e-6

# mpmath's polyroots costs ~10 ms a ray: few examples of a few rays each.
ORACLE = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BULK = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Object-space radii (outer radius 1): ordinary, fat, thin (r = 1e-3 R), horn, spindle.
RING = (0.8, 0.2)
THIN = (1 / 1.001, 1e-3 / 1.001)
RINGS = st.sampled_from([RING, (0.6, 0.4), THIN, (0.9, 0.1)])
ANY_TORUS = st.sampled_from([RING, (0.6, 0.4), THIN, (0.5, 0.5), (0.3, 0.7)])
seeds = st.integers(0, 2**32 - 1)


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def exact_roots(o, d, major, minor):
    """Every root of the torus function along ``o + t d``, in mpmath: ``(real, complex)``.

    ``real`` are the real roots, sorted; ``complex`` all four roots. The quartic is
    expanded from SPEC.md's ``(|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + z^2)`` exactly.
    """
    with mp.workdps(DPS):
        o = [mp.mpf(x) for x in o]  # floats exactly, or mpf as they are
        d = [mp.mpf(x) for x in d]
        # Measured from the foot point (exactly, at DPS digits) the quartic is well
        # scaled for polyroots, which converges slowly for a far origin otherwise.
        shift = -(o[0] * d[0] + o[1] * d[1] + o[2] * d[2]) / (d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        o = [oi + shift * di for oi, di in zip(o, d, strict=True)]
        big, small = mp.mpf(float(major)), mp.mpf(float(minor))
        g0 = o[0] ** 2 + o[1] ** 2 + o[2] ** 2 + big * big - small * small
        g1 = 2 * (o[0] * d[0] + o[1] * d[1] + o[2] * d[2])
        g2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
        h0, h1 = o[0] ** 2 + o[2] ** 2, 2 * (o[0] * d[0] + o[2] * d[2])
        h2 = d[0] ** 2 + d[2] ** 2
        k = 4 * big * big
        c = [g2 * g2, 2 * g1 * g2, g1 * g1 + 2 * g0 * g2 - k * h2, 2 * g0 * g1 - k * h1]
        c.append(g0 * g0 - k * h0)
        roots = mp.polyroots(c[::-1], maxsteps=300, extraprec=300, asc=True)
        roots = [mp.mpc(z) + shift for z in roots]
        length = mp.sqrt(g2)
        real = sorted(z.real for z in roots if abs(z.imag) * length < mp.mpf(10) ** (5 - DPS))
        return real, roots, float(length)


def exact_object_ray(inverse, origin, direction):
    """The world ray carried to object space by the float map ``inverse (3, 4)``, exactly.

    Returns mpf lists (the oracle then needs no rounding of its own inputs).
    """
    with mp.workdps(DPS):
        a = [[mp.mpf(float(x)) for x in row] for row in inverse]
        o = [mp.mpf(float(x)) for x in origin]
        d = [mp.mpf(float(x)) for x in direction]
        o_obj = [sum(a[j][c] * o[c] for c in range(3)) + a[j][3] for j in range(3)]
        d_obj = [sum(a[j][c] * d[c] for c in range(3)) for j in range(3)]
        return o_obj, d_obj


def exact_distance(p, major, minor) -> float:
    """Distance of the point ``p`` (floats, taken exactly) from the surface, in mpmath."""
    with mp.workdps(DPS):
        x, y, z = (mp.mpf(float(v)) for v in p)
        rho = mp.sqrt(x * x + z * z)
        big, small = mp.mpf(float(major)), mp.mpf(float(minor))
        near = abs(mp.sqrt((rho - big) ** 2 + y * y) - small)
        far = abs(mp.sqrt((rho + big) ** 2 + y * y) - small)
        return float(min(near, far))


def check_against_exact(t, o, d, major, minor, t_min=0.0):
    """Assert the kernel's ``t`` is the nearest exact root above ``t_min``, or ambiguous.

    Returns whether the ray was decided (not a grazing ambiguity).
    """
    real, roots, length = exact_roots(o, d, major, minor)
    origin_size = math.sqrt(sum(float(x) ** 2 for x in o))
    scale = 1 + origin_size + (abs(t) * length if np.isfinite(t) else 0)

    def separation(x):  # object distance from x to the nearest other root
        others = [abs(complex(z) - complex(x)) for z in roots]
        others.remove(min(others))
        return min(others) * length

    def tolerance(x):  # the documented bound on t, in t's units
        return (1e-12 * scale + 1e-14 / max(separation(x), 1e-300)) / length

    margin = 64 * U64 * 4 * scale / length  # the kernel's own range margin, 64u (|t| + |t_foot|)
    ahead = [x for x in real if x > t_min + margin]
    grazing = [x for x in real if separation(x) < AMBIGUOUS]
    near_misses = [z.real for z in roots if abs(z.imag) > 0 and abs(z.imag) * length < AMBIGUOUS]
    if not np.isfinite(t):
        clear = [x for x in ahead if x not in grazing]
        # Missing is right when nothing clear is ahead (a root at the range's edge, or a
        # grazing pair before the first clear root, may go either way).
        assert not clear or any(x < clear[0] for x in grazing) or clear[0] - t_min <= 2 * margin, (
            f"missed the root {float(clear[0])}: real roots {[float(x) for x in real]}"
        )
        return not grazing and not near_misses
    candidates = real + near_misses
    best = min(candidates, key=lambda x: abs(float(x) - t), default=None)
    assert best is not None, f"t = {t} where no root is near: roots {roots}"
    assert abs(float(best) - t) <= tolerance(best), (
        f"t = {t!r}, exact {float(best)!r}, real roots {[float(x) for x in real]}"
    )
    skipped = [x for x in ahead if x < best - tolerance(best) and x not in grazing]
    assert not skipped, f"t = {t} skipped the nearer root {float(skipped[0])}"
    return best not in grazing and best not in near_misses


# --------------------------------------------------------------------------------------
# Rays, tori and the kernel


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


def kernel(o, d, major, minor, t_min=0.0, t_max=np.inf, maps=None):
    """The kernel on M rays against one torus in its own frame (identity map by default)."""
    o = np.asarray(o).reshape(3, -1)
    d = np.asarray(d).reshape(3, -1)
    n = max(o.shape[1], d.shape[1])
    dtype = d.dtype
    m = np.eye(3, 4, dtype=dtype) if maps is None else maps
    with np.errstate(**NAN_SOURCES):
        return torus_kernel.intersect(
            np.broadcast_to(m, (n, 3, 4)),
            np.full(n, major, dtype),
            np.full(n, minor, dtype),
            o,
            d,
            t_min,
            t_max,
        )


def surface_points(major, minor, n, rng):
    """``(3, n)`` points on the torus and their outward unit normals (object space)."""
    theta, phi = rng.uniform(0, 2 * np.pi, (2, n))
    normal = np.stack([np.cos(phi) * np.cos(theta), np.sin(phi), np.cos(phi) * np.sin(theta)])
    core = major * np.stack([np.cos(theta), np.zeros(n), np.sin(theta)])
    return core + minor * normal, normal


def object_normal(p, major):
    """The outward unit normal at object-space points ``p (3, N)`` of a ring torus."""
    rho = np.hypot(p[0], p[2])
    core = major * np.stack([p[0] / rho, np.zeros_like(rho), p[2] / rho])
    return unit(p - core)


def rays_at_torus(major, minor, n, rng, distance):
    """Rays from ``distance`` (object units) at points in or on the torus.

    Half aim at points of the bounding box, half at surface points moved along the
    normal by ``+-10^U(-12, -1) r`` (near-tangent and just-missing rays included).
    """
    o = unit(rng.normal(size=(3, n))) * distance
    box = rng.uniform(-1, 1, (3, n)) * np.array([[1.0], [minor], [1.0]])
    p, normal = surface_points(major, minor, n, rng)
    p += rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-12, -1, n) * minor * normal
    target = np.where(rng.random(n) < 0.5, box, p)
    return o, unit(target - o)


def tangent_rays(major, minor, n, rng):
    """Rays tangent to the tube at random points, shifted off it by ``+-10^U(-14, -2) r``."""
    p, normal = surface_points(major, minor, n, rng)
    tangent = unit(np.cross(normal.T, rng.normal(size=(n, 3))).T)
    p = p + rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-14, -2, n) * minor * normal
    return p - 3 * tangent, tangent


# --------------------------------------------------------------------------------------
# The nearest root (B1, B2) and the surface (B3)


@ORACLE
@given(radii=ANY_TORUS, distance=st.floats(0.15, 4.0).map(lambda e: 10.0**e), seed=seeds)
@example(radii=RING, distance=1e4, seed=0)  # edge-on or not, from 1e4 radii
@example(radii=THIN, distance=3.0, seed=1)
@example(radii=(0.3, 0.7), distance=2.0, seed=2)
def test_nearest_root_agrees_with_exact_arithmetic(radii, distance, seed):
    """From 1.4 to 1e4 outer radii away, at every kind of torus: the nearest root, or a tie."""
    rng = np.random.default_rng(seed)
    o, d = rays_at_torus(*radii, 6, rng, distance)
    t = kernel(o, d, *radii)
    for i in range(6):
        check_against_exact(t[i], o[:, i], d[:, i], *radii)


@ORACLE
@given(radii=RINGS, seed=seeds)
def test_edge_on_from_1e4_radii(radii, seed):
    """In the torus's plane from 1e4 outer radii, at points of its box and its rim."""
    rng = np.random.default_rng(seed)
    n = 6
    angle = rng.uniform(0, 2 * np.pi, n)
    height = rng.uniform(-1, 1, n) * radii[1] * 1e4 * 1e-4  # within the tube's height
    o = np.stack([1e4 * np.cos(angle), height, 1e4 * np.sin(angle)])
    target = rng.uniform(-1, 1, (3, n)) * np.array([[1.0], [radii[1]], [1.0]])
    d = unit(target - o)
    t = kernel(o, d, *radii)
    decided = [check_against_exact(t[i], o[:, i], d[:, i], *radii) for i in range(n)]
    assert sum(decided) >= n // 2


@BULK
@given(radii=ANY_TORUS, distance=st.floats(0.15, 4.0).map(lambda e: 10.0**e), seed=seeds)
@example(radii=THIN, distance=1e4, seed=0)
def test_hit_points_lie_on_the_surface(radii, distance, seed):
    """``o + t d`` is within ``16 u (1 + |o|)`` of the surface (object units)."""
    rng = np.random.default_rng(seed)
    o, d = rays_at_torus(*radii, 64, rng, distance)
    t = kernel(o, d, *radii)
    hit = np.flatnonzero(np.isfinite(t))
    assert hit.size > 16
    for i in hit:
        p = o[:, i] + t[i] * d[:, i]  # the product's rounding is within the bound too
        bound = 16 * U64 * (1 + np.linalg.norm(o[:, i]))
        assert exact_distance(p, *radii) <= bound


@ORACLE
@given(radii=ANY_TORUS, seed=seeds)
def test_rays_grazing_the_tube(radii, seed):
    """Tangent rays moved in or out by 1e-14..1e-2 r: hit or miss as exact, or a tie."""
    rng = np.random.default_rng(seed)
    o, d = tangent_rays(*radii, 6, rng)
    t = kernel(o, d, *radii)
    for i in range(6):
        check_against_exact(t[i], o[:, i], d[:, i], *radii)
        if np.isfinite(t[i]):  # whichever way a tie went, the point is on the tube
            p = o[:, i] + t[i] * d[:, i]
            assert exact_distance(p, *radii) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(
    radii=ANY_TORUS,
    rho=st.floats(0.0, 1.2),
    angle=st.floats(0.0, 2 * math.pi),
    tilt=st.floats(-16.0, -3.0).map(lambda e: 10.0**e),
    up=st.booleans(),
)
@example(radii=RING, rho=0.0, angle=0.0, tilt=0.0, up=False)
@example(radii=RING, rho=0.0, angle=0.0, tilt=0.0, up=True)
def test_rays_along_the_axis_and_through_the_hole(radii, rho, angle, tilt, up):
    """Parallel to the axis (tilted by <= 1e-3) at distance rho from it.

    Through the hole (``rho < R - r``) a ring torus is missed; over the tube
    (``R - r < rho < R + r``) the tube's wall is hit where ``(rho - R)^2 + y^2 = r^2``.
    """
    major, minor = radii
    sign = 1.0 if up else -1.0
    o = np.array([rho * math.cos(angle), -5.0 * sign, rho * math.sin(angle)])
    d = unit(np.array([tilt, sign, 0.0]))
    t = kernel(o, d, major, minor)[0]
    slack = 1e-2  # the tilt moves the ray by at most 5e-3 over the box
    if major > minor and rho < major - minor - slack:
        assert t == np.inf
    # (Near the axis of a spindle torus the ray meets the apex: a double root, a tie.)
    if abs(rho - major) < minor - slack and (major >= minor or rho > slack):
        expected = 5 - math.sqrt(minor**2 - (rho - major) ** 2)
        assert abs(t - expected) < 1e-2
        check_against_exact(t, o, d, major, minor)
    if rho > 1 + slack:
        assert t == np.inf


def test_rays_from_the_centre_meet_the_inner_wall():
    rng = np.random.default_rng(0)
    d = unit(np.stack([rng.normal(size=100), np.zeros(100), rng.normal(size=100)]))
    for major, minor in (RING, THIN, (0.6, 0.4)):
        t = kernel(np.zeros(3), d, major, minor)
        np.testing.assert_allclose(t, major - minor, rtol=1e-15)


# --------------------------------------------------------------------------------------
# Spawned rays (B4): never a re-hit at their own point


def random_map(rng, scale: float, far: float, mirror: bool):
    """A world_from_object map: rotation, non-uniform scale (maybe mirrored), translation."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    stretch = scale * 10.0 ** rng.uniform(-0.5, 0.5, 3)
    if mirror:
        stretch[rng.integers(3)] *= -1
    linear = q @ np.diag(stretch)
    world = np.concatenate([linear, rng.uniform(-1, 1, (3, 1)) * scale * far], axis=1)
    inverse = np.linalg.inv(np.vstack([world, [0, 0, 0, 1]]))[:3]
    return world, inverse


def spawned_rays(radii, world, inverse, rng, hits, per_hit, dtype=np.float64):
    """Rays spawned from ``hits`` hits, ``per_hit`` directions each, both sides, in world space.

    Returns the spawned origins and directions ``(3, K)``, each ray's ``t_min`` (its
    hit's band, as integrator.py spawns them), its object-space ``sin(alpha)``
    (``|n . d'| / |d'|``), ``|d'|``, the band in object units and whether it leaves
    outwards (by the rule's side).
    """
    major, minor = radii
    centre = world[:, 3]
    o = centre[:, None] + unit(rng.normal(size=(3, hits))) * 4 * np.abs(world[:, :3]).sum()
    p, _ = surface_points(major, minor, hits, rng)
    target = world[:, :3] @ p + centre[:, None]
    d = unit(target - o)
    o, d = o.astype(dtype), d.astype(dtype)
    w_, i_ = world.astype(dtype), inverse.astype(dtype)
    t = kernel(o, d, major, minor, maps=i_)
    hit = np.flatnonzero(np.isfinite(t))
    assert hit.size > hits // 2
    m = hit.size
    with np.errstate(**NAN_SOURCES):
        s = torus_kernel.surface(
            np.broadcast_to(w_, (m, 3, 4)),
            np.broadcast_to(i_, (m, 3, 4)),
            np.full(m, major, dtype),
            np.full(m, minor, dtype),
            o[:, hit],
            d[:, hit],
            t[hit],
        )
    # Directions: uniform, grazing (w.n down to 1e-12) and along the normal.
    w = unit(rng.normal(size=(3, m, per_hit)))
    normal = s.normal.astype(np.float64)[:, :, None]
    tangent = unit(w - np.sum(w * normal, axis=0) * normal)
    lift = rng.choice([-1.0, 1.0], (m, per_hit)) * 10.0 ** rng.uniform(-12, 0, (m, per_hit))
    w = np.where(rng.random((m, per_hit)) < 0.3, unit(tangent + lift * normal), w)
    w = w.astype(dtype)
    point = np.repeat(s.point, per_hit, axis=1)
    normals = np.repeat(s.normal, per_hit, axis=1)
    band = np.repeat(s.band, per_hit)
    w = w.reshape(3, -1)
    origin = offset_origin(point, normals, band, w)
    outward = vecmath.dot(normals, w) >= 0  # the very test offset_origin makes
    # Object-space geometry of each ray, for the reach bound.
    linear_inv = inverse[:, :3]
    p_obj = linear_inv @ point.astype(np.float64) + inverse[:, 3:]
    n_obj = object_normal(p_obj, major)
    d_obj = linear_inv @ w.astype(np.float64)
    length = np.linalg.norm(d_obj, axis=0)
    sin_alpha = np.abs(np.sum(n_obj * d_obj, axis=0)) / length
    band_obj = band.astype(np.float64) * np.linalg.norm(linear_inv, 2)
    return origin, w, band, sin_alpha, length, band_obj, outward


def assert_no_rehit(t, radii, sin_alpha, length, band_obj, outward):
    """No hit nearer than the tangent ball's chord; inward rays all find the far wall."""
    major, minor = radii
    reach = min(minor, major - minor)
    chord = np.where(outward, 2 * reach, 2 * minor) * sin_alpha
    travelled = np.where(np.isfinite(t), t, np.inf) * length  # object units
    # A chord shorter than AMBIGUOUS (a ray within ~1e-6 / rho rad of the tangent
    # plane) makes the roots behind and ahead of the origin a near-double pair: a tie.
    rehit = (travelled < chord * (1 - 1e-9) - 8 * band_obj) & (chord > AMBIGUOUS)
    assert not rehit.any(), (
        f"{rehit.sum()} re-hits: travelled {travelled[rehit][:4]}, chord {chord[rehit][:4]}"
    )
    # Inwards, a ray is inside the solid and must leave it (unless it grazes).
    lost = ~outward & ~np.isfinite(t) & (2 * minor * sin_alpha > 10 * AMBIGUOUS)
    assert not lost.any(), f"{lost.sum()} inward rays found no far wall"


@BULK
@given(
    radii=RINGS,
    scale=st.floats(-3.0, 3.0).map(lambda e: 10.0**e),
    far=st.sampled_from([0.0, 10.0, 1e3]),
    mirror=st.booleans(),
    seed=seeds,
)
@example(radii=THIN, scale=1.0, far=0.0, mirror=False, seed=0)
@example(radii=RING, scale=1e-3, far=1e3, mirror=True, seed=1)
@example(radii=RING, scale=1e3, far=1e3, mirror=False, seed=2)
def test_spawned_rays_never_rehit_their_own_point(radii, scale, far, mirror, seed):
    """B4/HC21: 0 re-hits over 24 hits x 32 directions (both sides, a third grazing).

    Tori under rotated, non-uniformly scaled (maybe mirrored) maps, 1e-3..1e3 in size, up
    to 1e3 sizes from the origin; ``t_min`` is the hit's band, as the integrator's.
    """
    rng = np.random.default_rng(seed)
    world, inverse = random_map(rng, scale, far, mirror)
    origin, w, band, sin_alpha, length, band_obj, outward = spawned_rays(
        radii, world, inverse, rng, 24, 32
    )
    t = kernel(origin, w, *radii, t_min=band, maps=inverse)
    assert_no_rehit(t, radii, sin_alpha, length, band_obj, outward)
    # From t_min = 0 (a ray that does not know its band) too.
    t0 = kernel(origin, w, *radii, t_min=0.0, maps=inverse)
    assert_no_rehit(t0, radii, sin_alpha, length, band_obj, outward)


@BULK
@given(radii=st.sampled_from([RING, (0.6, 0.4)]), mirror=st.booleans(), seed=seeds)
def test_float32_spawned_rays_never_rehit(radii, mirror, seed):
    """B4 in float32 (tori of size ~1 within 10 of the origin)."""
    rng = np.random.default_rng(seed)
    world, inverse = random_map(rng, 1.0, 10.0, mirror)
    origin, w, band, sin_alpha, length, band_obj, outward = spawned_rays(
        radii, world, inverse, rng, 24, 32, dtype=np.float32
    )
    t = kernel(origin, w, *radii, t_min=band, maps=inverse.astype(np.float32))
    assert t.dtype == np.float32
    assert_no_rehit(t, radii, sin_alpha, length, band_obj, outward)


@ORACLE
@given(radii=ANY_TORUS, mirror=st.booleans(), seed=seeds)
def test_spawned_rays_find_the_torus_again_where_exact_arithmetic_does(radii, mirror, seed):
    """A torus is not convex: a spawned ray's next hit on it is the exact one (or a tie)."""
    rng = np.random.default_rng(seed)
    world, inverse = random_map(rng, 1.0, 3.0, mirror)
    origin, w, band, *_ = spawned_rays(radii, world, inverse, rng, 4, 2)
    t = kernel(origin, w, *radii, t_min=band, maps=inverse)
    for i in range(t.size):
        # The exact ray in object space, from the float map taken exactly.
        o, d = exact_object_ray(inverse, origin[:, i], w[:, i])
        check_against_exact(t[i], o, d, *radii, t_min=band[i])


@settings(max_examples=12, deadline=None)
@given(
    radii=st.sampled_from(["(major 1) (minor .25)", "(major 1) (minor .001)"]),
    scale=st.sampled_from([1e-3, 1.0, 1e3]),
    seed=seeds,
)
def test_spawned_rays_leave_cleanly_through_the_aggregate(radii, scale, seed):
    """End to end: camera rays, ``SurfaceHits.spawn`` (same side, as mirror and shadow
    rays), then the nearest hit and the shadow query agree and respect the reach."""
    place = f"(S {scale} {scale * 0.7} {scale}) (R 30 1 0 0) (T 0 0 {-3 * scale})"
    text = (
        f"(Material m (ml 1)) (Torus t {radii} (material m)) (Camera c) "
        f"(G g (I c1 c) (I t1 t {place})) (Render g)"
    )
    world = flatten(parse_scene(text))
    aggregate = Aggregate(world)
    tori = world.of_kind("torus")
    major, minor = float(tori.major[0]), float(tori.minor[0])
    rng = np.random.default_rng(seed)
    p, _ = surface_points(major, minor, 64, rng)
    target = tori.world_from_object[0, :, :3] @ p + tori.world_from_object[0, :, 3:]
    eye = np.zeros((3, 1))
    camera = Rays(eye, unit(target))
    with np.errstate(**NAN_SOURCES):
        at = aggregate.surface(camera, aggregate.intersect_closest(camera))
    seen = np.flatnonzero(at.prim == 0)
    assert seen.size > 32
    point, normal, band = at.point[:, seen], at.geometric[:, seen], at.band[seen]
    # Directions on the side the camera rays came from, as mirror and shadow rays go.
    w = unit(rng.normal(size=(3, seen.size)))
    cos = vecmath.dot(w, normal)
    w = np.where(cos < 0, w - 2 * cos * normal, w)
    origin = offset_origin(point, normal, band, w)
    with np.errstate(**NAN_SOURCES):
        hit = aggregate.intersect_closest(Rays(origin, w, band, np.inf))
        blocked = aggregate.intersect_any(ShadowBatch(origin, w, band, np.inf))
    np.testing.assert_array_equal(blocked, hit.prim == 0)
    inverse = tori.object_from_world[0]
    p_obj = inverse[:, :3] @ point + inverse[:, 3:]
    d_obj = inverse[:, :3] @ w
    length = np.linalg.norm(d_obj, axis=0)
    sin_alpha = np.abs(np.sum(object_normal(p_obj, major) * d_obj, axis=0)) / length
    band_obj = band * np.linalg.norm(inverse[:, :3], 2)
    assert_no_rehit(hit.t, (major, minor), sin_alpha, length, band_obj, np.ones(seen.size, bool))


# --------------------------------------------------------------------------------------
# Scale, precision, degenerate input


@BULK
@given(radii=ANY_TORUS, scale=st.sampled_from([1e-3, 1e3]), seed=seeds)
def test_scale_invariance(radii, scale, seed):
    """The torus and the rays scaled together by 1e-3 or 1e3: the same hits, t scaled."""
    rng = np.random.default_rng(seed)
    o, d = rays_at_torus(*radii, 200, rng, 3.0)
    t = kernel(o, d, *radii)
    maps = np.eye(3, 4) / scale  # object_from_world of the scaled torus
    scaled = kernel(o * scale, d, *radii, maps=maps)
    both = np.isfinite(t) & np.isfinite(scaled)
    # Hit or miss may differ only for rays within the tangency tie band.
    assert (np.isfinite(t) != np.isfinite(scaled)).sum() <= 2
    np.testing.assert_allclose(scaled[both], scale * t[both], rtol=1e-9)


@BULK
@given(radii=ANY_TORUS, distance=st.floats(0.15, 2.0).map(lambda e: 10.0**e), seed=seeds)
def test_float32_rays_are_finite_and_close(radii, distance, seed):
    """float32 rays and tori: no NaN, the hits of float64 within float32 rounding."""
    rng = np.random.default_rng(seed)
    o, d = rays_at_torus(*radii, 200, rng, distance)
    t64 = kernel(o, d, *radii)
    t32 = kernel(o.astype(np.float32), d.astype(np.float32), *radii)
    assert t32.dtype == np.float32 and not np.isnan(t32).any()
    both = np.isfinite(t64) & np.isfinite(t32)
    assert (np.isfinite(t64) != np.isfinite(t32)).mean() < 0.05  # grazing rays may differ
    # float32 inputs are the float64 ones rounded: 2^-24 |o| of error moves the hit by
    # about that (much more for the rays aimed within 1e-12 r of tangency).
    close = np.abs(t32[both] - t64[both]) <= 1e-5 * (1 + distance)
    assert close.mean() > 0.9


def test_degenerate_rays_never_give_nan_or_raise():
    o = np.array(
        [[0.0, 1e30, -1e300, 5.0, 0.0, 2.0, 0.8], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0] * 7]
    )
    d = np.array(
        [[0.0, -1.0, 1.0, 1e-300, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0], [0.0] * 7]
    )
    t_min = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0])
    t_max = np.array([np.inf, np.inf, np.inf, np.inf, np.inf, 1.0, np.inf])
    for radii in (RING, THIN, (0.3, 0.7)):
        t = kernel(o, d, *radii, t_min=t_min, t_max=t_max)
        assert not np.isnan(t).any()
        # Zero direction, hopelessly far, empty range: no hit.
        assert t[0] == np.inf and t[5] == np.inf
        # From x = 0.8 straight up: inside the tube of a ring torus, its top.
        if radii == RING:
            assert t[6] == pytest.approx(0.2, rel=1e-15)
    assert kernel(np.zeros((3, 0)), np.zeros((3, 0)), *RING).shape == (0,)

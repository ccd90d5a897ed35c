"""Numerical robustness of the sphere and ellipsoid kernels, as properties (ROBUSTNESS.md).

The hard cases HC1-HC3, HC6-HC9, HC11-HC13 and HC19 as they apply to round spheres
(:mod:`raytracer.shapes.spheres`) and ellipsoids (:mod:`raytracer.shapes.ellipsoids`),
checked against the bar B1-B5:

* B1  hit or miss agrees with exact arithmetic outside the tangency band ``4u(|f| + r)``;
* B2  the distance ``t`` is accurate (8u relative for non-grazing camera rays; a bound
      derived from the rounding of the inputs everywhere else);
* B3  the re-projected hit point lies on the sphere to ``4u(|c| + r)``;
* B4  a ray spawned from any hit, in any direction with ``w.n > 0``, never hits the
      primitive it leaves: exactly zero re-hits;
* B5  a concentric shell at a gap ``g r >= 64u(|p| + r)`` is never missed.

Reference values are computed with mpmath (``DPS`` digits) from the exact binary values
of the float inputs, so an "error" is always the kernel's own, never the test's.
Magnitudes are drawn log-uniformly (``10**U(-k, k)``, pbrt's ``pExp``) with random
signs; explicit ``@example``s pin exact zeros, ``-0.0``, axis directions and exact
tangency. Bulk data inside one example (many spawned directions per hit) comes from a
numpy generator seeded by hypothesis, so a failure still shrinks to a reproducible
seed.

Which modules: most tests call the kernels :mod:`raytracer.shapes.spheres` and
:mod:`raytracer.shapes.ellipsoids` directly; the end-to-end ones (B4 through the
:class:`~raytracer.accel.aggregate.Aggregate` and ``SurfaceHits.spawn``, the B5 shells,
:func:`raytracer.cast_rays` on degenerate rays, the loader refusing zero radii) sit beside
them in each bar's section, and every test shares the exact-arithmetic oracle and the
strategies below, so the file is kept whole, organised by the bar rather than by module.
Spawned origins come from :func:`raytracer.core.hits.offset_origin` with each ray's direction
(the side by ``sign(n . w)``), through the aggregate from ``SurfaceHits.spawn`` with
``same_side=True``, the integrator's rule for mirror and shadow rays.

Floating-point exceptions: the kernels run under ``invalid``/``divide``/``over`` =
"raise" (the NaN and inf sources of HC13/HC19); gradual underflow to zero is harmless
here and left alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from raytracer import cast_rays
from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.errors import SceneError
from raytracer.core.hits import offset_origin
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.scene import parse_scene
from raytracer.shapes import ellipsoids, spheres
from raytracer.world.model import flatten
from tests.helpers import make_world

U64 = 2.0**-53
U32 = 2.0**-24
DPS = 80  # enough for |f|/r up to 1e16 after the cancellation in |f|^2 - (f.d)^2
NAN_SOURCES = {"invalid": "raise", "divide": "raise", "over": "raise"}

# One settings object per kind of property: the mpmath oracle costs ~0.3 ms a call.
ORACLE = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BULK = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def _mp(values) -> list:
    return [mp.mpf(float(x)) for x in np.ravel(values)]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@dataclass(frozen=True)
class ExactRay:
    """The exact intersection of the line ``o + t d`` with a (unit-sphere-frame) quadric.

    ``roots`` are the two roots in ascending order (empty: the line misses); ``impact``
    is the distance of the line from the centre and ``f_norm`` that of the origin, both
    in the frame the quadric is a sphere of radius ``radius`` in.
    """

    roots: tuple
    impact: mp.mpf
    f_norm: mp.mpf
    radius: mp.mpf

    def nearest(self, t_min=0.0, t_max=math.inf):
        """The smallest root in ``(t_min, t_max)``, or None."""
        inside = [t for t in self.roots if t_min < t < t_max]
        return min(inside) if inside else None


def _exact(f, d, radius) -> ExactRay:
    a = _dot(d, d)
    b = _dot(f, d)
    ff = _dot(f, f)
    disc = b * b - a * (ff - radius * radius)
    roots = ()
    if disc >= 0:
        s = mp.sqrt(disc)
        roots = ((-b - s) / a, (-b + s) / a)
    impact = mp.sqrt(max(ff - b * b / a, mp.mpf(0)))
    return ExactRay(roots, impact, mp.sqrt(ff), radius)


def exact_sphere(c, r, o, d) -> ExactRay:
    """Exact roots of ``|o + t d - c| = r`` for the float values given (d need not be unit)."""
    with mp.workdps(DPS):
        cm, om, dm = _mp(c), _mp(o), _mp(d)
        return _exact([om[i] - cm[i] for i in range(3)], dm, mp.mpf(float(r)))


def exact_ellipsoid(object_from_world, o, d) -> ExactRay:
    """Exact roots of ``|A (o + t d) + a| = 1`` for the float matrix ``[A | a]`` given."""
    with mp.workdps(DPS):
        m = [_mp(row) for row in np.asarray(object_from_world)]
        om, dm = _mp(o), _mp(d)
        fo = [_dot(m[i][:3], om) + m[i][3] for i in range(3)]
        do = [_dot(m[i][:3], dm) for i in range(3)]
        return _exact(fo, do, mp.mpf(1))


def sphere_band(exact: ExactRay, u: float) -> float:
    """B1's tangency band ``4u(|f| + r)``: where float arithmetic cannot tell hit from miss."""
    return 4 * u * float(exact.f_norm + exact.radius)


def ellipsoid_band(object_from_world, o, d, exact: ExactRay, u: float) -> float:
    """B1's band for an ellipsoid, in its unit-sphere frame.

    Mapping the ray there rounds the origin by ``u (|A||o| + |a|)`` per component and the
    direction by ``u |A||d|``, which moves the line near the sphere by up to
    ``u(||A||o| + |a|| + |t_c| ||A||d||)`` (``t_c`` its closest approach): the same
    ``4u(|f| + r)`` band as a round sphere's, with those terms for ``|f|`` and ``r = 1``.
    """
    m = np.abs(np.asarray(object_from_world, dtype=np.float64))
    o_terms = np.linalg.norm(m[:, :3] @ np.abs(o) + m[:, 3])
    d_terms = np.linalg.norm(m[:, :3] @ np.abs(d))
    d_obj = np.asarray(object_from_world)[:, :3] @ d
    t_closest = abs(
        float((np.asarray(object_from_world)[:, :3] @ o + object_from_world[:, 3]) @ d_obj)
    )
    t_closest /= float(d_obj @ d_obj)
    return 4 * u * (o_terms + t_closest * d_terms + 1.0)


# --------------------------------------------------------------------------------------
# Kernels on single rays


def sphere_t(c, r, o, d, t_min=0.0, t_max=math.inf) -> float:
    dtype = np.asarray(o).dtype.type
    with np.errstate(**NAN_SOURCES):
        t = spheres.intersect(
            np.asarray(c)[:, None],
            np.array([r], dtype=dtype),
            np.asarray(o)[:, None],
            np.asarray(d)[:, None],
            dtype(t_min),
            dtype(t_max),
        )
    assert t.dtype == dtype
    return float(t[0])


def sphere_surface(c, r, o, d, t):
    dtype = np.asarray(o).dtype.type
    with np.errstate(**NAN_SOURCES):
        return spheres.surface(
            np.asarray(c)[:, None],
            np.array([r], dtype=dtype),
            np.asarray(o)[:, None],
            np.asarray(d)[:, None],
            np.array([t], dtype=dtype),
        )


def ellipsoid_t(object_from_world, o, d, t_min=0.0, t_max=math.inf) -> float:
    with np.errstate(**NAN_SOURCES):
        t = ellipsoids.intersect(
            np.asarray(object_from_world)[None], o[:, None], d[:, None], t_min, t_max
        )
    return float(t[0])


def normalize(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


# --------------------------------------------------------------------------------------
# Worlds built directly from arrays (exact control over every matrix): make_world,
# from sphere_worlds


def round_sphere_map(c, r):
    return np.concatenate([r * np.eye(3), np.asarray(c, dtype=np.float64)[:, None]], axis=1)


# --------------------------------------------------------------------------------------
# Strategies


def log_uniform(lo: float, hi: float):
    """``10**U(lo, hi)``: magnitudes spread evenly over the decades (pbrt's ``pExp``)."""
    return st.floats(lo, hi).map(lambda e: 10.0**e)


def signed(lo: float, hi: float):
    return st.tuples(st.sampled_from((-1.0, 1.0)), log_uniform(lo, hi)).map(lambda p: p[0] * p[1])


def coordinates(lo: float, hi: float):
    return st.one_of(st.sampled_from((0.0, -0.0)), signed(lo, hi))


def points(lo: float, hi: float):
    return st.tuples(*[coordinates(lo, hi)] * 3).map(np.array)


def _axis_vector(p) -> np.ndarray:
    axis, sign, zeros = p
    v = np.array([zeros[0], zeros[1], zeros[2]])
    v[axis] = sign
    return v


axis_vectors = st.tuples(
    st.integers(0, 2), st.sampled_from((-1.0, 1.0)), st.tuples(*[st.sampled_from((0.0, -0.0))] * 3)
).map(_axis_vector)


def _spherical(p) -> np.ndarray:
    z, phi = p
    rho = math.sqrt(max(0.0, 1.0 - z * z))
    return normalize([rho * math.cos(phi), rho * math.sin(phi), z])


# Uniform on the sphere (no rejection: hypothesis likes to draw zeros).
general_vectors = st.tuples(st.floats(-1, 1), st.floats(0, 2 * math.pi)).map(_spherical)

unit_vectors = st.one_of(axis_vectors, general_vectors)


def perpendicular(w, z):
    """A unit vector perpendicular to unit ``w``, from a helper vector ``z``."""
    v = np.cross(w, z)
    if np.linalg.norm(v) < 1e-3:
        v = np.cross(w, np.eye(3)[np.argmin(np.abs(w))])
    return normalize(v)


@st.composite
def sphere_rays(
    draw,
    *,
    distance=(0.05, 12.0),
    inside=True,
    impact=(0.0, 2.0),
    tangent=True,
    away=True,
    center=(-3.0, 5.75),
    radius=(-4.0, 4.0),
    unit=False,
):
    """``(c, r, o, d)``: a sphere and a unit-direction ray, float64.

    The origin is at ``10**U(distance)`` radii from the centre (or, with ``inside``,
    ``10**U(-3, -0.05)``, inside) and the ray is aimed past the centre at an impact of
    ``U(impact)`` radii, or at ``1 +- 10**U(-15, -1)`` radii with ``tangent`` (the
    grazing rays of HC2); ``away`` may turn it round. ``|c| <= 1e6`` for the default
    ``center``, radii ``10**U(radius)``; ``unit``: the unit sphere at the origin.
    """
    c = np.zeros(3) if unit else draw(points(*center))
    r = 1.0 if unit else draw(log_uniform(*radius))
    where = [log_uniform(*distance)] + ([log_uniform(-3.0, -0.05)] if inside else [])
    k = draw(st.one_of(*where))
    w = draw(unit_vectors)
    v = perpendicular(w, draw(general_vectors))
    aims = [st.floats(*impact)]
    if tangent:
        aims.append(
            st.tuples(st.sampled_from((-1.0, 1.0)), log_uniform(-15, -1)).map(
                lambda p: 1.0 + p[0] * p[1]
            )
        )
    s = draw(st.one_of(*aims))
    o = c + (k * r) * w
    d = normalize(c + (s * r) * v - o)
    if away and draw(st.booleans()):
        d = -d
    return c, r, o, d


@st.composite
def float32_sphere_rays(draw, *, impact=(0.0, 2.0)):
    """``(c, r, o, d)`` in float32, where B10 promises float32 works.

    Coordinates ``<= 1e3``, ``D/r <= 1e3``, and ``u |coordinate| <= 1e-4 r`` (the
    renderer's own float32 safety rule, :func:`raytracer.jobs.render.warn_if_float32_unsafe`).
    """
    c = draw(points(-3.0, 2.0))
    r = draw(log_uniform(0.0, 2.0))
    distance = draw(st.floats(math.log10(1.12 * r), 3.0))
    w = draw(unit_vectors)
    v = perpendicular(w, draw(general_vectors))
    s = draw(
        st.one_of(
            st.floats(*impact),
            st.tuples(st.sampled_from((-1.0, 1.0)), log_uniform(-7, -1)).map(
                lambda p: 1.0 + p[0] * p[1]
            ),
        )
    )
    o = c + 10.0**distance * w
    d = normalize(c + (s * r) * v - o)
    return c.astype(np.float32), np.float32(r), o.astype(np.float32), d.astype(np.float32)


def axis_angle_rotation(axis, angle) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` about unit ``axis``."""
    k = np.asarray(axis, dtype=np.float64)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return (
        math.cos(angle) * np.eye(3)
        + math.sin(angle) * cross
        + (1 - math.cos(angle)) * np.outer(k, k)
    )


rotations = st.one_of(
    st.just(np.eye(3)),
    st.tuples(general_vectors, st.floats(0, math.pi)).map(lambda p: axis_angle_rotation(*p)),
)


@st.composite
def ellipsoid_maps(draw, *, scale=4.0, center=(-3.0, 4.0)):
    """``(world_from_object, object_from_world)``: R S, per-axis scales ``10**U(-scale, scale)``."""
    scales = np.array([draw(log_uniform(-scale, scale)) for _ in range(3)])
    linear = draw(rotations) * scales
    c = draw(points(*center))
    world = np.concatenate([linear, c[:, None]], axis=1)
    inv = np.linalg.inv(linear)
    return world, np.concatenate([inv, (-inv @ c)[:, None]], axis=1)


def rays_at_ellipsoid(world_from_object, rng, n, *, distance=(0.3, 3.0), depth=0.999):
    """``n`` rays from outside aimed at random interior points (object radius <= depth)."""
    linear, c = world_from_object[:, :3], world_from_object[:, 3]
    extent = np.linalg.norm(linear, axis=1).max()
    away = normalize(rng.normal(size=(3, n)))
    o = c[:, None] + extent * 10.0 ** rng.uniform(*distance, n) * away
    inner = normalize(rng.normal(size=(3, n))) * depth * rng.random(n) ** (1 / 3)
    d = normalize(linear @ inner + c[:, None] - o)
    return o, d


def spawn_directions(normal, rng, n):
    """Directions with ``w.n > 0`` as computed in float: uniform, grazing and along n.

    ``normal`` is ``(3, M)``; returns ``(3, M, n)``. A third of them graze the surface
    with ``w.n`` down to ``1e-16`` (the terminator, where acne lives).
    """
    m = normal.shape[1]
    w = normalize(rng.normal(size=(3, m, n)))
    cos = np.einsum("im,imk->mk", normal, w)
    w = np.where(cos < 0, w - 2 * cos * normal[:, :, None], w)
    tangent = normalize(w - np.einsum("im,imk->mk", normal, w) * normal[:, :, None])
    lift = 10.0 ** rng.uniform(-16, -1, (m, n))
    grazing = normalize(tangent + lift * normal[:, :, None])
    w = np.where(np.arange(n) % 3 == 0, grazing, w)
    w[:, :, -1] = normal
    return w.astype(normal.dtype)


def facing_dot(normal, w):
    return np.einsum("im,imk->mk", normal, w.astype(np.float64))


def spawn(s, w):
    """Rays ``w (3, M, K)`` spawned from the M hits of a Surface ``s`` (outward normals).

    Each origin is moved off the surface to the side its ray leaves to, by
    :func:`raytracer.core.hits.offset_origin` (what ``SurfaceHits.spawn`` does): outwards
    where ``n.w >= 0`` in the working precision. Returns ``(origins (3, M, K), leaving
    (M, K))``: ``leaving`` marks the rays with ``w.n > 0`` (in float64, as
    :func:`spawn_directions` promises them) that the rule sends out. The rule may send such
    a ray in only where its ``w.n`` is within the dot product's rounding (``<= 8 eps``) of
    0: a ray in the tangent plane to working precision (float32 has many, with ``w.n``
    down to 1e-16), which the renderer then treats as a transmitted ray.
    """
    n = s.normal[:, :, None]
    origins = offset_origin(s.point[:, :, None], n, s.band[:, None], w)
    cos = facing_dot(s.normal, w)
    sent_out = vecmath.dot(n, w) >= 0  # the test offset_origin makes
    misjudged = (cos > 0) & ~sent_out
    assert not (misjudged & (cos > 8 * np.finfo(w.dtype).eps)).any()
    return origins, (cos > 0) & sent_out


def ray(c, r, o, d):
    """An explicit example for the ``sphere_rays`` strategies."""
    return (
        np.array(c, dtype=np.float64),
        float(r),
        np.array(o, dtype=np.float64),
        normalize(np.array(d, dtype=np.float64)),
    )


# --------------------------------------------------------------------------------------
# B1: hit or miss (HC1 small/far spheres, HC2 grazing rays, HC8 far from the origin,
# HC12 huge t)


@ORACLE
@given(case=sphere_rays())
@example(case=ray((0, 0, 0), 0.1, (-1e7, 0.095, 0), (1, 0, 0)))  # pytracer #22: a hit
@example(case=ray((0, 0, 0), 0.1, (-1e7, 0.105, 0), (1, 0, 0)))  # ... and a miss
@example(case=ray((0, 0, 0), 1e-3, (0, 1e-3 * 0.999, 1e4), (0, 0, -1)))  # HC1 (b)
@example(case=ray((0, 0, 0), 1.0, (0, 0, 1e15), (0, 0, -1)))  # HC12: t = 1e15 - 1
@example(case=ray((1e4, 1e4, 1e4), 1.0, (1e4, 1e4, 1e4 + 10), (-0.0, 0.0, -1)))  # HC8
@example(case=ray((0, 0, 0), 1.0, (0, 0, 0), (0, 0, 1)))  # origin at the centre
@example(case=ray((0, 0, 0), 1.0, (1, 0, 5), (0, 0, -1)))  # exact tangency: in the band
@example(case=ray((-0.0, 0, 0), 1.0, (0, -0.0, 5), (-0.0, -0.0, -1)))  # signed zeros
def test_hit_or_miss_agrees_with_exact_arithmetic(case):
    """B1: classification agrees with mpmath outside the band ``4u(|f| + r)``.

    D/r up to 1e12, radii 1e-4..1e4, ``|c|`` up to 1e6, origins inside and outside,
    rays aimed at every impact parameter in ``[0, 2r]``, grazing ones down to
    ``1e-15 r`` from tangency, and rays pointing away.
    """
    c, r, o, d = case
    t = sphere_t(c, r, o, d)
    assert not math.isnan(t) and (t > 0 or t == math.inf)
    exact = exact_sphere(c, r, o, d)
    if abs(exact.impact - exact.radius) <= sphere_band(exact, U64):
        return  # inside the band only "no NaN, t > 0 or a miss" is promised
    expected = exact.nearest()
    assert (expected is not None) == math.isfinite(t), (
        f"{'missed' if expected is not None else 'false hit'}: impact/r - 1 = "
        f"{float(exact.impact / exact.radius - 1):.3g}, exact t = {expected}, got {t}"
    )


@ORACLE
@given(case=float32_sphere_rays())
def test_float32_hit_or_miss_agrees_with_exact_arithmetic(case):
    """B1 in float32 (B10): within ``|coords| <= 1e3``, ``D/r <= 1e3``, band with u = 2^-24."""
    c, r, o, d = case
    t = sphere_t(c, r, o, d)
    assert not math.isnan(t)
    exact = exact_sphere(c, r, o, d)
    if abs(exact.impact - exact.radius) <= sphere_band(exact, U32):
        return
    assert (exact.nearest() is not None) == math.isfinite(t)


def test_exact_tangency_with_exact_inputs_gives_the_double_root():
    """HC2: a tangent ray whose arithmetic is exact touches at the double root, finitely."""
    assert (
        sphere_t((0.0, 0.0, 0.0), 1.0, np.array([1.0, 0.0, 5.0]), np.array([0.0, 0.0, -1.0])) == 5.0
    )
    # 1 ulp inside the silhouette: disc = 2^-52 > 0, the hit is a hair before the tangent point
    r = np.nextafter(1.0, 2.0)
    t = sphere_t(np.zeros(3), r, np.array([1.0, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]))
    assert 5.0 - 1e-7 < t <= 5.0


# --------------------------------------------------------------------------------------
# B2: distances


@ORACLE
@given(
    case=sphere_rays(
        distance=(math.log10(2.0), 12.0), inside=False, impact=(0.0, 0.8), tangent=False, away=False
    )
)
@example(case=ray((0, 0, 0), 0.1, (-1e7, 0.05, 0), (1, 0, 0)))
@example(case=ray((1e4, 1e4, 1e4), 1.0, (1e4 + 3, 1e4 + 4, 1e4 + 1e3), normalize((-3, -4, -1e3))))
def test_camera_ray_distance_within_8_ulps(case):
    """B2: relative error of t <= 8u for non-grazing rays from 2r or more (camera rays).

    Non-grazing: impact parameter <= 0.8 r. This is the regime ROBUSTNESS.md measured
    (max 2.4e-16); rays from closer in are held to the derived bound of the next test.
    """
    c, r, o, d = case
    exact = exact_sphere(c, r, o, d)
    assume(exact.impact <= 0.8 * exact.radius)
    t_star = exact.nearest()
    t = sphere_t(c, r, o, d)
    assert math.isfinite(t)
    error = abs(mp.mpf(t) - t_star) / t_star
    assert error <= 8 * U64, f"relative error {float(error / U64):.2f} u"


def distance_bound(exact: ExactRay, t_star, u: float):
    """B2 for any origin: ``8u t* + K 4u(|f| + r)``, ``K = 1 + b / sqrt(r^2 - b^2)``.

    Rounding ``f = o - c`` and ``C = |f|^2 - r^2`` moves the sphere against the ray by
    up to ``4u(|f| + r)`` (the same quantity as B1's band); ``K`` is how much that moves
    the near or far root for impact parameter b (``|dt/df|``), ``<= 7/3`` for
    ``b <= 0.8 r``; ``8u t*`` is B2's own budget for the solve.
    """
    b, r = exact.impact, exact.radius
    k = 1 + b / mp.sqrt(r * r - b * b)
    return 8 * u * t_star + k * 4 * u * (exact.f_norm + r)


@ORACLE
@given(
    case=sphere_rays(distance=(0.05, 12.0), impact=(0.0, 0.8), tangent=False),
    window=st.sampled_from(["open", "between roots", "before near root"]),
)
@example(case=ray((0, 0, 0), 1.0, (0, 0, 0), (0, 0, 1)), window="open")
@example(case=ray((5, 5, 5), 2.0, (5, 5, 5), normalize((1, 2, 3))), window="open")
def test_t_is_the_nearest_root_in_range(case, window):
    """t is the nearest exact root in ``(t_min, t_max)``, within :func:`distance_bound`.

    Windows: the open ray (the first positive root: the near one from outside, the far
    one from inside, HC7's camera inside a sphere); ``t_min`` between the two roots
    (the far one); ``t_max`` before the first positive root (a miss).
    """
    c, r, o, d = case
    exact = exact_sphere(c, r, o, d)
    assume(exact.impact <= 0.8 * exact.radius and exact.roots)
    near, far = exact.roots
    t_min, t_max = 0.0, math.inf
    if window == "between roots":
        assume(near > 0)
        t_min = float((near + far) / 2)
    elif window == "before near root":
        first = exact.nearest()
        assume(first is not None)
        t_max = float(first / 2)
    expected = exact.nearest(t_min, t_max)
    t = sphere_t(c, r, o, d, t_min, t_max)
    if expected is None:
        assert t == math.inf
        return
    assert math.isfinite(t)
    assert abs(mp.mpf(t) - expected) <= distance_bound(exact, expected, U64)


def test_camera_at_the_centre_sees_the_radius():
    """HC7/HC13: ``f = 0`` exactly: no NaN from ``sign(0)``, and t is r on the dot."""
    for d in ([0.0, 0.0, 1.0], [-0.0, 0.0, -1.0], normalize([1.0, -2.0, 3.0])):
        assert sphere_t(np.full(3, 7.0), 2.5, np.full(3, 7.0), np.array(d)) == 2.5


# --------------------------------------------------------------------------------------
# B3: hit points


@ORACLE
@given(case=sphere_rays(impact=(0.0, 1.0)))
@example(case=ray((1e6, 0, 0), 1e-4, (1e6, 0, 1e4), (0, 0, -1)))
@example(case=ray((0, 0, 0), 1.0, (0, 0, 0), (-0.0, 0, 1)))  # the pole, from the centre
def test_reprojected_hit_point_lies_on_the_sphere(case):
    """B3: ``| |p - c| - r | <= 4u(|c| + r)``; the point is also inside its own band.

    ``Surface.band`` promises "a bound on the point's rounding error projected on the
    normal, with a factor of two to spare": the exact distance of p from the sphere must
    be at most half of it. The normal is unit length to 4u.
    """
    c, r, o, d = case
    t = sphere_t(c, r, o, d)
    assume(math.isfinite(t))
    s = sphere_surface(c, r, o, d, t)
    assert np.isfinite(s.point).all() and np.isfinite(s.normal).all() and s.band[0] > 0
    with mp.workdps(DPS):
        p, cm = _mp(s.point), _mp(c)
        residual = abs(mp.sqrt(sum((p[i] - cm[i]) ** 2 for i in range(3))) - mp.mpf(r))
        length = mp.sqrt(sum(x * x for x in _mp(s.normal)))
    assert residual <= 4 * U64 * (np.linalg.norm(c) + r)
    assert residual <= s.band[0] / 2
    assert abs(length - 1) <= 4 * U64


# --------------------------------------------------------------------------------------
# B4: spawned rays never re-hit the sphere they leave (HC3, HC8)


def _sphere_hits(c, r, rng, n, dtype=np.float64):
    """n hits on a sphere from rays at 1.12 r .. 1e4 r, all over it, grazing ones included."""
    away = normalize(rng.normal(size=(3, n)))
    o = c[:, None] + r * 10.0 ** rng.uniform(0.05, 4, n) * away
    inner = normalize(rng.normal(size=(3, n))) * np.where(
        np.arange(n) % 4 == 0, 1 - 10.0 ** rng.uniform(-12, -2, n), rng.random(n) ** (1 / 3)
    )
    d = normalize(c[:, None] + r * inner - o)
    o, d = o.astype(dtype), d.astype(dtype)
    with np.errstate(**NAN_SOURCES):
        t = spheres.intersect(
            c.astype(dtype)[:, None], np.array([r], dtype), o, d, dtype(0), dtype(np.inf)
        )
    hit = np.isfinite(t)
    o, d, t = o[:, hit], d[:, hit], t[hit]
    m = hit.sum()
    s = spheres.surface(
        np.broadcast_to(c.astype(dtype)[:, None], (3, m)), np.full(m, r, dtype), o, d, t
    )
    return s


def _assert_no_rehit(c, r, s, rng, per_hit, dtype):
    w = spawn_directions(s.normal, rng, per_hit)
    origins, leaving = spawn(s, w)
    m, n = leaving.shape
    origins = origins.reshape(3, -1)
    band = np.broadcast_to(s.band[:, None], (m, n)).ravel()
    with np.errstate(**NAN_SOURCES):
        t = spheres.intersect(
            c.astype(dtype)[:, None],
            np.array([r], dtype),
            origins,
            w.reshape(3, -1),
            band,
            dtype(np.inf),
        )
    rehit = np.isfinite(t) & leaving.ravel()
    assert leaving.sum() > 0.6 * leaving.size  # float32 loses some of the grazing ones
    assert not rehit.any(), (
        f"{rehit.sum()} of {leaving.sum()} spawned rays re-hit, t = {t[rehit][:5]}"
    )


@BULK
@given(c=points(-3.0, 5.75), r=log_uniform(-4.0, 4.0), seed=st.integers(0, 2**32 - 1))
@example(c=np.zeros(3), r=1.0, seed=0)
@example(c=np.array([100.0, 0, 0]), r=1.0, seed=1)
@example(c=np.array([10.0, 0, 0]), r=1e-3, seed=2)
@example(c=np.zeros(3), r=1e3, seed=3)
@example(c=np.full(3, 1e4), r=1.0, seed=4)
@example(c=np.full(3, 1e6), r=1e-4, seed=5)
def test_spawned_rays_never_rehit_their_sphere(c, r, seed):
    """B4/HC3: 0 re-hits over 32 hits x 48 directions (a third grazing down to w.n = 1e-16).

    The spawned ray is what the tracer makes: origin ``offset_origin(p, n, band, w)``,
    ``t_min = band`` (integrator.py). Radii 1e-4..1e4, ``|c|`` up to 1e6.
    """
    rng = np.random.default_rng(seed)
    s = _sphere_hits(c, r, rng, 32)
    _assert_no_rehit(c, r, s, rng, 48, np.float64)


@BULK
@given(c=points(-3.0, 2.0), r=log_uniform(0.0, 2.0), seed=st.integers(0, 2**32 - 1))
@example(c=np.array([100.0, 0, 0]), r=1.0, seed=1)
def test_float32_spawned_rays_never_rehit_their_sphere(c, r, seed):
    """B4 in float32 (B10: coordinates <= 1e3 where float32 is promised to work)."""
    rng = np.random.default_rng(seed)
    s = _sphere_hits(c, r, rng, 32, np.float32)
    assert s.point.dtype == np.float32
    _assert_no_rehit(c, r, s, rng, 48, np.float32)


@BULK
@given(maps=ellipsoid_maps(), seed=st.integers(0, 2**32 - 1))
@example(
    maps=(
        np.array([[1e-4, 0, 0, 5], [0, 1, 0, 5], [0, 0, 1e4, 5]]),
        np.array([[1e4, 0, 0, -5e4], [0, 1, 0, -5], [0, 0, 1e-4, -5e-4]]),
    ),
    seed=0,
)
def test_spawned_rays_never_rehit_their_ellipsoid(maps, seed):
    """B4/HC9/HC10 for ellipsoids: non-uniform scales 1e-4..1e4 per axis, rotated, moved.

    0 re-hits over 32 hits x 48 directions, through the object-space kernel.
    """
    world, inverse = maps
    rng = np.random.default_rng(seed)
    n = 32
    o, d = rays_at_ellipsoid(world, rng, n)
    a = np.broadcast_to(inverse, (n, 3, 4))
    with np.errstate(**NAN_SOURCES):
        t = ellipsoids.intersect(a, o, d, 0.0, np.inf)
        assert np.isfinite(t).all()  # HC9: aimed at interior points, every ray hits
        s = ellipsoids.surface(np.broadcast_to(world, (n, 3, 4)), a, o, d, t)
    w = spawn_directions(s.normal, rng, 48)
    origins, leaving = spawn(s, w)
    k = w.shape[2]
    with np.errstate(**NAN_SOURCES):
        t2 = ellipsoids.intersect(
            np.broadcast_to(inverse, (n * k, 3, 4)),
            origins.reshape(3, -1),
            w.reshape(3, -1),
            np.repeat(s.band, k),
            np.inf,
        )
    rehit = np.isfinite(t2) & leaving.ravel()
    assert not rehit.any(), f"{rehit.sum()} re-hits, t = {t2[rehit][:5]}"


def _spawn_from_aggregate(aggregate, o, d, rng, per_hit, first_prim=None):
    """Hits through the ``Aggregate`` and the integrator's spawned rays from them.

    Returns ``(origins, directions, t_min, leaving)``: for each hit, ``per_hit``
    directions, origin ``SurfaceHits.spawn(w, same_side=True)`` (the integrator's rule for
    mirror and shadow rays: on the side of the geometric normal facing the incoming ray),
    ``t_min = band`` (SPEC.md section 3, integrator.py), and whether ``w.n > 0``.
    """
    rays = Rays(o, d)
    hits = aggregate.intersect_closest(rays)
    keep = np.flatnonzero(hits.prim >= 0 if first_prim is None else hits.prim == first_prim)
    s = aggregate.surface(rays.take(keep), hits.take(keep))
    n = s.geometric  # faces the incoming ray
    assert (vecmath.dot(n, s.view) <= 0).all()
    w = spawn_directions(n, rng, per_hit)
    k = w.shape[2]
    # One ray per hit at a time, as the integrator spawns them.
    origin = np.stack([s.spawn(w[:, :, j], same_side=True) for j in range(k)], axis=2)
    leaving = (facing_dot(n, w) > 0).ravel()
    return origin.reshape(3, -1), w.reshape(3, -1), np.repeat(s.band, k), leaving


@BULK
@given(
    c=points(-3.0, 4.0),
    r=log_uniform(-3.0, 3.0),
    ellipsoid=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
@example(c=np.full(3, 1e4), r=1.0, ellipsoid=False, seed=0)
@example(c=np.full(3, 1e4), r=1e-2, ellipsoid=True, seed=0)
def test_spawned_rays_leave_cleanly_through_the_aggregate(c, r, ellipsoid, seed):
    """B4 end to end: Aggregate hits, the integrator's spawn rule, no re-hit.

    ``intersect_any(ShadowBatch(spawn(w), w, band, inf))`` is False and
    ``intersect_closest`` finds nothing for every ``w.n > 0``, for a round sphere and for
    an ellipsoid (scales r x (1, 3, 0.2)).
    """
    rng = np.random.default_rng(seed)
    linear = r * (np.diag([1.0, 3.0, 0.2]) if ellipsoid else np.eye(3))
    world = make_world(np.concatenate([linear, c[:, None]], axis=1)[None])
    aggregate = Aggregate(world)
    o, d = rays_at_ellipsoid(world.shapes[0].world_from_object[0], rng, 64)
    origin, w, t_min, leaving = _spawn_from_aggregate(aggregate, o, d, rng, 24, first_prim=0)
    assert leaving.size == 64 * 24  # every camera ray hit
    with np.errstate(**NAN_SOURCES):
        blocked = aggregate.intersect_any(ShadowBatch(origin, w, t_min, np.inf))
        hit = aggregate.intersect_closest(Rays(origin, w, t_min, np.inf))
    assert not (blocked & leaving).any()
    assert not ((hit.prim >= 0) & leaving).any()


# --------------------------------------------------------------------------------------
# B5: thin shells (HC6) and HC7: rays entering the sphere they leave


def _assert_shell_holds(c, r, outer, seed):
    """Spawned rays from the inner sphere of two concentric ones all hit the outer one."""
    world = make_world([round_sphere_map(c, r), round_sphere_map(c, outer)])
    aggregate = Aggregate(world)
    rng = np.random.default_rng(seed)
    # Rays from outside the shell would hit it first: start them between the two.
    o = c[:, None] + (r + 0.5 * (outer - r)) * normalize(rng.normal(size=(3, 48)))
    d = normalize(c[:, None] + r * 0.99 * normalize(rng.normal(size=(3, 48))) - o)
    origin, w, t_min, leaving = _spawn_from_aggregate(aggregate, o, d, rng, 24, first_prim=0)
    assert leaving.sum() >= 8 * 24
    with np.errstate(**NAN_SOURCES):
        hit = aggregate.intersect_closest(Rays(origin, w, t_min, np.inf))
    wrong = leaving & (hit.prim != 1)
    assert not wrong.any(), f"{wrong.sum()} rays leaked (prims {np.unique(hit.prim[wrong])})"


@BULK
@given(
    c=points(-3.0, 5.0),
    r=log_uniform(-3.0, 3.0),
    excess=log_uniform(0.0, 10.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_thin_shell_is_never_missed(c, r, excess, seed):
    """B5/HC6: a shell at ``g r = excess x 64u(|p| + r)`` (``excess >= 1``) is never missed.

    Mitsuba PR #1871's "eye": fixed epsilons lose the shell (light leaks). End to end: a
    world of the two concentric spheres; from the inner sphere's hits the spawned rays
    (``w.n > 0``) must find the outer sphere (id 1), never the inner one, never nothing.
    """
    minimum = 64 * U64 * (np.linalg.norm(c) + 2 * r)  # |p| <= |c| + r
    gap = min(excess * minimum, 0.5 * r)
    assume(gap >= minimum)
    _assert_shell_holds(c, r, r + gap, seed)


@pytest.mark.parametrize("g", [1e-3, 1e-5, 1e-6])
@pytest.mark.parametrize(
    ("c", "r"), [((0, 0, 0), 1.0), ((100, 0, 0), 1.0), ((0, 0, 0), 1e-3), ((0, 0, 0), 1e3)]
)
def test_thin_shell_examples(g, c, r):
    """B5/HC6 at ROBUSTNESS.md's gaps g in {1e-3, 1e-5, 1e-6} and its four scenarios."""
    c = np.array(c, dtype=np.float64)
    assert g * r >= 64 * U64 * (np.linalg.norm(c) + 2 * r)
    _assert_shell_holds(c, r, r * (1 + g), 0)


@BULK
@given(maps=ellipsoid_maps(scale=2.0), g=log_uniform(-7.0, -2.0), seed=st.integers(0, 2**32 - 1))
def test_thin_ellipsoid_shell_is_never_missed(maps, g, seed):
    """B5 for ellipsoids: the shell ``L (1 + g)``, whose world gap is ``>= g min(scale)``.

    Checked wherever that gap meets the bar's ``64u(|p| + max scale)``.
    """
    world, inverse = maps
    scales = np.linalg.svd(world[:, :3], compute_uv=False)
    p_max = np.linalg.norm(world[:, 3]) + scales.max()
    assume(g * scales.min() >= 64 * U64 * (p_max + scales.max()))
    outer_linear = world[:, :3] * (1 + g)
    outer_inv = np.linalg.inv(outer_linear)
    outer = np.concatenate([outer_inv, (-outer_inv @ world[:, 3])[:, None]], axis=1)
    rng = np.random.default_rng(seed)
    n = 32
    # Origins between the two surfaces, aimed at the inner ellipsoid.
    o = world[:, :3] @ (normalize(rng.normal(size=(3, n))) * (1 + g / 2)) + world[:, 3:]
    d = normalize(world[:, :3] @ (0.99 * normalize(rng.normal(size=(3, n)))) + world[:, 3:] - o)
    a = np.broadcast_to(inverse, (n, 3, 4))
    with np.errstate(**NAN_SOURCES):
        t = ellipsoids.intersect(a, o, d, 0.0, np.inf)
    keep = np.isfinite(t)
    assume(keep.sum() >= 8)
    m = int(keep.sum())
    o, d, t = o[:, keep], d[:, keep], t[keep]
    s = ellipsoids.surface(np.broadcast_to(world, (m, 3, 4)), a[:m], o, d, t)
    w = spawn_directions(s.normal, rng, 24)
    origins, leaving = spawn(s, w)
    k = w.shape[2]
    with np.errstate(**NAN_SOURCES):
        t2 = ellipsoids.intersect(
            np.broadcast_to(outer, (m * k, 3, 4)),
            origins.reshape(3, -1),
            w.reshape(3, -1),
            np.repeat(s.band, k),
            np.inf,
        )
    leaks = leaving.ravel() & ~np.isfinite(t2)
    assert not leaks.any(), f"{leaks.sum()} of {leaving.sum()} rays leaked through g = {g:.3g}"


@ORACLE
@given(
    case=sphere_rays(distance=(0.05, 4.0), inside=False, impact=(0.0, 1.0)),
    seed=st.integers(0, 2**32 - 1),
)
def test_rays_entering_the_sphere_find_its_far_side(case, seed):
    """HC7: from a hit, a ray spawned *into* the sphere (refraction) hits it once more.

    Offset to the side the ray goes to (``offset_origin(p, n, band, w)``, inwards for
    ``w.n < 0``; ``t_min = band``), every direction with ``w.n < 0`` finds the exact far
    root, to within
    ``8u t* + 8u(|f| + r)(|f| + r + |c|) / t*``: the chord of a grazing entry
    ``t* = 2 sqrt(r^2 - b^2)`` is ill-conditioned, the discriminant being known to
    ``~4u(|f| + r)^2`` absolutely and shifted by ``2r u|c|`` through the rounding of f.
    """
    c, r, o, d = case
    t = sphere_t(c, r, o, d)
    assume(math.isfinite(t))
    s = sphere_surface(c, r, o, d, t)
    rng = np.random.default_rng(seed)
    w = -spawn_directions(s.normal, rng, 4)[:, 0, :]
    # The side each ray leaves to, by the same test offset_origin makes.
    entering = vecmath.dot(s.normal, w) < 0
    origins = offset_origin(s.point, s.normal, s.band, w)
    assert entering.any()
    for j in range(w.shape[1]):
        if not entering[j]:
            continue
        origin = origins[:, j]
        assert np.array_equal(origin, s.point[:, 0] - s.band[0] * s.normal[:, 0])
        exact = exact_sphere(c, r, origin, w[:, j])
        assert exact.f_norm < exact.radius, "the inward offset left the origin outside"
        t_star = exact.nearest()
        t_in = sphere_t(c, r, origin, w[:, j], float(s.band[0]))
        assert math.isfinite(t_in), "an entering ray missed the sphere it entered"
        spread = exact.f_norm + exact.radius
        bound = 8 * U64 * t_star + 8 * U64 * spread * (spread + float(np.linalg.norm(c))) / t_star
        assert abs(mp.mpf(t_in) - t_star) <= bound


# --------------------------------------------------------------------------------------
# Translation invariance (HC8)


@ORACLE
@given(
    case=sphere_rays(distance=(0.05, 8.0), impact=(0.0, 2.0), tangent=False),
    shift=points(-3.0, 3.75),
)
@example(case=ray((0, 0, 0), 1.0, (0, 0, 10), (0, 0.05, -1)), shift=np.array([1e4, -1e4, 1e4]))
def test_translating_sphere_and_ray_together(case, shift):
    """Moving sphere and ray by the same vector (``|v| <= 1e4``) keeps hit/miss and t.

    Bound: each t is within :func:`distance_bound` of its own exact value, and the
    rounding of ``o + v`` and ``c + v`` (``<= u(|o'| + |c'|)`` on f) moves the exact value
    by at most ``K`` times that. Hit/miss is compared away from the silhouette
    (impact <= 0.8 r or >= 1.25 r).
    """
    c, r, o, d = case
    c2, o2 = c + shift, o + shift
    exact, exact2 = exact_sphere(c, r, o, d), exact_sphere(c2, r, o2, d)
    b = float(exact.impact / exact.radius)
    assume(b <= 0.8 or b >= 1.25)
    t, t2 = sphere_t(c, r, o, d), sphere_t(c2, r, o2, d)
    assert math.isfinite(t) == math.isfinite(t2)
    if not math.isfinite(t):
        return
    moved = U64 * (np.linalg.norm(o2) + np.linalg.norm(c2))
    k = 1 + exact.impact / mp.sqrt(exact.radius**2 - exact.impact**2)
    t_star, t_star2 = exact.nearest(), exact2.nearest()
    bound = distance_bound(exact, t_star, U64) + distance_bound(exact2, t_star2, U64) + k * moved
    assert abs(t - t2) <= bound


# --------------------------------------------------------------------------------------
# HC11 axis directions and signed zeros; HC13/HC19 degenerate input


@ORACLE
@given(
    c=points(-3.0, 4.0),
    r=log_uniform(-3.0, 3.0),
    axis=st.integers(0, 2),
    sign=st.sampled_from((-1.0, 1.0)),
    offsets=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    zeros=st.tuples(*[st.sampled_from((0.0, -0.0))] * 2),
    on_face=st.booleans(),
)
def test_axis_parallel_rays_ignore_the_sign_of_zero(c, r, axis, sign, offsets, zeros, on_face):
    """HC11: ``d = +-e_k`` with ``+0.0`` or ``-0.0`` elsewhere gives the very same hit.

    Origins anywhere, or exactly on the sphere's bounding-box face (a ray travelling in
    the face is exactly tangent to the sphere); the result agrees with exact arithmetic
    outside B1's band and is never NaN.
    """
    others = [i for i in range(3) if i != axis]
    o = c.copy()
    o[axis] = c[axis] - sign * 4 * r
    for i, off in zip(others, offsets, strict=True):
        o[i] = c[i] + off * r
    if on_face:
        o[others[0]] = c[others[0]] + r
    d_pos, d_signed = np.zeros(3), np.zeros(3)
    d_pos[axis] = d_signed[axis] = sign
    d_signed[others[0]], d_signed[others[1]] = zeros
    t_pos, t_signed = sphere_t(c, r, o, d_pos), sphere_t(c, r, o, d_signed)
    assert t_pos == t_signed or (math.isinf(t_pos) and math.isinf(t_signed))
    if math.isfinite(t_pos):
        s_pos = sphere_surface(c, r, o, d_pos, t_pos)
        s_signed = sphere_surface(c, r, o, d_signed, t_signed)
        assert np.array_equal(s_pos.point, s_signed.point)
        assert np.isfinite(s_pos.normal).all()
    exact = exact_sphere(c, r, o, d_pos)
    if abs(exact.impact - exact.radius) > sphere_band(exact, U64):
        assert (exact.nearest() is not None) == math.isfinite(t_pos)


def test_zero_directions_never_hit_and_never_nan():
    """HC13: a zero direction (degenerate camera) is a miss, not NaN, end to end."""
    world = make_world(
        [round_sphere_map((0, 0, 0), 1.0), np.array([[1.0, 0, 0, 5], [0, 2, 0, 0], [0, 0, 3, 0]])]
    )
    with np.errstate(**NAN_SOURCES):
        # Component-major: one ray per column.
        hits = cast_rays(
            world,
            np.array([[0, 0, 0], [0, 0, 5], [5, 0, 0]], float).T,
            np.array([[0, 0, 0], [0, 0, 0], [-0.0, 0, 0]]).T,
        )
        assert hits.prim.tolist() == [-1, -1, -1] and np.isinf(hits.t).all()
        t = ellipsoids.intersect(
            np.eye(3, 4)[None], np.zeros((3, 1)), np.zeros((3, 1)), 0.0, np.inf
        )
        assert t.tolist() == [math.inf]


def test_poles_give_finite_unit_normals():
    """HC13: hits exactly at the poles (``x = y = 0``) have finite, unit normals."""
    world = make_world(
        [round_sphere_map((0, 0, 0), 2.0), np.array([[1.0, 0, 0, 9], [0, 2, 0, 0], [0, 0, 3, 0]])]
    )
    o = [[0, 0, 0], [0, 0, 0], [0, 0, 5], [9, 0, 0], [9, 0, 10]]
    d = [[0, 0, 1], [0, 0, -1], [-0.0, 0.0, -1], [0, 0, 1], [0, 0, -1]]
    with np.errstate(**NAN_SOURCES):
        hits = cast_rays(world, np.array(o, float).T, np.array(d, float).T)
    assert (hits.prim >= 0).all()
    # Turned to face the ray (the first two rays hit the sphere from inside): |n_z| = 1.
    assert np.allclose(np.abs(hits.normal[2]), 1.0, rtol=0, atol=4 * U64)
    assert np.isfinite(hits.point).all()


@pytest.mark.parametrize("radius", [0.0, 1e-150, 1e-100, 1e-30])
def test_vanishing_radius_gives_no_nan(radius):
    """HC19: radius 0 (or nearly) in the kernel: a miss or a finite t, never NaN."""
    origins = np.array([[0.0, 0.0, 1e-200, 3.0], [0.0, 0.0, 0.0, 0.0], [5.0, 0.0, 5.0, 0.0]])
    directions = np.array([[0.0, 0.0, 0.0, -0.0], [0.0, 0.0, 0.0, 0.0], [-1.0, 1.0, -1.0, 1.0]])
    with np.errstate(**NAN_SOURCES):
        t = spheres.intersect(
            np.zeros((3, 1)), np.array([radius]), origins, directions, 0.0, np.inf
        )
    assert not np.isnan(t).any()
    assert ((t > 0) | np.isinf(t)).all()


def test_zero_radius_sphere_is_refused_at_load():
    """HC19: a degenerate primitive never reaches the tracer: the loader refuses it."""
    head = "(Material m) (Camera c)"
    for sphere, transform in [("(radius 0)", ""), ("", "(S 1 0 1)")]:
        group = f"(G g (I c1 c) (I s1 s {transform})) (Render g)"
        text = f"{head} (Sphere s {sphere} (material m)) {group}"
        with pytest.raises(SceneError):
            flatten(parse_scene(text))


# --------------------------------------------------------------------------------------
# Ellipsoids: B1 and HC9 (extreme non-uniform scale)


@ORACLE
@given(maps=ellipsoid_maps(scale=2.0), case=sphere_rays(unit=True, distance=(0.05, 6.0)))
@example(
    maps=(
        np.array([[1.0, 0, 0, 1], [0, 2, 0, 2], [0, 0, 3, 3]]),
        np.array([[1.0, 0, 0, -1], [0, 0.5, 0, -1], [0, 0, 1 / 3, -1]]),
    ),
    case=ray((0, 0, 0), 1.0, (0, 1 + 1e-6, 1e6), (0, 0, -1)),  # far and grazing: a miss
)
@example(
    maps=(
        np.array([[1e-4, 0, 0, 5], [0, 1, 0, 5], [0, 0, 1e4, 5]]),
        np.array([[1e4, 0, 0, -5e4], [0, 1, 0, -5], [0, 0, 1e-4, -5e-4]]),
    ),
    case=ray((0, 0, 0), 1.0, (0.5, 0.0, 20.0), (0, 0, -1)),
)
def test_ellipsoid_hit_or_miss_agrees_with_exact_arithmetic(maps, case):
    """B1 for ellipsoids: rays built in the unit-sphere frame (every impact, grazing ones
    to 1e-15), mapped to world space; outside :func:`ellipsoid_band` the kernel agrees
    with mpmath run on the exact float matrix and ray.
    """
    world, inverse = maps
    _, _, o_obj, d_obj = case
    o = world[:, :3] @ o_obj + world[:, 3]
    d = normalize(world[:, :3] @ d_obj)
    t = ellipsoid_t(inverse, o, d)
    assert not math.isnan(t)
    exact = exact_ellipsoid(inverse, o, d)
    if abs(exact.impact - 1) <= ellipsoid_band(inverse, o, d, exact, U64):
        return
    assert (exact.nearest() is not None) == math.isfinite(t)


def hc9_map(rotation, center):
    """HC9's S(1e-4, 1, 1e4), rotated and moved."""
    linear = rotation * np.array([1e-4, 1.0, 1e4])
    inv = np.linalg.inv(linear)
    return (
        np.concatenate([linear, center[:, None]], axis=1),
        np.concatenate([inv, (-inv @ center)[:, None]], axis=1),
    )


def ellipsoid_distance_bound(object_from_world, o, d, exact: ExactRay, t_star):
    """|t - t*| for an ellipsoid: 8u t* plus the conditioning of the map to object space.

    The object-space origin and direction carry ``gamma_3 (|A||o| + |a|)`` and
    ``gamma_3 |A||d|`` per component (three products summed); moving the line by
    ``delta`` moves the root by ``K delta / |d'|``, ``K = 1 + b/sqrt(1 - b^2)``.
    """
    g3 = 3 * U64 / (1 - 3 * U64)
    m = np.abs(np.asarray(object_from_world, dtype=np.float64))
    o_terms = float(np.linalg.norm(m[:, :3] @ np.abs(o) + m[:, 3]))
    d_terms = float(np.linalg.norm(m[:, :3] @ np.abs(d)))
    d_len = float(np.linalg.norm(np.asarray(object_from_world)[:, :3] @ d))
    k = 1 + exact.impact / mp.sqrt(1 - exact.impact**2)
    return 8 * U64 * t_star + k * g3 * (o_terms + float(t_star) * d_terms) / d_len


def rounded_ray_shift(object_from_world, o, d, p_star, t_star):
    """How far the root moves, to first order, for the rounding of the object-space ray.

    ``A o + a`` and ``A d`` carry ``gamma_3`` of their terms per component; moving the
    line by ``delta`` moves its crossing of the unit sphere at the exact hit ``p*`` (the
    normal there) by ``p*.delta / |p*.d'|`` along the ray. Every float64 method that maps
    the ray to object space pays this, whatever its own error.
    """
    g3 = 3 * U64 / (1 - 3 * U64)
    m = np.abs(np.asarray(object_from_world, dtype=np.float64))
    o_terms = m[:, :3] @ np.abs(o) + m[:, 3]
    d_terms = m[:, :3] @ np.abs(d)
    d_obj = [_dot(_mp(row[:3]), _mp(d)) for row in np.asarray(object_from_world)]
    shift = sum(abs(p_star[i]) * (o_terms[i] + t_star * d_terms[i]) for i in range(3))
    return g3 * shift / abs(_dot(p_star, d_obj))


@BULK
@given(
    rotation=rotations,
    center=st.one_of(st.just(np.full(3, 5.0)), points(-3.0, 4.0)),
    seed=st.integers(0, 2**32 - 1),
)
# A ray at |n.d| = 0.23 came out 8.9u off: within 8u of the root of the rounded
# object-space ray, which is itself up to 30u from the exact one there.
@example(
    rotation=np.array(
        [
            [0.18906994089621387, -0.7871423163769765, 0.5870771084092702],
            [-0.7659897410364246, 0.2558600342945738, 0.5897417735566395],
            [-0.6144202747927948, -0.561197484509212, -0.5545674975186332],
        ]
    ),
    center=np.full(3, 5.0),
    seed=9156,
)
def test_extreme_ellipsoid(rotation, center, seed):
    """HC9: S(1e-4, 1, 1e4), origins uniform in ``[-2e4, 2e4]^3`` aimed at interior points.

    0 % misses (the textbook formula misses 18.5 %); t within
    :func:`ellipsoid_distance_bound` of mpmath, and within B2's 8u (relative) plus
    :func:`rounded_ray_shift` (the object-space ray's own rounding, which grows like
    ``|o| / |n.d|`` and reaches 30u at ``|n.d| = 0.2`` here) where the
    ray meets the surface at ``|n.d| >= 0.2`` in world space; the world point within half
    its band of the exact surface; the world normal unit to 4u and perpendicular to the
    exact tangent plane to 1e-9.

    Grazing is a world-space notion here: a ray whose object-space impact parameter is
    small can still meet the 1e-4-thin ribbon at a glancing angle, and then the rounding
    of ``A o`` alone (``u |o|`` in world terms, over ``|n.d|``) costs hundreds of u of
    relative error, which no float64 method can avoid (measured: err x |n.d| <= 4.6u).
    """
    world, inverse = hc9_map(rotation, center)
    rng = np.random.default_rng(seed)
    n = 8
    o = rng.uniform(-2e4, 2e4, (3, n))
    inner = normalize(rng.normal(size=(3, n))) * 0.999 * rng.random(n) ** (1 / 3)
    d = normalize(world[:, :3] @ inner + world[:, 3:] - o)
    a = np.broadcast_to(inverse, (n, 3, 4))
    with np.errstate(**NAN_SOURCES):
        t = ellipsoids.intersect(a, o, d, 0.0, np.inf)
        assert np.isfinite(t).all(), "HC9: a ray aimed inside the ellipsoid missed it"
        s = ellipsoids.surface(np.broadcast_to(world, (n, 3, 4)), a, o, d, t)
    for j in range(n):
        exact = exact_ellipsoid(inverse, o[:, j], d[:, j])
        t_star = exact.nearest()
        bound = ellipsoid_distance_bound(inverse, o[:, j], d[:, j], exact, t_star)
        error = abs(mp.mpf(float(t[j])) - t_star)
        assert error <= bound
        with mp.workdps(DPS):
            m = [_mp(row) for row in inverse]
            # The exact world normal at the exact hit: A^T (A x* + a).
            x_star = [o[i, j] + t_star * d[i, j] for i in range(3)]
            q = [_dot(m[i][:3], x_star) + m[i][3] for i in range(3)]
            n_star = [sum(m[i][k] * q[i] for i in range(3)) for k in range(3)]
            incidence = abs(_dot(n_star, _mp(d[:, j]))) / mp.sqrt(_dot(n_star, n_star))
            if incidence >= 0.2:
                rounded = rounded_ray_shift(inverse, o[:, j], d[:, j], q, t_star)
                assert error <= 8 * U64 * t_star + rounded, (
                    f"B2: {float(error / t_star / U64):.1f} u, "
                    f"{float(rounded / t_star / U64):.1f} u from the rounded ray"
                )
            p, nrm = _mp(s.point[:, j]), _mp(s.normal[:, j])
            p_obj = [_dot(m[i][:3], p) + m[i][3] for i in range(3)]
            length = mp.sqrt(_dot(p_obj, p_obj))
            grad = [sum(m[i][k] * p_obj[i] for i in range(3)) for k in range(3)]  # A^T p_obj
            distance = abs(length - 1) * length / mp.sqrt(_dot(grad, grad))
            assert distance <= s.band[j] / 2
            assert abs(mp.sqrt(_dot(nrm, nrm)) - 1) <= 4 * U64
            # The exact tangent plane at p: directions A^-1 v with v _|_ p_obj.
            a_inv = mp.matrix([row[:3] for row in m]) ** -1
            for helper in (np.eye(3)[0], np.eye(3)[1]):
                v = np.cross([float(x) for x in p_obj], helper)
                vm = mp.matrix(_mp(v))
                pm = mp.matrix(p_obj)
                vm = vm - (vm.T * pm)[0] / (pm.T * pm)[0] * pm
                tangent = a_inv * vm
                cosine = abs(sum(nrm[i] * tangent[i] for i in range(3))) / mp.norm(tangent)
                assert cosine <= 1e-9

"""Numerical robustness of the quadric kernel (:mod:`raytracer.shapes.quadric_kernel`).

Quadrics of every family (ellipsoids, cylinders, cones, hyperboloids, paraboloids,
planes, pairs of planes), their coefficients re-parametrised by random affine maps (so
D..I are in play) or left exact (so the degenerate zeros are exact), clipped to boxes,
placed by random instance maps (non-uniform, mirrored), against the bar:

* Q1  a hit lies on the surface: ``|Q(o' + t d')| <= 128 u E`` on the exact ray, with
      ``E = Q_abs(c) + |grad Q|_abs(c) . X`` (``c`` the box's farthest corner, ``X`` the
      size of the object-space coordinates the kernel adds up): the kernel's bound,
      which scales with the gradient;
* Q2  hit or miss and ``t`` agree with exact arithmetic (mpmath on the exact float
      inputs, roots clipped to the box) wherever the answer is not within rounding of a
      change (a root within its own error of the box, of ``t_min``, or a double root);
* Q3  the error band is honest: the reported point is within half its band of the
      surface, and a spawned origin is on the side it was sent to, exactly; a spawned ray
      never reports a root the exact ray does not have (no self-hit), and one leaving a
      convex quadric outwards never hits it again;
* Q4  degenerate cases stay exact and finite: planes (a linear equation) near and far,
      rays parallel to a cylinder's axis, along a cone's line, double roots;
* Q5  scale invariance (the scene x1e-3 and x1e3; the coefficients x3); no NaN for any
      input (the kernel runs under ``invalid``/``divide``/``over`` = "raise").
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
from raytracer.shapes.quadric import Quadrics, QuadricSet, is_convex, normalized
from raytracer.world.model import flatten

U64 = 2.0**-53
DPS = 60
NAN_SOURCES = {"invalid": "raise", "divide": "raise", "over": "raise"}
ORACLE = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BULK = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])

FAMILIES = [
    (1, 1, 1, 0, 0, 0, 0, 0, 0, -1),  # sphere
    (1, 4, 0.25, 0, 0, 0, 0, 0, 0, -1),  # ellipsoid
    (1, 1, 0, 0, 0, 0, 0, 0, 0, -0.25),  # cylinder
    (1, 1, -1, 0, 0, 0, 0, 0, 0, 0),  # cone
    (1, 1, -1, 0, 0, 0, 0, 0, 0, -0.25),  # hyperboloid of one sheet
    (1, 1, -1, 0, 0, 0, 0, 0, 0, 0.25),  # of two sheets
    (1, 1, 0, 0, 0, 0, 0, 0, -1, 0),  # paraboloid
    (1, -1, 0, 0, 0, 0, 0, 0, -1, 0),  # saddle
    (0, 0, 0, 0, 0, 0, 0, 0, 1, -0.3),  # plane
    (1, 0, 0, 0, 0, 0, 0, 0, 0, -0.25),  # two planes
]


# --------------------------------------------------------------------------------------
# Quadrics as the kernel sees them


def quadrics(world_from_object, coeffs, box) -> Quadrics:
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    full = np.concatenate([w, np.tile([0.0, 0.0, 0.0, 1.0], (len(w), 1, 1))], axis=1)
    inverse = np.linalg.inv(full)[:, :3]
    quadric_set = QuadricSet(
        w,
        inverse,
        np.zeros(1, np.intp),
        coeffs=normalized(coeffs)[None],
        box=np.asarray(box, float).reshape(1, 6),
        convex=np.array([is_convex(coeffs)]),
    )
    (shape,) = quadric_set.shapes(0)
    return shape


def reparametrise(coeffs, a, b) -> tuple:
    """The coefficients of ``y -> Q(A y + b)``."""
    c = np.asarray(coeffs, float)
    s = np.array(
        [[c[0], c[3] / 2, c[4] / 2], [c[3] / 2, c[1], c[5] / 2], [c[4] / 2, c[5] / 2, c[2]]]
    )
    g = c[6:9] / 2
    s2, g2 = a.T @ s @ a, a.T @ (s @ b + g)
    j2 = b @ s @ b + 2 * g @ b + c[9]
    return (s2[0, 0], s2[1, 1], s2[2, 2], 2 * s2[0, 1], 2 * s2[0, 2], 2 * s2[1, 2], *(2 * g2), j2)


def random_map(rng, scale=(0.3, 3.0), shift=4.0) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = rng.uniform(*scale, 3) * rng.choice([-1.0, 1.0], 3)
    return np.concatenate([q @ np.diag(s), rng.uniform(-shift, shift, (3, 1))], axis=1)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


@st.composite
def quadric_cases(draw):
    """``(coeffs, box, world_from_object)``: a family, maybe re-parametrised, in a box."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    coeffs = draw(st.sampled_from(FAMILIES))
    if draw(st.booleans()):
        a = random_map(rng, (0.5, 2.0), 0.0)[:, :3]
        b = rng.uniform(-0.5, 0.5, 3)
        coeffs = reparametrise(coeffs, np.linalg.inv(a), -np.linalg.inv(a) @ b)
        centre = a @ np.zeros(3) + b  # where the family's middle went
    else:
        centre = np.zeros(3)
    half = rng.uniform(0.4, 1.6, 3)
    shift = rng.uniform(-0.3, 0.3, 3)
    box = np.array([*(centre + shift - half), *(centre + shift + half)])
    # The object space's own scale: Q(y / size) in a box size times larger, so the
    # gradient's scale changes by 1 / size (the band must follow it).
    size = draw(st.sampled_from([1e-3, 1.0, 1e3]))
    coeffs = reparametrise(coeffs, np.eye(3) / size, np.zeros(3))
    m = random_map(rng)
    m[:, :3] /= size  # and back to a similar size in the world
    return tuple(float(c) for c in coeffs), tuple(box * size), m


@st.composite
def quadric_rays(draw):
    """A placed quadric and a ray from outside its box aimed at a point in it."""
    coeffs, box, m = draw(quadric_cases())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lo, hi = np.array(box[:3]), np.array(box[3:])
    target = m[:, :3] @ rng.uniform(lo, hi) + m[:, 3]
    d = unit(rng.normal(size=3))
    o = target - 10.0 ** rng.uniform(0.7, 3.5) * d
    return quadrics(m, coeffs, box), coeffs, box, o, d


def cast(shape, o, d, t_min=0.0, t_max=np.inf):
    o = np.asarray(o, dtype=np.float64).reshape(3, -1)
    d = np.asarray(d, dtype=np.float64).reshape(3, -1)
    n = d.shape[1]
    with np.errstate(**NAN_SOURCES):
        return shape.intersect_all(
            o, d, np.broadcast_to(t_min, (n,)), np.broadcast_to(t_max, (n,))
        )[0]


def inverse_of(shape) -> np.ndarray:
    return shape.object_cm[:, :, 0]


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def _mpv(values):
    return [mp.mpf(float(x)) for x in values]


def _object(inverse, x, translate):
    m = [_mpv(row) for row in inverse]
    x = _mpv(x)
    return [sum(m[i][j] * x[j] for j in range(3)) + (m[i][3] if translate else 0) for i in range(3)]


def _q(c, p):
    x, y, z = p
    return (
        c[0] * x * x
        + c[1] * y * y
        + c[2] * z * z
        + c[3] * x * y
        + c[4] * x * z
        + c[5] * y * z
        + c[6] * x
        + c[7] * y
        + c[8] * z
        + c[9]
    )


def _grad(c, p):
    x, y, z = p
    return [
        2 * c[0] * x + c[3] * y + c[4] * z + c[6],
        2 * c[1] * y + c[3] * x + c[5] * z + c[7],
        2 * c[2] * z + c[4] * x + c[5] * y + c[8],
    ]


def error_scale(coeffs, box, inverse, o, d, t) -> float:
    """``E = Q_abs(c) + |grad Q|_abs(c) . X``: the size of what evaluating Q adds up."""
    c = np.abs(np.asarray(coeffs, float))
    corner = np.maximum(np.abs(box[:3]), np.abs(box[3:]))
    q_abs = float(_q(c, corner))
    grad_abs = np.array([float(v) for v in _grad(c, corner)])
    m = np.abs(inverse)
    x = m[:, :3] @ np.abs(o) + m[:, 3] + abs(t) * (m[:, :3] @ np.abs(d))
    return q_abs + float(grad_abs @ (x + corner))


def exact_roots(coeffs, box, inverse, o, d, t_min=0.0, t_max=mp.inf, slack_of=None):
    """Every exact crossing ``(t, |f'(t)|, margin)`` of the ray with the clipped quadric.

    ``margin`` is how far t is from a decision: from ``t_min``/``t_max`` and from the
    box's faces, along the ray (a root within its error of one may go either way).
    Roots out of range or out of the box are listed too (``inside`` False).
    """
    c = _mpv(coeffs)
    lo, hi = _mpv(box[:3]), _mpv(box[3:])
    with mp.workdps(DPS):
        oo, dd = _object(inverse, o, True), _object(inverse, d, False)
        # f(t) = a t^2 + 2 b t + q, exactly
        q0 = _q(c, oo)
        a = _q(c, dd) - (c[6] * dd[0] + c[7] * dd[1] + c[8] * dd[2]) - c[9]
        b = sum(g * x for g, x in zip(_grad(c, oo), dd, strict=True)) / 2
        roots = []
        if a == 0:
            if b != 0:
                roots = [-q0 / (2 * b)]
        else:
            disc = b * b - a * q0
            if disc >= 0:
                roots = [(-b - mp.sqrt(disc)) / a, (-b + mp.sqrt(disc)) / a]
        out = []
        for t in roots:
            p = [oo[i] + t * dd[i] for i in range(3)]
            slope = abs(2 * (a * t + b))
            margin = min(abs(t - t_min), abs(t - t_max))
            for i in range(3):
                if dd[i] != 0:
                    margin = min(
                        margin, abs(p[i] - lo[i]) / abs(dd[i]), abs(p[i] - hi[i]) / abs(dd[i])
                    )
            inside = all(lo[i] <= p[i] <= hi[i] for i in range(3)) and t_min < t < t_max
            out.append((t, slope, margin, inside))
        return out, a, b, q0


def exact_nearest(coeffs, box, inverse, o, d, t_min=0.0, t_max=mp.inf):
    """``(t or None, robust)``: the exact hit, and whether rounding cannot change it."""
    roots, a, b, q0 = exact_roots(coeffs, box, inverse, o, d, t_min, t_max)
    e = 128 * U64 * error_scale(coeffs, box, inverse, o, d, 0.0)
    robust = True
    for t, slope, margin, _ in roots:
        if slope == 0 or margin * slope <= 1e3 * e * (1 + abs(float(t))):
            robust = False
    if not roots and a != 0:
        # No real root: robust only if the parabola stays well away from zero.
        robust = abs((b * b - a * q0) / a) > 1e3 * e
    hits = [t for t, _, _, inside in roots if inside]
    return (min(hits) if hits else None), robust


# --------------------------------------------------------------------------------------
# Q1, Q2


@ORACLE
@given(case=quadric_rays())
@example(
    case=(
        quadrics(np.eye(3, 4), FAMILIES[8], (-1, -1, -1, 1, 1, 1)),
        FAMILIES[8],
        (-1, -1, -1, 1, 1, 1),
        np.array([0.2, 0.1, 1e6]),
        np.array([0.0, 0.0, -1.0]),
    )
)
def test_hits_lie_on_the_surface_and_are_the_exact_nearest_root(case):
    shape, coeffs, box, o, d = case
    inverse = inverse_of(shape)
    t = float(cast(shape, o, d)[0])
    assert not np.isnan(t)
    e = 128 * U64 * error_scale(coeffs, box, inverse, o, d, t if np.isfinite(t) else 0.0)
    if np.isfinite(t):
        with mp.workdps(DPS):
            oo, dd = _object(inverse, o, True), _object(inverse, d, False)
            p = [oo[i] + mp.mpf(t) * dd[i] for i in range(3)]
            assert abs(float(_q(_mpv(coeffs), p))) <= e
    t_exact, robust = exact_nearest(coeffs, box, inverse, o, d)
    if not robust:
        return
    assert (t_exact is None) == np.isinf(t), (t_exact, t)
    if t_exact is not None:
        roots, *_ = exact_roots(coeffs, box, inverse, o, d)
        slope = next(s for r, s, _, _ in roots if r == t_exact)
        assert abs(t - float(t_exact)) <= 2 * e / float(slope) + 4 * U64 * abs(t)


@ORACLE
@given(case=quadric_rays(), window=st.sampled_from(["from the first", "short"]))
def test_t_is_the_nearest_root_in_range(case, window):
    shape, coeffs, box, o, d = case
    inverse = inverse_of(shape)
    t_first = float(cast(shape, o, d)[0])
    if not np.isfinite(t_first):
        return
    t_min, t_max = (
        (t_first * (1 + 1e-9), np.inf)
        if window == "from the first"
        else (0.0, t_first * (1 - 1e-9))
    )
    t = float(cast(shape, o, d, t_min, t_max)[0])
    t_exact, robust = exact_nearest(coeffs, box, inverse, o, d, mp.mpf(t_min), mp.mpf(t_max))
    if not robust:
        return
    assert (t_exact is None) == np.isinf(t)
    if t_exact is not None:
        e = 128 * U64 * error_scale(coeffs, box, inverse, o, d, t)
        roots, *_ = exact_roots(coeffs, box, inverse, o, d)
        slope = next(s for r, s, _, _ in roots if r == t_exact)
        assert abs(t - float(t_exact)) <= 2 * e / float(slope) + 4 * U64 * abs(t)


# --------------------------------------------------------------------------------------
# Q3: the band, spawned rays


def spawn_directions(normal, rng, n):
    """Directions with ``w . n > 0``: uniform, grazing down to 1e-12, and along n."""
    w = unit(rng.normal(size=(3, n)))
    cos = normal @ w
    w = np.where(cos < 0, w - 2 * cos * normal[:, None], w)
    tangent = unit(w - (normal @ w) * normal[:, None])
    grazing = unit(tangent + 10.0 ** rng.uniform(-12, -1, n) * normal[:, None])
    w = np.where(np.arange(n) % 3 == 0, grazing, w)
    w[:, -1] = normal
    return w[:, (normal @ w) > 0]


@BULK
@given(case=quadric_rays(), seed=st.integers(0, 2**32 - 1))
def test_the_band_is_honest_and_spawned_rays_never_rehit(case, seed):
    shape, coeffs, box, o, d = case
    inverse = inverse_of(shape)
    t = cast(shape, o, d)
    if not np.isfinite(t[0]):
        return
    s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), t)
    c = _mpv(coeffs)
    with mp.workdps(DPS):
        # The reported point is within half its band of the surface (first order:
        # |Q| over the world gradient's length).
        p = _object(inverse, s.point[:, 0], True)
        grad = np.array([float(g) for g in _grad(c, p)])
        world_grad = np.linalg.norm(inverse[:, :3].T @ grad)
        assert abs(float(_q(c, p))) / world_grad <= s.band[0] / 2
    normal = s.normal[:, 0]
    came_from_outside = normal @ d < 0
    if not came_from_outside:
        normal = -normal
    rng = np.random.default_rng(seed)
    for w in (spawn_directions(normal, rng, 24), spawn_directions(-normal, rng, 12)):
        n = w.shape[1]
        origin = offset_origin(
            np.repeat(s.point, n, axis=1),
            np.repeat(normal[:, None], n, axis=1),
            np.repeat(s.band, n),
            w,
        )
        again = shape.intersect_all(origin, w, np.repeat(s.band, n), np.full(n, np.inf))[0]
        side = np.sign(w.T @ s.normal[:, 0])  # + where the origin went along the gradient
        for i in range(n):
            with mp.workdps(DPS):
                value = _q(c, _object(inverse, origin[:, i], True))
            assert np.sign(float(value)) == side[i], "the spawned origin is not off the surface"
            outward = side[i] > 0 if came_from_outside else side[i] < 0
            if outward and shape.convex[0] and came_from_outside:
                assert np.isinf(again[i]), "a ray leaving a convex quadric hit it again"
            if np.isfinite(again[i]):
                roots, *_ = exact_roots(
                    coeffs, box, inverse, origin[:, i], w[:, i], mp.mpf(float(s.band[0]))
                )
                e = 128 * U64 * error_scale(coeffs, box, inverse, origin[:, i], w[:, i], again[i])
                genuine = [
                    r
                    for r, slope, margin, inside in roots
                    if r > 0
                    and abs(float(r) - again[i])
                    <= 2 * e / max(float(slope), 1e-300) + 1e-9 * again[i]
                ]
                assert genuine, f"a self-hit at t = {again[i]:.3g} (band {s.band[0]:.3g})"


def test_spawned_rays_through_the_aggregate_never_rehit():
    """End to end: SurfaceHits.spawn from a convex and a non-convex quadric."""
    text = (
        "(Material m (ml 1)) (Camera c)"
        " (Quadric e (coeffs 1 4 .25 .5 .2 -.3 .1 0 0 -1) (bounds -2 -2 -3 2 2 3) (material m))"
        " (Quadric h (coeffs 1 1 -1 0 0 0 0 0 0 -.25) (bounds -2 -2 -2 2 2 2) (material m))"
        " (G g (I c1 c) (I a e (S 1 2 .5) (R 30 1 1 0) (T -1.5 0 -8))"
        " (I b h (S .5 .5 .5) (R 70 1 0 0) (T 1.5 0 -8))) (Render g)"
    )
    world = flatten(parse_scene(text))
    aggregate = Aggregate(world)
    rng = np.random.default_rng(0)
    d = unit(np.array([[0.0], [0.0], [-1.0]]) + rng.uniform(-0.3, 0.3, (3, 600)))
    rays = Rays(np.zeros((3, 1)), d)
    hits = aggregate.intersect_closest(rays)
    keep = np.flatnonzero(hits.prim >= 0)
    assert np.isin([0, 1], hits.prim).all()
    rays, hits = Rays(np.zeros((3, 1)), d[:, keep]), hits.take(keep)
    at = aggregate.surface(rays, hits)
    back = unit(at.geometric + 0.7 * unit(rng.normal(size=at.normal.shape)))
    back = np.where(np.einsum("ij,ij->j", back, at.geometric) > 0, back, at.geometric)
    again = aggregate.intersect_closest(Rays(at.spawn(back), back, at.band, np.inf))
    convex = hits.prim == 0
    assert np.all(again.prim[convex] != 0)
    # The hyperboloid may be met again, but never within a hair of where the ray left.
    same = (again.prim == hits.prim) & ~convex
    assert np.all(again.t[same] > 1e-6)


# --------------------------------------------------------------------------------------
# Q4: degenerate quadrics and rays


@pytest.mark.parametrize("distance", [1.0, 1e4, 1e8, 1e12])
def test_planes_are_exact_near_and_far(distance):
    rng = np.random.default_rng(int(np.log10(distance)))
    m = random_map(rng)
    box = (-3, -3, -3, 3, 3, 3)
    shape = quadrics(m, (0, 0, 0, 0, 0, 0, 1, -2, 0.5, 0.25), box)  # x - 2y + z/2 + 1/4 = 0
    target_obj = np.array([0.25, 0.25, 0.0])  # on the plane
    target = m[:, :3] @ target_obj + m[:, 3]
    d = unit(rng.normal(size=(3, 50)))
    o = target[:, None] - distance * d
    t = shape.intersect_pairs(np.zeros(50, int), o, d, np.zeros(50), np.full(50, np.inf))
    inverse = inverse_of(shape)
    for i in range(50):
        t_exact, robust = exact_nearest(
            (0, 0, 0, 0, 0, 0, 1, -2, 0.5, 0.25), box, inverse, o[:, i], d[:, i]
        )
        if robust:
            assert t_exact is not None
            assert t[i] == pytest.approx(float(t_exact), rel=64 * U64)


def test_rays_parallel_to_a_cylinders_axis_and_along_a_cones_line():
    cylinder = quadrics(np.eye(3, 4), (1, 0, 1, 0, 0, 0, 0, 0, 0, -1), (-2, -2, -2, 2, 2, 2))
    for x in (0.0, 0.5, 1.0, 1.5, np.nextafter(1.0, 2)):
        for dy in (1.0, -1.0, -0.0 + 1):
            assert np.isinf(cast(cylinder, (x, -5 * dy, 0), (0, dy, 0))[0])  # a = 0 and b = 0
    # Nearly parallel: a tiny but not zero; the wall is met where it should be.
    d = unit(np.array([1e-9, 1.0, 0.0]))
    t = cast(cylinder, (0.5, -1.9, 0), d)[0]
    assert np.isinf(t)  # 0.5 + 1e-9 t reaches 1 only at t = 5e8, far outside the box
    t = cast(cylinder, (1 - 1e-9, -1.9, 0), d)[0]
    assert t == pytest.approx(1.0, rel=1e-6)
    # A cone x^2 + z^2 = y^2: along the generator (1, 1, 0) from (0, -1, 0), a = 0 exactly.
    cone = quadrics(np.eye(3, 4), (1, -1, 1, 0, 0, 0, 0, 0, 0, 0), (-2, -2, -2, 2, 2, 2))
    t = cast(cone, (0, -1, 0), unit([1.0, 1.0, 0.0]))[0]
    assert t == pytest.approx(np.sqrt(0.5), rel=4 * U64)
    # In the cone's line itself (Q = 0 all along): no crossing, no NaN.
    assert np.isinf(cast(cone, (-1, -1, 0), unit([1.0, 1.0, 0.0]))[0])


@settings(max_examples=60, deadline=None)
@given(
    y=st.floats(0.5, 1.5),
    family=st.sampled_from(
        [
            (1, 1, 1, 0, 0, 0, 0, 0, 0, -1),
            (1, 0, 0, 0, 0, 0, 0, 0, 0, 0),
            (0, 1, 1, 0, 0, 0, 0, 0, 0, -1),
        ]
    ),
)
@example(y=1.0, family=(1, 1, 1, 0, 0, 0, 0, 0, 0, -1))
@example(y=1.0, family=(0, 1, 1, 0, 0, 0, 0, 0, 0, -1))
def test_double_roots_are_finite(y, family):
    # Tangent rays to a sphere and to a cylinder, and every ray on a double plane x^2 = 0.
    shape = quadrics(np.eye(3, 4), family, (-2, -2, -2, 2, 2, 2))
    t = cast(shape, (-5, y, 0), (1, 0, 0))[0]
    assert not np.isnan(t)
    if np.isfinite(t):
        with np.errstate(**NAN_SOURCES):
            s = shape.surface(
                np.array([0]),
                np.array([[-5.0], [y], [0.0]]),
                np.array([[1.0], [0.0], [0.0]]),
                np.array([t]),
            )
        assert (
            np.isfinite(s.point).all() and np.isfinite(s.band).all() and np.isfinite(s.normal).all()
        )


# --------------------------------------------------------------------------------------
# Q5: scale invariance, no NaN


@BULK
@given(case=quadric_rays(), scale=st.sampled_from([1e-3, 1e3]))
def test_scaling_the_scene_scales_the_distances(case, scale):
    shape, coeffs, box, o, d = case
    inverse = inverse_of(shape)
    t = float(cast(shape, o, d)[0])
    t_exact, robust = exact_nearest(coeffs, box, inverse, o, d)
    world = shape.world_cm[:, :, 0]
    t_scaled = float(cast(quadrics(world * scale, coeffs, box), o * scale, d)[0])
    if not robust:
        return
    assert np.isfinite(t) == np.isfinite(t_scaled)
    if np.isfinite(t):
        e = 128 * U64 * error_scale(coeffs, box, inverse, o, d, t)
        roots, *_ = exact_roots(coeffs, box, inverse, o, d)
        slope = float(next(s for r, s, _, _ in roots if r == t_exact))
        assert abs(t_scaled / scale - t) <= 4 * e / slope + 8 * U64 * t


@BULK
@given(case=quadric_rays())
def test_multiplying_the_coefficients_keeps_the_surface(case):
    shape, coeffs, box, o, d = case
    world = shape.world_cm[:, :, 0]
    t = float(cast(shape, o, d)[0])
    for factor in (3.0, -1e30, 1e-30):
        other = tuple(c * factor for c in coeffs)
        t_other = float(cast(quadrics(world, other, box), o, d)[0])
        inverse = inverse_of(shape)
        _, robust = exact_nearest(coeffs, box, inverse, o, d)
        if robust:
            assert np.isfinite(t) == np.isfinite(t_other)
            if np.isfinite(t):
                assert t_other == pytest.approx(t, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    o=st.tuples(*[st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e8, -1e-300])] * 3),
    d=st.tuples(*[st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-300, 0.6])] * 3),
    family=st.sampled_from(FAMILIES),
)
@example(o=(0.0, 0.0, 0.0), d=(0.0, 0.0, 0.0), family=FAMILIES[3])
@example(o=(-1.0, -1.0, 0.0), d=(1.0, 1.0, 0.0), family=FAMILIES[3])
def test_no_input_gives_nan(o, d, family):
    shape = quadrics(np.eye(3, 4), family, (-1, -1, -1, 1, 1, 1))
    o, d = np.array(o).reshape(3, 1), np.array(d).reshape(3, 1)
    t = cast(shape, o, d)
    assert not np.isnan(t).any()
    if np.isfinite(t[0]):
        with np.errstate(**NAN_SOURCES):
            s = shape.surface(np.array([0]), o, d, t)
        assert (
            np.isfinite(s.point).all() and np.isfinite(s.normal).all() and np.isfinite(s.band).all()
        )

"""Numerical robustness of the cylinder and cone kernels, as properties (ROBUSTNESS.md).

Both kinds run through :mod:`raytracer.shapes.axial` (the canonical solid under an affine
map), so every property is checked for the four variants: cylinder and cone, closed and
open. Primitives are drawn as random affine maps of the canonical solid: rotated,
stretched by ``10**U(-2, 2)`` per axis (so radius and height differ and the cross
section is an ellipse), sometimes mirrored, moved up to 1e3 away, and inverted in
floating point as the flattener inverts them (so the two maps are each other's inverse
only to about ``u cond``, which the error band must cover); rays come from
``10**U(0.1, 3)`` sizes away, aimed at random points in and around the solid.

* **On the surface**: a hit point lies on the exact surface (the float map's exact
  image of the canonical solid) within its stated bound, half the band.
* **Nearest root**: ``t`` is the nearest crossing of the exact line (mpmath, on the exact
  float inputs; an oracle that tries each part on its own, not the kernel's intervals),
  to within the rounding of the object-space ray, except where the exact crossing is
  within 1e-7 of a rim, a tangency or the apex (there either answer is right).
* **Spawned rays** (B4): a ray leaving a hit outwards (``w . n_out > 0``), from the
  origin ``offset_origin`` gives it and with ``t_min = band``, never meets the primitive
  again: exactly zero re-hits; a ray into the solid meets its far side, not its start.
  Also through the :class:`~raytracer.accel.aggregate.Aggregate` and ``SurfaceHits.spawn``.
* **Hard cases** (issue 15): rays through a cap's rim into the solid always hit there (the
  test is watertight), rays tangent to a rim, rays along the axis, rays in a cap's
  plane, rays through the apex and along the cone's side stay finite and sensible.
* **Scale invariance**: the same scene scaled by 1e-3 and 1e3 gives the same hits at
  scaled distances.
* **No NaN ever**, from any finite ray, in float64 and float32.

Floating-point exceptions: the kernels run under ``invalid``/``divide``/``over`` =
"raise"; where they divide by zero on purpose they say so with ``np.errstate``.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.hits import offset_origin
from raytracer.core.rays import Rays
from raytracer.scene import parse_scene
from raytracer.shapes import axial
from raytracer.shapes.cone import PROFILE as CONE
from raytracer.shapes.cylinder import PROFILE as CYLINDER
from raytracer.world.model import flatten

U64 = 2.0**-53
DPS = 60
AMBIGUOUS = 1e-7  # object-space distance of an exact crossing from a rim, tangency or apex
NAN_SOURCES = {"invalid": "raise", "divide": "raise", "over": "raise"}
VARIANTS = [
    pytest.param(CYLINDER, True, id="cylinder"),
    pytest.param(CYLINDER, False, id="open-cylinder"),
    pytest.param(CONE, True, id="cone"),
    pytest.param(CONE, False, id="open-cone"),
]
BULK = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
seeds = st.integers(0, 2**32 - 1)

# --------------------------------------------------------------------------------------
# Primitives and rays


def random_map(rng, stretch=2.0, far=3.0) -> np.ndarray:
    """A ``(3, 4)`` world_from_object map: rotated, stretched, maybe mirrored, moved."""
    q1, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q2, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    scale = 10.0 ** rng.uniform(-stretch, stretch, 3)
    linear = q1 @ np.diag(scale) @ q2
    centre = rng.normal(size=3) * 10.0 ** rng.uniform(-1, far)
    return np.concatenate([linear, centre[:, None]], axis=1)


def inverse_map(world: np.ndarray) -> np.ndarray:
    """The object_from_world map, computed as the collector computes it."""
    linear_inv = np.linalg.inv(world[..., :3])
    offset = -np.einsum("...ij,...j->...i", linear_inv, world[..., 3])
    return np.concatenate([linear_inv, offset[..., None]], axis=-1)


def shape_of(profile, closed, world, dtype=np.float64) -> axial.AxialShapes:
    world = np.asarray(world, dtype=np.float64).reshape(-1, 3, 4)
    inverse = inverse_map(world)
    n = len(world)
    return axial.AxialShapes.of(
        axial.AxialKernel(profile, closed),
        np.arange(n),
        world.astype(dtype),
        inverse.astype(dtype),
        np.zeros(n, dtype=np.intp),
    )


def to_world(world, p_obj) -> np.ndarray:
    return world[:, :3] @ p_obj + world[:, 3:4]


def size_of(world) -> float:
    """The largest semi-axis of the primitive's frame."""
    return float(np.linalg.svd(world[:, :3], compute_uv=False)[0])


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


def canonical_points(rng, n, profile, spread=0.3) -> np.ndarray:
    """Points in and around the canonical solid, ``(3, n)``."""
    z = rng.uniform(-spread, 1 + spread, n)
    angle = rng.uniform(0, 2 * np.pi, n)
    reach = np.clip(1 - z * (1 - profile.top_radius), 0.05, 1)
    rho = reach * rng.uniform(0, 1 + spread, n)
    return np.stack([rho * np.cos(angle), rho * np.sin(angle), z])


def camera_rays(rng, world, profile, n, distance=(0.1, 3.0)):
    """Rays from ``10**U(distance)`` sizes away, aimed at points in and around the solid."""
    target = to_world(world, canonical_points(rng, n, profile))
    centre = to_world(world, np.array([[0.0], [0.0], [0.5]]))
    away = unit(rng.normal(size=(3, n)))
    o = centre + size_of(world) * 10.0 ** rng.uniform(*distance, n) * away
    return o, unit(target - o)


def kernel_t(shape, o, d, t_min=0.0):
    n = o.shape[1]
    with np.errstate(**NAN_SOURCES):
        return shape.intersect_pairs(
            np.zeros(n, dtype=np.intp), o, d, np.broadcast_to(t_min, (n,)), np.full(n, np.inf)
        )


def kernel_surface(shape, o, d, t):
    with np.errstate(**NAN_SOURCES):
        return shape.surface(np.zeros(len(t), dtype=np.intp), o, d, t)


# --------------------------------------------------------------------------------------
# Exact arithmetic on the exact float inputs


def _mp_map(m):
    return [[mp.mpf(float(x)) for x in row] for row in np.asarray(m)]


def _apply(m, v, translate):
    return [sum(m[i][j] * v[j] for j in range(3)) + (m[i][3] if translate else 0) for i in range(3)]


def exact_crossings(profile, closed, object_from_world, origin, direction):
    """Every crossing of the exact line with the surface, and whether one is ambiguous.

    The line is the float origin and direction mapped by the float ``object_from_world``,
    exactly. Each part is tried on its own: the side's quadratic (``x^2 + y^2 = 1`` or
    ``= (1 - z)^2``) kept where ``0 <= z <= 1``, each cap's plane kept where ``rho <= 1``.
    A crossing within :data:`AMBIGUOUS` (object space) of a rim, the apex or a tangency
    makes the ray ambiguous.

    Returns
    -------
    crossings : sorted list of (t, cos)
        Each crossing's ``t`` (mpf) and the cosine of the angle between the line and the
        surface's normal there (float; small for grazing crossings).
    ambiguous : bool
    """
    with mp.workdps(DPS):
        m = _mp_map(object_from_world)
        o = _apply(m, [mp.mpf(float(x)) for x in origin], True)
        d = _apply(m, [mp.mpf(float(x)) for x in direction], False)
        length = mp.sqrt(sum(x * x for x in d))
        eps = mp.mpf(AMBIGUOUS)
        out, ambiguous = [], False
        if profile is CYLINDER:
            a = d[0] ** 2 + d[1] ** 2
            b = o[0] * d[0] + o[1] * d[1]
            c = o[0] ** 2 + o[1] ** 2 - 1
        else:
            fz = o[2] - 1
            a = d[0] ** 2 + d[1] ** 2 - d[2] ** 2
            b = o[0] * d[0] + o[1] * d[1] - fz * d[2]
            c = o[0] ** 2 + o[1] ** 2 - fz**2
        disc = b * b - a * c
        roots = []
        if a != 0:
            half_chord = mp.sqrt(abs(disc)) / abs(a) * length  # object-space length
            if half_chord < eps:
                ambiguous = True
            if disc >= 0:
                roots = [(-b - mp.sqrt(disc)) / a, (-b + mp.sqrt(disc)) / a]
        elif b != 0:
            roots = [-c / (2 * b)]
        for t in roots:
            p = [o[i] + t * d[i] for i in range(3)]
            if -eps <= p[2] <= 1 + eps and min(abs(p[2]), abs(1 - p[2])) < eps:
                ambiguous = True  # at a rim, or the apex
            if 0 <= p[2] <= 1:
                normal = [p[0], p[1], 0 if profile is CYLINDER else 1 - p[2]]
                out.append((t, _cosine(normal, d)))
        if closed:
            for level in (0, 1) if profile is CYLINDER else (0,):
                if d[2] == 0:
                    ambiguous |= abs(o[2] - level) < eps
                    continue
                t = (level - o[2]) / d[2]
                rho = mp.sqrt((o[0] + t * d[0]) ** 2 + (o[1] + t * d[1]) ** 2)
                ambiguous |= abs(rho - 1) < eps
                if rho <= 1:
                    out.append((t, _cosine([0, 0, 1], d)))
        return sorted(out), ambiguous


def _cosine(normal, d) -> float:
    dot = sum(normal[i] * d[i] for i in range(3))
    return float(abs(dot) / mp.sqrt(sum(x * x for x in normal) * sum(x * x for x in d)))


def first_after(crossings, t_min=0.0):
    """The first crossing ``(t, cos)`` after ``t_min``, or None."""
    after = [c for c in crossings if c[0] > t_min]
    return after[0] if after else None


def distance_to_surface(profile, world, point, normal) -> float:
    """The exact distance from ``point`` to the nearest part's surface, along ``normal``.

    The surface is the exact image of the canonical solid under the float ``world`` map:
    the line ``point + s normal`` is taken back by the exact inverse of ``world``.
    """
    with mp.workdps(DPS):
        w = mp.matrix([[mp.mpf(float(x)) for x in row[:3]] for row in world])
        inv = w**-1
        t = [mp.mpf(float(x)) for x in world[:, 3]]
        rel = [mp.mpf(float(point[i])) - t[i] for i in range(3)]
        o = [sum(inv[i, j] * rel[j] for j in range(3)) for i in range(3)]
        n = [mp.mpf(float(x)) for x in normal]
        d = [sum(inv[i, j] * n[j] for j in range(3)) for i in range(3)]
        candidates = [abs(o[2] / d[2]), abs((o[2] - 1) / d[2])] if d[2] != 0 else []
        if profile is CYLINDER:
            a, b = d[0] ** 2 + d[1] ** 2, o[0] * d[0] + o[1] * d[1]
            c = o[0] ** 2 + o[1] ** 2 - 1
        else:
            fz = o[2] - 1
            a = d[0] ** 2 + d[1] ** 2 - d[2] ** 2
            b = o[0] * d[0] + o[1] * d[1] - fz * d[2]
            c = o[0] ** 2 + o[1] ** 2 - fz**2
        disc = b * b - a * c
        if a != 0 and disc >= 0:
            candidates += [abs((-b - mp.sqrt(disc)) / a), abs((-b + mp.sqrt(disc)) / a)]
        if profile is CONE:  # the apex itself
            apex = [sum(w[i, j] * (1 if j == 2 else 0) for j in range(3)) + t[i] for i in range(3)]
            candidates.append(
                mp.sqrt(sum((mp.mpf(float(point[i])) - apex[i]) ** 2 for i in range(3)))
            )
        return float(min(candidates))


# --------------------------------------------------------------------------------------
# On the surface, and the nearest root


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@BULK
@given(seed=seeds)
@example(seed=0)
def test_hit_points_lie_on_the_surface_within_their_bound(profile, closed, seed):
    rng = np.random.default_rng(seed)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    o, d = camera_rays(rng, world, profile, 24)
    t = kernel_t(shape, o, d)
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert np.isfinite(s.point).all() and np.isfinite(s.band).all()
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=0), 1, rtol=1e-15)
    for i in range(hit.sum()):
        gap = distance_to_surface(profile, world, s.point[:, i], s.normal[:, i])
        assert gap <= 0.5 * s.band[i], f"hit {i}: {gap:.3g} off the surface, band {s.band[i]:.3g}"


def object_ray_error(inverse, o, d) -> float:
    """A bound on how far rounding moves the object-space ray, in its ``t`` units."""
    a = np.abs(inverse)
    origin_terms = a[:, :3] @ np.abs(o) + a[:, 3]
    d_obj = inverse[:, :3] @ d
    return float(np.linalg.norm(origin_terms) / np.linalg.norm(d_obj))


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@BULK
@given(seed=seeds)
@example(seed=1)
def test_t_is_the_nearest_exact_crossing(profile, closed, seed):
    rng = np.random.default_rng(seed)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    inverse = inverse_map(world)
    o, d = camera_rays(rng, world, profile, 24)
    t = kernel_t(shape, o, d)
    checked = 0
    for i in range(o.shape[1]):
        crossings, ambiguous = exact_crossings(profile, closed, inverse, o[:, i], d[:, i])
        if ambiguous:
            continue
        checked += 1
        exact = first_after(crossings)
        if exact is None:
            assert t[i] == np.inf, f"ray {i}: a hit at {t[i]} where the exact line misses"
            continue
        # The object-space ray's rounding (a few dozen ulps of its terms), which moves the
        # crossing along the ray by that over the cosine with the normal, plus 8u of t.
        t_exact, cos = float(exact[0]), exact[1]
        tol = 64 * U64 * object_ray_error(inverse, o[:, i], d[:, i]) / cos + 8 * U64 * t_exact
        assert abs(t[i] - t_exact) <= tol, f"ray {i}: t = {t[i]!r}, exact {t_exact!r}"
    assert checked >= 12


# --------------------------------------------------------------------------------------
# Spawned rays (B4)


def spawn_directions(normal, rng, per_hit):
    """``(3, M, K)`` unit directions round each normal: all over, and grazing ones."""
    m = normal.shape[1]
    w = unit(rng.normal(size=(3, m * per_hit))).reshape(3, m, per_hit)
    # A third grazing: w.n = +-10**U(-16, -2).
    graze = slice(0, per_hit // 3)
    n = np.broadcast_to(normal[:, :, None], w.shape)
    along = np.sum(w * n, axis=0)
    flat = unit((w - along * n)[:, :, graze].reshape(3, -1)).reshape(3, m, per_hit // 3)
    cos = rng.choice([-1.0, 1.0], flat.shape[1:]) * 10.0 ** rng.uniform(-16, -2, flat.shape[1:])
    w[:, :, graze] = unit(
        (flat * np.sqrt(1 - cos**2) + cos * n[:, :, graze]).reshape(3, -1)
    ).reshape(flat.shape)
    return w


def assert_no_rehit(profile, closed, shape, s, rng, per_hit=24, dtype=np.float64):
    """Rays spawned from hits ``s``: outwards never re-hit, inwards meet the far side."""
    outward = s.normal
    w = spawn_directions(outward.astype(np.float64), rng, per_hit).astype(dtype)
    k = w.shape[2]
    point = np.repeat(s.point, k, axis=1)
    normal = np.repeat(outward, k, axis=1)
    band = np.repeat(s.band, k)
    w = w.reshape(3, -1)
    origins = offset_origin(point, normal, band, w)
    t2 = kernel_t(shape, origins, w, band)
    # Leaving as offset_origin decides it, in the same arithmetic (in float32 a ray a hair
    # outwards in float64 may be sent in, and then it is an inward ray).
    leaving = vecmath.dot(normal, w) > 0
    rehit = np.isfinite(t2) & leaving
    assert not rehit.any(), f"{rehit.sum()} of {leaving.sum()} outward rays re-hit: {t2[rehit][:4]}"
    # Inwards: a hit much nearer than the solid's size is checked against the exact line.
    size = size_of(np.asarray(shape.world_cm[..., 0], dtype=np.float64))
    near = ~leaving & (t2 < 1e-6 * size)
    inverse = np.asarray(shape.object_cm[..., 0], dtype=np.float64)
    for i in np.flatnonzero(near)[:20]:
        crossings, _ = exact_crossings(profile, closed, inverse, origins[:, i], w[:, i])
        exact = first_after(crossings)
        assert exact is not None, f"an inward ray re-hit at {t2[i]!r}, the exact line never does"
        # A short way out (an inward ray grazing the side, or crossing near a rim) is
        # real: t is then ill-conditioned, but it is that way out, not the start.
        exit_t = float(exact[0])
        assert 0.5 * exit_t - band[i] <= t2[i] <= 2 * exit_t + band[i], (
            f"an inward ray re-hit at {t2[i]!r} (exact first crossing {exit_t!r})"
        )
    return leaving.sum()


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@BULK
@given(seed=seeds)
@example(seed=2)
def test_spawned_rays_never_rehit(profile, closed, seed):
    rng = np.random.default_rng(seed)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    o, d = camera_rays(rng, world, profile, 32)
    t = kernel_t(shape, o, d)
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert_no_rehit(profile, closed, shape, s, rng)


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@BULK
@given(seed=seeds)
@example(seed=3)
def test_float32_spawned_rays_never_rehit(profile, closed, seed):
    """B4 in float32, where B10 promises it: coordinates <= 1e2, stretches <= 10."""
    rng = np.random.default_rng(seed)
    world = random_map(rng, stretch=1.0, far=2.0)
    shape = shape_of(profile, closed, world, np.float32)
    o, d = camera_rays(rng, world, profile, 32, distance=(0.1, 2.0))
    o, d = o.astype(np.float32), d.astype(np.float32)
    t = kernel_t(shape, o, d, np.float32(0))
    assert t.dtype == np.float32
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert s.point.dtype == np.float32
    assert_no_rehit(profile, closed, shape, s, rng, dtype=np.float32)


SCENE = """
(Material m (color 1 1 1) (ml 1))
(Cylinder k (radius .4) (bottom .1 -1 .2) (top -.2 1.3 0) (material m) {open})
(Cone c (radius .7) (bottom 0 -.5 0) (top .3 1 .1) (material m) {open})
(Camera cam)
(G g (I cam1 cam) (I k1 k (S {s} {t} 1) (R 30 1 2 3) (T 1 2 -3)) (I c1 c (S 1 {s} {t}) (T -2 0 -4)))
(Render g)
"""


@settings(max_examples=20, deadline=None)
@given(
    seed=seeds,
    s=st.floats(-2, 2).map(lambda e: 10.0**e),
    t=st.sampled_from([1.0, -1.0, 0.1]),
    is_open=st.booleans(),
)
def test_spawned_rays_leave_cleanly_through_the_aggregate(seed, s, t, is_open):
    """B4 end to end: the aggregate's hits and surface, ``SurfaceHits.spawn(w, same_side)``.

    Neither ``intersect_any`` nor ``intersect_closest`` finds the primitive a ray leaves
    outwards from, closed or open, cylinder or cone.
    """
    text = SCENE.format(open="(open 1)" if is_open else "", s=s, t=t)
    aggregate = Aggregate(flatten(parse_scene(text)))
    rng = np.random.default_rng(seed)
    eye = np.zeros((3, 1))
    targets = np.concatenate(
        [
            np.array([[1.0], [2.0], [-3.0]]) + rng.normal(size=(3, 48)) * 0.5 * max(s, 1),
            np.array([[-2.0], [0.0], [-4.0]]) + rng.normal(size=(3, 48)) * 0.5 * max(s, 1),
        ],
        axis=1,
    )
    rays = Rays(np.broadcast_to(eye, (3, 96)).copy(), unit(targets - eye))
    hits = aggregate.intersect_closest(rays)
    keep = np.flatnonzero(hits.prim >= 0)
    at = aggregate.surface(rays.take(keep), hits.take(keep))
    facing = at.geometric
    w = spawn_directions(facing, rng, 12)
    for j in range(w.shape[2]):
        wj = w[:, :, j]
        origin = at.spawn(wj, same_side=True)
        leaving = np.sum(facing * wj, axis=0) > 0
        outward = leaving & (at.outward > 0)  # leaving the outside of a convex primitive
        with np.errstate(**NAN_SOURCES):
            again = aggregate.intersect_closest(Rays(origin, wj, at.band, np.inf))
        same = again.prim == hits.prim[keep]
        assert not (same & outward).any()


# --------------------------------------------------------------------------------------
# Hard cases


@pytest.mark.parametrize(("profile", "closed"), [VARIANTS[0], VARIANTS[2]])
@BULK
@given(seed=seeds)
@example(seed=4)
def test_rays_through_a_rim_into_the_solid_always_hit_there(profile, closed, seed):
    """Watertightness at the caps' rims: no ray slips between a cap and the side."""
    rng = np.random.default_rng(seed)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    n = 64
    angle = rng.uniform(0, 2 * np.pi, n)
    level = rng.integers(0, 2, n) if profile is CYLINDER else np.zeros(n, int)
    rim = np.stack([np.cos(angle), np.sin(angle), level.astype(float)])
    # Aimed through the rim at a point well inside: the line enters right at the rim.
    inside = np.stack([0.3 * np.cos(angle + 2), 0.3 * np.sin(angle + 2), rng.uniform(0.2, 0.4, n)])
    rim_w, inside_w = to_world(world, rim), to_world(world, inside)
    d = unit(inside_w - rim_w)
    o = rim_w - size_of(world) * 10.0 ** rng.uniform(0, 2, n) * d
    t = kernel_t(shape, o, d)
    assert np.isfinite(t).all(), f"{np.isinf(t).sum()} of {n} rays slipped through a rim"
    expected = np.linalg.norm(rim_w - o, axis=0)
    np.testing.assert_allclose(t, expected, rtol=1e-9, atol=1e-9 * size_of(world))


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
def test_rays_tangent_to_a_rim_or_in_a_caps_plane_stay_finite(profile, closed):
    rng = np.random.default_rng(7)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    levels = (0.0, 1.0) if profile is CYLINDER else (0.0,)
    o_obj, d_obj = [], []
    for level in levels:
        for y in (1.0, 1 - 1e-15, 1 + 1e-15, 0.5, 0.0):  # tangent to the rim, and across the cap
            o_obj.append((-5.0, y, level))
            d_obj.append((1.0, 0.0, 0.0))
        o_obj.append((-5.0, 0.0, level + 1e-300))
        d_obj.append((1.0, 0.0, 0.0))
    o = to_world(world, np.array(o_obj).T)
    d = unit(world[:, :3] @ np.array(d_obj).T)
    t = kernel_t(shape, o, d)
    assert not np.isnan(t).any()
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert np.isfinite(s.normal).all() and np.isfinite(s.band).all()
    # Where a ray in a cap's plane hits, it is on that cap's rim or plane.
    p_obj = inverse_map(world)[:, :3] @ s.point + inverse_map(world)[:, 3:4]
    assert (np.abs(np.hypot(p_obj[0], p_obj[1])) <= 1 + 1e-9).all()


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
def test_rays_along_the_axis(profile, closed):
    """Down the axis's direction, inside the radius: the cap (closed) or nothing / the apex."""
    rng = np.random.default_rng(8)
    world = random_map(rng)
    shape = shape_of(profile, closed, world)
    n = 32
    angle, rho = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.random(n)) * 0.999
    rho[:4] = 0.0  # on the axis itself
    start = np.stack([rho * np.cos(angle), rho * np.sin(angle), np.full(n, 3.0)])
    o = to_world(world, start)
    axis = unit(world[:, 2:3])
    d = np.broadcast_to(-axis, (3, n)).copy()
    t = kernel_t(shape, o, d)
    assert not np.isnan(t).any()
    height = float(np.linalg.norm(world[:, 2]))
    if profile is CYLINDER:
        # The top cap, 2 heights down; open: through, with no hit at all.
        expected = np.full(n, 2 * height) if closed else np.full(n, np.inf)
        np.testing.assert_allclose(t, expected, rtol=1e-12)
    else:
        # The side from outside, at z = 1 - rho: (2 + rho) heights down; the apex on the axis.
        np.testing.assert_allclose(t, (2 + rho) * height, rtol=1e-9, atol=1e-12 * height)
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert np.isfinite(s.normal).all()
    if profile is CYLINDER and closed:
        # The cap's normal: the axis as a covector, away from the solid.
        n_cap = unit(inverse_map(world)[2, :3][:, None])
        np.testing.assert_allclose(s.normal, np.broadcast_to(n_cap, s.normal.shape), atol=1e-12)


def test_the_apex_from_every_side():
    """Rays aimed at the apex: no NaN; where they hit it, the normal is the axis, unit."""
    rng = np.random.default_rng(9)
    for closed in (True, False):
        world = random_map(rng)
        shape = shape_of(CONE, closed, world)
        apex = to_world(world, np.array([[0.0], [0.0], [1.0]]))
        n = 200
        d = unit(rng.normal(size=(3, n)))
        o = apex - 3 * size_of(world) * d
        t = kernel_t(shape, o, d)
        assert not np.isnan(t).any()
        hit = np.isfinite(t)
        assert hit.any()
        s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
        assert np.isfinite(s.normal).all() and np.isfinite(s.band).all()
        np.testing.assert_allclose(np.linalg.norm(s.normal, axis=0), 1, rtol=1e-14)


@pytest.mark.parametrize("closed", [True, False])
def test_rays_along_the_cones_side_and_grazing_it(closed):
    """Lines parallel to a side (the quadratic's leading term vanishes) and tangent to it."""
    rng = np.random.default_rng(10)
    world = random_map(rng)
    shape = shape_of(CONE, closed, world)
    n = 64
    angle = rng.uniform(0, 2 * np.pi, n)
    rim = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)])
    side = np.array([[0.0], [0.0], [1.0]]) - rim  # along the side, up to the apex
    # Offsets across the side: 0 (on it), tiny, inward and outward.
    across = np.stack([np.cos(angle), np.sin(angle), np.ones(n)]) / np.sqrt(2)
    offset = rng.choice([0.0, 1e-12, -1e-12, 0.1, -0.1], n)
    start = rim + offset * across - 2 * side
    o = to_world(world, start)
    d = unit(world[:, :3] @ side)
    t = kernel_t(shape, o, d)
    assert not np.isnan(t).any()
    hit = np.isfinite(t)
    s = kernel_surface(shape, o[:, hit], d[:, hit], t[hit])
    assert np.isfinite(s.normal).all() and np.isfinite(s.band).all()
    # Well inside the cone's side (offset -0.1) a parallel line crosses the solid.
    assert hit[offset == -0.1].all()


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@pytest.mark.parametrize("k", [1e-3, 1e3])
def test_scale_invariance(profile, closed, k):
    rng = np.random.default_rng(11)
    world = random_map(rng, far=1.0)
    o, d = camera_rays(rng, world, profile, 200)
    t = kernel_t(shape_of(profile, closed, world), o, d)
    scaled = world * k
    t_k = kernel_t(shape_of(profile, closed, scaled), o * k, d)
    same = np.isfinite(t) == np.isfinite(t_k)
    assert same.mean() >= 0.99  # only grazing rays may change their minds
    both = np.isfinite(t) & np.isfinite(t_k)
    np.testing.assert_allclose(t_k[both], k * t[both], rtol=1e-9)


special = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 1e-8, -1e-8, 1e8, 3.0])


@pytest.mark.parametrize(("profile", "closed"), VARIANTS)
@settings(max_examples=200, deadline=None)
@given(
    o=st.tuples(special, special, special),
    d=st.tuples(special, special, special),
    dtype=st.sampled_from([np.float64, np.float32]),
)
# A direction so short that its square underflows and a root overflows (once a
# FloatingPointError in press_roots): across the axis, and along it (the cone).
@example(o=(1.0, 1e8, 0.0), d=(1e-300, 0.0, 0.0), dtype=np.float64)
@example(o=(1.0, 1e8, 0.0), d=(0.0, 0.0, 1e-300), dtype=np.float64)
# A cap hit at a subnormal distance from the axis: rim / rho overflowed where unused.
@example(o=(0.0, 0.0, 0.5), d=(0.0, 1e-300, 1e8), dtype=np.float64)
# Cap planes crossed past the float range (beyond the drawn values; _slab overflowed).
@example(o=(0.0, 0.0, 3.0), d=(1.0, 0.0, 1e-308), dtype=np.float64)
@example(o=(0.0, 0.0, 0.5), d=(0.0, 0.0, 5e-324), dtype=np.float64)
def test_no_nan_from_any_finite_ray(profile, closed, o, d, dtype):
    shape = shape_of(profile, closed, np.eye(3, 4), dtype)
    o_ = np.array(o, dtype=dtype)[:, None]
    d_ = np.array(d, dtype=dtype)[:, None]
    with np.errstate(**NAN_SOURCES):
        t = shape.intersect_pairs(
            np.zeros(1, np.intp), o_, d_, np.zeros(1, dtype), np.full(1, np.inf, dtype)
        )
        assert not np.isnan(t).any() and t.dtype == dtype
        if np.isfinite(t).all():
            s = shape.surface(np.zeros(1, np.intp), o_, d_, t)
            assert np.isfinite(s.normal).all() and np.isfinite(s.band).all()

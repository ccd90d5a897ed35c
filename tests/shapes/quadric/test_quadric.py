"""Tests of :mod:`raytracer.shapes.quadric` and its kernel :mod:`raytracer.shapes.quadric_kernel`.

* the reader: defaults (the unit sphere in -1..1), located errors for an empty box and
  all-zero coefficients, a located warning for a quadric with no point in its box;
* :func:`range_in_box` against a dense scan, :func:`is_convex` on every family;
* analytic hits: the sphere, planes (a linear equation) from near and far, a cylinder
  along and across its axis, a cone along one of its lines, clipping (the far root
  counts where the near one is outside the box), tangent rays;
* bounds hold every point of the clipped surface; ``intersect_all`` and
  ``intersect_pairs`` are identical; float32 is finite and close;
* renders agree with the reference tracer (``tests/shapes/quadric/reference.py``), quadrics
  transformed non-uniformly, mirrored, made of glass, at depth 3; twenty-four of them in
  the BVH render exactly as brute force does; the aggregate learns which are convex.

The numerical properties are in ``tests/shapes/quadric/test_robustness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.core.errors import SceneError, SceneWarning
from raytracer.scene import parse_scene
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.quadric import (
    DEFAULT_BOUNDS,
    UNIT_SPHERE,
    Quadric,
    Quadrics,
    QuadricSet,
    is_convex,
    normalized,
    range_in_box,
)
from raytracer.world.model import flatten
from tests import reference_tracer

MATERIAL = "(Material m (color 1 1 1) (ml 1))"

# name: (coefficients A..J, convex)
FAMILIES = {
    "sphere": ((1, 1, 1, 0, 0, 0, 0, 0, 0, -1), True),
    "ellipsoid": ((1, 4, 0.25, 0.5, 0.2, -0.3, 0.1, 0, 0, -1), True),
    "cylinder": ((1, 1, 0, 0, 0, 0, 0, 0, 0, -0.25), True),
    "paraboloid": ((1, 1, 0, 0, 0, 0, 0, 0, -1, 0), True),
    "plane": ((0, 0, 0, 0, 0, 0, 0, 1, 0, 0.5), True),
    "slab": ((1, 1, 0, 2, 0, 0, 0, 0, 0, -1), True),  # (x + y)^2 = 1: two planes
    "cone": ((1, 1, -1, 0, 0, 0, 0, 0, 0, 0), False),
    "hyperboloid": ((1, 1, -1, 0, 0, 0, 0, 0, 0, -0.25), False),
    "two sheets": ((1, 1, -1, 0, 0, 0, 0, 0, 0, 0.25), False),
    "saddle": ((1, -1, 0, 0, 0, 0, 0, 0, -1, 0), False),
    "inside out": ((-1, -1, -1, 0, 0, 0, 0, 0, 0, 1), False),
}


def read(text: str) -> Quadric:
    scene = parse_scene(f"{MATERIAL} {text} (G g) (Render g)")
    return next(d for d in scene.definitions.values() if isinstance(d, Quadric))


def quadrics(world_from_object, coeffs, box=DEFAULT_BOUNDS, dtype=np.float64) -> Quadrics:
    """A :class:`Quadrics` of ``(P, 3, 4)`` maps, one coefficient row or one per map."""
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    p = len(w)
    full = np.concatenate([w, np.tile([0.0, 0.0, 0.0, 1.0], (p, 1, 1))], axis=1)
    inverse = np.linalg.inv(full)[:, :3]
    rows = np.broadcast_to(np.asarray(coeffs, float), (p, 10))
    boxes = np.broadcast_to(np.asarray(box, float), (p, 6))
    quadric_set = QuadricSet(
        w,
        inverse,
        np.zeros(p, np.intp),
        coeffs=np.array([normalized(c) for c in rows]),
        box=boxes.copy(),
        convex=np.array([is_convex(c) for c in rows]),
    )
    (shape,) = quadric_set.astype(dtype).shapes(0)
    return shape


IDENTITY = np.eye(3, 4)


def cast(shape, origin, direction, t_min=0.0, t_max=np.inf):
    o = np.asarray(origin, float).reshape(3, 1)
    d = np.asarray(direction, float).reshape(3, -1)
    d = d / np.linalg.norm(d, axis=0)
    n = d.shape[1]
    return shape.intersect_all(o, d, np.full(n, t_min), np.full(n, t_max))[0]


def affine(rng, n, scale=2.0):
    maps = []
    for _ in range(n):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        s = np.diag(rng.uniform(0.4, scale, 3) * rng.choice([-1, 1], 3))
        maps.append(np.concatenate([q @ s, rng.uniform(-2, 2, (3, 1))], axis=1))
    return np.array(maps)


# --------------------------------------------------------------------------------------
# The reader


def test_the_defaults_are_the_unit_sphere_in_the_unit_box():
    q = read("(Quadric q (material m))")
    assert q.coeffs == UNIT_SPHERE and q.bounds == DEFAULT_BOUNDS
    q = read("(Quadric q (coeffs 0 0 0 0 0 0 0 1 0 0) (bounds -2 -1 -3 2 1 3) (material m))")
    assert q.coeffs[7] == 1 and q.bounds == (-2, -1, -3, 2, 1, 3)


@pytest.mark.parametrize(
    ("subs", "message", "at"),
    [
        ("(bounds 1 -1 -1 -1 1 1)", "need x0 < x1, got 1 and -1", "-1 1 1)"),
        ("(bounds -1 -1 -1 1 -1 1)", "need y0 < y1, got -1 and -1", "-1 1)"),
        ("(bounds -1 -1 2 1 1 2)", "need z0 < z1", "2)"),
        ("(coeffs 0 0 0 0 0 0 0 0 0 0)", "must not all be zero", "0 0 0 0 0 0 0 0 0 0)"),
    ],
)
def test_bad_bounds_or_coefficients_are_located_errors(subs, message, at):
    text = f"{MATERIAL} (Quadric q {subs} (material m)) (G g) (Render g)"
    with pytest.raises(SceneError, match=message) as error:
        parse_scene(text)
    assert (error.value.where.line, error.value.where.col) == (1, text.rindex(at) + 1)


def test_a_quadric_needs_a_material_and_ten_coefficients():
    with pytest.raises(SceneError, match="quadric 'q' has no"):
        parse_scene("(Quadric q) (G g) (Render g)")
    with pytest.raises(SceneError, match="needs 10, got 3"):
        parse_scene(f"{MATERIAL} (Quadric q (coeffs 1 1 1) (material m)) (G g) (Render g)")


def test_a_quadric_with_no_point_in_its_box_is_a_located_warning():
    text = f"{MATERIAL}\n(Quadric q (bounds 2 2 2 3 3 3) (material m)) (G g) (Render g)"
    with pytest.warns(SceneWarning, match=r"2:1: .*'q' has no point in its bounds .*positive"):
        parse_scene(text)
    text = f"{MATERIAL} (Quadric q (coeffs -1 0 0 0 0 0 0 0 0 -1) (material m)) (G g) (Render g)"
    with pytest.warns(SceneWarning, match="negative all over the box"):
        parse_scene(text)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(FAMILIES)), st.integers(0, 2**32 - 1))
def test_range_in_box_matches_a_dense_scan(name, seed):
    rng = np.random.default_rng(seed)
    coeffs = FAMILIES[name][0]
    lo = rng.uniform(-2, 0.5, 3)
    hi = lo + rng.uniform(0.2, 2.5, 3)
    low, high = range_in_box(coeffs, lo, hi)
    axes = [np.linspace(lo[i], hi[i], 41) for i in range(3)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    a, b, c, d, e, f, g, h, i, j = coeffs
    q = (
        a * x * x
        + b * y * y
        + c * z * z
        + d * x * y
        + e * x * z
        + f * y * z
        + g * x
        + h * y
        + i * z
        + j
    )
    assert low <= q.min() + 1e-12 and high >= q.max() - 1e-12
    # and the extremes are attained (the grid is within a grid step of them)
    step = np.max(hi - lo) / 40
    slope = np.abs(coeffs).sum() * (np.abs(np.concatenate([lo, hi])).max() + 1) * 4
    assert low >= q.min() - slope * step and high <= q.max() + slope * step


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_convexity_is_the_quadratic_parts_semidefiniteness(name):
    coeffs, convex = FAMILIES[name]
    assert is_convex(coeffs) is convex


def test_convexity_is_decided_exactly():
    # A cylinder about the axis (1, 1, 0)/sqrt(2): S has the exact eigenvalue 0.
    assert is_convex((0.5, 0.5, 1, -1, 0, 0, 0, 0, 0, -1))
    # A hair more on the off-diagonal, and it is a hyperbolic cylinder.
    assert not is_convex((0.5, 0.5, 1, -1 - 2**-50, 0, 0, 0, 0, 0, -1))


def test_coefficients_are_scaled_by_a_power_of_two():
    c = normalized((1e-6, 0, 0, 0, 0, 0, 0, 0, 0, -3e-6))
    assert 1 <= np.abs(c).max() < 2
    assert c[9] / c[0] == -3e-6 / 1e-6


def test_quadrics_flatten_with_their_boxes_and_convexity():
    scene = parse_scene(
        f"{MATERIAL} (Quadric s (material m))"
        " (Quadric c (coeffs 1 1 -1 0 0 0 0 0 0 0) (material m)) (Camera cam)"
        " (G g (I c1 cam) (I a s (T 1 2 3)) (I b c (S 1 2 3))) (Render g)"
    )
    world = flatten(scene)
    assert world.primitive_counts() == {"quadric": 2}
    quadric_set = world.of_kind("quadric")
    assert isinstance(quadric_set, ShapeSet) and isinstance(quadric_set.shapes(0)[0], Shape)
    np.testing.assert_array_equal(quadric_set.convex, [True, False])
    lo, hi = quadric_set.bounds()
    np.testing.assert_allclose(lo, [[0, 1, 2], [-1, -2, -3]], rtol=1e-14, atol=1e-13)
    np.testing.assert_allclose(hi, [[2, 3, 4], [1, 2, 3]], rtol=1e-14, atol=1e-13)
    assert quadric_set.smallest_feature() == pytest.approx(1.0)
    aggregate = Aggregate(world)
    np.testing.assert_array_equal(aggregate.convex, [True, False])
    assert quadric_set.astype(np.float32).coeffs.dtype == np.float32


# --------------------------------------------------------------------------------------
# Geometry


def test_the_unit_sphere_from_outside_and_inside():
    shape = quadrics(IDENTITY, UNIT_SPHERE)
    assert cast(shape, (0, 0, 5), (0, 0, -1))[0] == 4.0
    assert cast(shape, (0, 0, 0), (0, 0, -1))[0] == 1.0
    assert cast(shape, (0, 0, 0), (0.6, 0.8, 0))[0] == pytest.approx(1.0, rel=1e-15)
    s = shape.surface(
        np.array([0]),
        np.array([[0.0], [0.0], [5.0]]),
        np.array([[0.0], [0.0], [-1.0]]),
        np.array([4.0]),
    )
    np.testing.assert_array_equal(s.point.ravel(), [0, 0, 1])
    np.testing.assert_array_equal(s.normal.ravel(), [0, 0, 1])


@pytest.mark.parametrize("distance", [3.0, 1e3, 1e8])
def test_a_plane_is_a_linear_equation_near_and_far(distance):
    # 2 y - 1 = 0 in the box -4..4: the plane y = 0.5.
    shape = quadrics(IDENTITY, (0, 0, 0, 0, 0, 0, 0, 2, 0, -1), (-4, -4, -4, 4, 4, 4))
    d = np.array([0.3, -1.0, 0.2])
    d /= np.linalg.norm(d)
    o = np.array([0.0, 0.5, 0.0]) - distance * d
    t = cast(shape, o, d)[0]
    assert t == pytest.approx(distance, rel=4e-16 * max(1, distance / 10))
    # Parallel to the plane, above it and in it: no hit.
    assert np.isinf(cast(shape, (0, 1, 0), (1, 0, 0))[0])
    assert np.isinf(cast(shape, (0, 0.5, 0), (1, 0, 0))[0])
    # Its normal is the gradient: +y.
    s = shape.surface(np.array([0]), o.reshape(3, 1), d.reshape(3, 1), np.array([t]))
    np.testing.assert_allclose(s.normal.ravel(), [0, 1, 0], atol=1e-15)
    assert abs(s.point[1, 0] - 0.5) <= s.band[0]


def test_a_cylinder_along_and_across_its_axis():
    # x^2 + z^2 = 1/4 around the y axis, clipped to |y| <= 1: open at both ends.
    shape = quadrics(IDENTITY, (1, 0, 1, 0, 0, 0, 0, 0, 0, -0.25))
    assert np.isinf(cast(shape, (0, 5, 0), (0, -1, 0))[0])  # along the axis, inside: a = 0
    assert np.isinf(cast(shape, (0.5, 5, 0), (0, -1, 0))[0])  # along its surface line
    assert np.isinf(cast(shape, (2, 5, 0), (0, -1, 0))[0])  # along the axis, outside
    assert cast(shape, (5, 0, 0), (-1, 0, 0))[0] == 4.5
    assert cast(shape, (0, 0, 0), (-1, 0, 0))[0] == 0.5
    # Through the open end: the inside wall, from inside.
    d = np.array([0.3, -1.0, 0.0])
    t = cast(shape, (0, 1.5, 0), d)[0]
    assert t == pytest.approx(np.linalg.norm(d) * 0.5 / 0.3, rel=1e-14)


def test_a_cone_along_one_of_its_lines_and_through_its_apex():
    cone = (1, 0, 1, 0, 0, 0, 0, 0, 0, 0)
    shape = quadrics(IDENTITY, (1, -1, 1, 0, 0, 0, 0, 0, 0, 0), (-2, -2, -2, 2, 2, 2))
    # Parallel to the line x = y, z = 0 of the cone (a = 0): one crossing, the linear root.
    o = np.array([0.0, -1.0, 0.0])
    t = cast(shape, o, (1, 1, 0))[0]
    assert t == pytest.approx(np.sqrt(2) / 2, rel=1e-15)
    # Through the apex along the axis: a double root at the apex; finite or a miss, not NaN.
    t = cast(shape, (0, 5, 0), (0, -1, 0))[0]
    assert t == 5.0 or np.isinf(t)
    assert cone[0] == 1


def test_clipping_counts_the_far_root_where_the_near_one_is_outside():
    # The unit sphere clipped to z <= 0.5: looking down the axis from above, the near
    # root (z = 1) is outside the box, so the ray goes in and meets the far side.
    shape = quadrics(IDENTITY, UNIT_SPHERE, (-1, -1, -1, 1, 1, 0.5))
    assert cast(shape, (0, 0, 5), (0, 0, -1))[0] == 6.0
    # Both roots outside: a miss.
    shape = quadrics(IDENTITY, UNIT_SPHERE, (-1, -1, -0.5, 1, 1, 0.5))
    assert np.isinf(cast(shape, (0, 0, 5), (0, 0, -1))[0])
    # The box's faces are not part of the surface: a ray through the opening meets nothing else.
    assert np.isinf(cast(shape, (0, 0, 0), (0, 0, 1))[0])


def test_tangent_rays_are_finite():
    shape = quadrics(IDENTITY, UNIT_SPHERE)
    for y in (1.0, np.nextafter(1.0, 0), np.nextafter(1.0, 2)):
        t = cast(shape, (0, y, 5), (0, 0, -1))[0]
        assert not np.isnan(t) and (np.isinf(t) or t == pytest.approx(5.0, rel=1e-7))
    # A double plane, x^2 = 0: every crossing is a double root.
    shape = quadrics(IDENTITY, (1, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    t = cast(shape, (3, 0.2, 0.1), (-1, 0.1, 0))[0]
    assert not np.isnan(t)


def surface_points(coeffs, box, n, rng) -> np.ndarray:
    """``(3, m)`` points of the quadric inside its box: roots along random lines."""
    lo, hi = np.asarray(box[:3], float), np.asarray(box[3:], float)
    o = rng.uniform(lo, hi, (n, 3)).T
    d = rng.normal(size=(3, n))
    shape = quadrics(IDENTITY, coeffs, box)
    t = shape.intersect_all(
        o, d / np.linalg.norm(d, axis=0), np.full(n, -np.inf), np.full(n, np.inf)
    )
    hit = np.isfinite(t[0])
    return o[:, hit] + t[0, hit] * (d / np.linalg.norm(d, axis=0))[:, hit]


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(sorted(FAMILIES)), st.integers(0, 2**32 - 1))
def test_bounds_hold_every_point_of_the_clipped_surface(name, seed):
    rng = np.random.default_rng(seed)
    box = (-1.2, -0.8, -1.5, 0.9, 1.1, 1.0)
    p = surface_points(FAMILIES[name][0], box, 2000, rng)
    maps = affine(rng, 3)
    shape = quadrics(maps, FAMILIES[name][0], box)
    lo, hi = shape.bounds()
    for i, m in enumerate(maps):
        world = m[:, :3] @ p + m[:, 3:]
        assert np.all(world >= lo[i][:, None]) and np.all(world <= hi[i][:, None])
    _, radii = shape.bounding_spheres()
    assert np.all(radii > 0)


def test_all_and_pairs_give_identical_distances():
    rng = np.random.default_rng(7)
    names = sorted(FAMILIES)
    maps = affine(rng, len(names))
    shapes = [
        quadrics(m, FAMILIES[name][0], (-1, -1, -1, 1, 1, 1))
        for m, name in zip(maps, names, strict=True)
    ]
    # One shape holding every family: stack the single ones.
    shape = Quadrics(
        shapes[0].kernel,
        np.arange(len(names)),
        np.concatenate([s.world_cm for s in shapes], axis=2),
        np.concatenate([s.object_cm for s in shapes], axis=2),
        np.zeros(len(names), np.intp),
        {
            key: np.concatenate([s.columns[key] for s in shapes], axis=-1)
            for key in ("s", "g", "j", "lo", "hi")
        },
        np.concatenate([s.convex for s in shapes]),
    )
    o = rng.uniform(-6, 6, (3, 300))
    d = rng.uniform(-1, 1, (3, 1)) - o
    d /= np.linalg.norm(d, axis=0)
    t_min, t_max = np.zeros(300), np.full(300, np.inf)
    every = shape.intersect_all(o, d, t_min, t_max)
    assert np.isfinite(every).mean() > 0.05
    p = len(names)
    prims, rays = np.repeat(np.arange(p), 300), np.tile(np.arange(300), p)
    pairs = shape.intersect_pairs(prims, o[:, rays], d[:, rays], t_min[rays], t_max[rays])
    np.testing.assert_array_equal(every.ravel(), pairs)
    shared = shape.intersect_all(o[:, :1], d, t_min, t_max)
    pairs = shape.intersect_pairs(prims, o[:, :1], d[:, rays], t_min[rays], t_max[rays])
    np.testing.assert_array_equal(shared.ravel(), pairs)
    picked = shape.select(np.array([4, 1]))
    np.testing.assert_array_equal(picked.intersect_all(o, d, t_min, t_max), every[[4, 1]])
    np.testing.assert_array_equal(picked.convex, shape.convex[[4, 1]])


def test_float32_is_finite_and_close_to_float64():
    rng = np.random.default_rng(3)
    for name in sorted(FAMILIES):
        maps = affine(rng, 2)
        o = rng.uniform(-6, 6, (3, 300))
        d = rng.uniform(-1, 1, (3, 300)) - o
        d /= np.linalg.norm(d, axis=0)
        t64 = quadrics(maps, FAMILIES[name][0]).intersect_all(
            o, d, np.zeros(300), np.full(300, np.inf)
        )
        shape32 = quadrics(maps, FAMILIES[name][0], dtype=np.float32)
        o32, d32 = o.astype(np.float32), d.astype(np.float32)
        t32 = shape32.intersect_all(
            o32, d32, np.zeros(300, np.float32), np.full(300, np.inf, np.float32)
        )
        assert t32.dtype == np.float32 and not np.isnan(t32).any()
        assert (np.isfinite(t64) == np.isfinite(t32)).mean() > 0.98, name
        both = np.isfinite(t64) & np.isfinite(t32)
        assert np.mean(np.abs(t32[both] - t64[both]) <= 1e-3 * (1 + t64[both])) > 0.98, name
        hit = np.flatnonzero(np.isfinite(t32[0]))
        s = shape32.surface(np.zeros(hit.size, int), o32[:, hit], d32[:, hit], t32[0, hit])
        assert s.point.dtype == np.float32 and np.isfinite(s.point).all() and np.all(s.band > 0)


# --------------------------------------------------------------------------------------
# Renders

SCENE = """
(Material m (color .8 .6 .4) (ml .7) (ma .2) (ms .3) (msp 20) (mr .2))
(Material f (color .5 .6 .9) (ml .8) (ma .2) (mr .3))
(Material glass (color .9 .9 1) (ml .1) (ma 0) (ms .3) (msp 60) (mr .1) (mt .8) (mtn 1.5))
(Quadric ball (material glass))
(Quadric tube (coeffs 1 0 1 0 0 0 0 0 0 -.25) (bounds -1 -1 -1 1 1 1) (material m))
(Quadric cone (coeffs 1 -1 1 0 0 0 0 0 0 0) (bounds -1 -1 -1 1 0 1) (material m))
(Quadric floor (coeffs 0 0 0 0 0 0 0 1 0 1) (bounds -3 -3 -3 3 3 3) (material f))
(Quadric waist (coeffs 1 -1 1 0 0.3 0 0 0 0 -.1) (bounds -.7 -.7 -.7 .7 .7 .7) (material m))
(Light sun (type 1) (color 1 1 1)) (Light p (type 2) (color 1 1 1) (falloff 1))
(Light a (type 0) (color .2 .2 .2))
(Camera c (n 1) (l -.5) (r .5) (b -.5) (t .5))
(G g0 (I c1 c (T 0 0 6)) (I s1 sun (R -30 1 0 0)) (I a1 a) (I p1 p (T 2 3 3))
 (I q1 ball (S 1 .5 -1) (T -1.5 1 1)) (I q2 tube (R 30 1 0 0) (T 1.5 1 0))
 (I q3 cone (S 1 1 1.4) (T 0 -0.2 0)) (I q4 floor) (I q5 waist (R 20 0 0 1) (T 1 -.5 1.5)))
(Render g0)
"""


@pytest.mark.parametrize("depth", [0, 3])
def test_quadrics_render_as_the_reference_tracer_says(depth):
    scene = parse_scene(SCENE)
    size = (30, 30)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    assert np.all(np.isfinite(image))
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    # Samples within rounding of a silhouette or a clipping edge may rightly differ.
    assert close.mean() >= 0.99, f"{(~close).sum()} pixels differ"


def test_many_quadrics_go_into_the_bvh_and_render_the_same():
    rows = " ".join(
        f"(I w{i} {('waist', 'cone', 'ball')[i % 3]} (S .3 .3 .3) (R {17 * i} 1 1 0)"
        f" (T {i % 6 - 2.5} {i // 6 - 1.5} {-(i % 3)}))"
        for i in range(24)
    )
    text = SCENE.replace("(I q4 floor)", rows)
    scene = parse_scene(text)
    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "28 quadrics should get a BVH"
    fast = raytracer.render(scene, size=(24, 24), spp=1, depth=2)
    brute = raytracer.render(scene, size=(24, 24), spp=1, depth=2, accelerate=False)
    assert np.array_equal(fast, brute)

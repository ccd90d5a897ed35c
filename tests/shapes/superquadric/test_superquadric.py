"""Tests of :mod:`raytracer.shapes.superquadric`: the ``Superquadric`` kind end to end.

* the reader: defaults (the unit sphere), the exponents, located errors for exponents
  outside (0, 4];
* the set and its shape: primitive counts and ids, which are convex, dtype casts, tight
  and conservative bounds (the support function of the solid under the map), the two
  intersection forms agreeing, analytic hits, float32, the hit surface;
* renders against the reference tracer (``tests/shapes/superquadric/reference.py``, a dense
  scan of SPEC.md's implicit function) with superquadrics transformed non-uniformly,
  mirrored, behind and made of glass, and many of them in a BVH against brute force.

The kernel's numerics (its error bound, the first root, spawned rays, the hard cases)
are tested in ``tests/shapes/superquadric/test_robustness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.core.errors import SceneError
from raytracer.core.rays import Rays
from raytracer.scene import parse_scene
from raytracer.shapes import superquadric_kernel as kernel
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.superquadric import SuperquadricSet, support
from raytracer.world.model import flatten
from tests import reference_tracer
from tests.shapes.superquadric import reference as reference_superquadric

HEAD = "(Material m (color .5 .5 .5) (ml 1)) (Camera c) "
EXPONENTS = [0.1, 0.2, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0]


def scene_with(*lines: str, instances: str = "(I q1 q)"):
    return parse_scene(HEAD + " ".join(lines) + f" (G g (I c1 c) {instances}) (Render g)")


def superquadric_set(maps, e, n) -> SuperquadricSet:
    """A set of ``(P, 3, 4)`` maps with exponents, inverted as the flattener does."""
    maps = np.asarray(maps, float).reshape(-1, 3, 4)
    full = np.concatenate([maps, np.tile([0.0, 0.0, 0.0, 1.0], (len(maps), 1, 1))], axis=1)
    inverse = np.linalg.inv(full)[:, :3]
    e, n = (np.broadcast_to(np.asarray(v, float), (len(maps),)).copy() for v in (e, n))
    return SuperquadricSet(maps, inverse, np.zeros(len(maps), dtype=np.intp), e=e, n=n)


def surface_points(e: float, n: float, count: int = 4000, seed: int = 0) -> np.ndarray:
    """``(3, K)`` points on the object-space surface: directions scaled onto F = 0.

    Random directions plus directions in the planes ``x = 0``, ``y = 0``, ``z = 0``
    (the creases of exponents above 2, where the extremes of star-like solids are) and
    the corners (those of box-like ones), each moved along itself by bisection on the
    reference's implicit function: an independent construction of the surface.
    """
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(3, count))
    angle = np.linspace(0, 2 * np.pi, 721)
    ring = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)])
    rings = [np.roll(ring, k, axis=0) for k in range(3)]
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).astype(float)
    u = np.concatenate([u, *rings, corners], axis=1)
    u /= np.linalg.norm(u, axis=0)
    lo, hi = np.zeros(u.shape[1]), np.full(u.shape[1], 2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = reference_superquadric.implicit(u * mid, e, n) < 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return u * lo


# --------------------------------------------------------------------------------------
# The scene command


def test_the_default_superquadric_is_the_unit_sphere():
    scene = scene_with("(Superquadric q (material m))")
    definition = scene.definitions["q"]
    assert (definition.e, definition.n, definition.material) == (1.0, 1.0, "m")
    world = flatten(scene)
    eye = np.array([0.0, 0.0, 5.0])
    hit = raytracer.cast_rays(world, eye, np.array([0.0, 0.0, -1.0]))
    assert hit.t == pytest.approx(4.0, rel=1e-14)


def test_exponents_are_read_in_order():
    scene = scene_with("(Superquadric q (exponents .25 {1 + 2}) (material m))")
    definition = scene.definitions["q"]
    assert (definition.e, definition.n) == (0.25, 3.0)


@pytest.mark.parametrize(
    "values, bad", [("0 1", "0"), ("1 4.5", "4.5"), ("-1 2", "-1"), ("2 -0.5", "-0.5")]
)
def test_exponents_outside_0_4_are_located_errors(values, bad):
    command = f"(Superquadric q (exponents {values}) (material m))"
    text = HEAD + command
    with pytest.raises(SceneError, match=r"exponent [en] = .* is outside \(0, 4\]") as error:
        parse_scene(text + " (G g) (Render g)")
    column = len(HEAD) + command.index(f" {bad}", command.index("exponents")) + 2
    assert (error.value.where.line, error.value.where.col) == (1, column)


def test_the_largest_exponents_are_allowed():
    definition = scene_with("(Superquadric q (exponents 4 4) (material m))").definitions["q"]
    assert (definition.e, definition.n) == (4.0, 4.0)


def test_a_superquadric_needs_two_exponents_and_a_material():
    with pytest.raises(SceneError, match="missing number"):
        scene_with("(Superquadric q (exponents 1) (material m))")
    with pytest.raises(SceneError, match="has no \\(material"):
        scene_with("(Superquadric q (exponents 1 1))")


# --------------------------------------------------------------------------------------
# The set and its shapes


def test_the_kind_is_counted_and_numbered_after_spheres():
    scene = scene_with(
        "(Superquadric q (exponents 3 1) (material m)) (Sphere s (material m))",
        instances="(I q1 q (T 3 0 0)) (I s1 s) (I q2 q (S 2 1 1))",
    )
    world = flatten(scene)
    assert world.primitive_counts() == {"sphere": 1, "superquadric": 2}
    sq = world.of_kind("superquadric")
    assert isinstance(sq, ShapeSet) and sq.count == 2
    (shape,) = sq.shapes(1)
    assert isinstance(shape, Shape)
    assert shape.ids.tolist() == [1, 2]
    assert shape.select(np.array([1])).ids.tolist() == [2]


def test_convex_exactly_where_both_exponents_are_at_most_two():
    e = np.array(EXPONENTS * len(EXPONENTS))
    n = np.repeat(EXPONENTS, len(EXPONENTS))
    (shape,) = superquadric_set(np.tile(np.eye(3, 4), (len(e), 1, 1)), e, n).shapes(0)
    assert shape.convex.dtype == bool
    assert np.array_equal(shape.convex, (e <= 2) & (n <= 2))


def test_astype_casts_every_float_array():
    sq = superquadric_set(np.eye(3, 4), 0.5, 3.0).astype(np.float32)
    assert sq.world_from_object.dtype == sq.e.dtype == np.float32
    (shape,) = sq.shapes(0)
    assert shape.a.dtype == shape.world_cm.dtype == np.float32


def random_map(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """A random affine map: rotation, non-uniform scale (maybe mirrored), translation."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    sizes = scale * 10.0 ** rng.uniform(-1, 1, size=3) * rng.choice([-1, 1], size=3)
    return np.concatenate([q * sizes, rng.normal(scale=3 * scale, size=(3, 1))], axis=1)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(EXPONENTS), st.sampled_from(EXPONENTS), st.integers(0, 2**32 - 1))
def test_bounds_hold_the_surface_and_are_tight(e, n, seed):
    world = random_map(np.random.default_rng(seed))
    lo, hi = superquadric_set(world, e, n).bounds()
    points = world[:, :3] @ surface_points(e, n, 3000, seed) + world[:, 3:]
    scale = np.abs(world).max()
    assert np.all(points >= lo.T - 1e-12 * scale) and np.all(points <= hi.T + 1e-12 * scale)
    # Tight: the box is the image's own (the support function), up to the sampling.
    size = hi - lo
    assert np.all(points.max(axis=1) >= hi[0] - 0.03 * size[0])
    assert np.all(points.min(axis=1) <= lo[0] + 0.03 * size[0])


def test_support_of_known_solids():
    # The sphere's half extents are the rows' lengths; the octahedron's their 1-norms
    # (the dual of the 1-norm is the max norm); a star's is its hull's, the octahedron's.
    rows = np.array([[[1.0, 2.0, 2.0], [0.0, 3.0, 4.0], [1.0, -1.0, 1.0]]])
    close = np.testing.assert_allclose
    close(support(rows, np.array([2.0]), np.array([2.0])), [[3, 5, 3**0.5]], rtol=1e-14)
    for e in (2.0, 3.0, 4.0):
        a, c = kernel.exponents(np.array([e]), np.array([e]))
        close(support(rows, a, c), [[2.0, 4.0, 1.0]], rtol=1e-14)
    # Box-like: nearly the rows' 1-norms (the corners reach out).
    a, c = kernel.exponents(np.array([0.1]), np.array([0.1]))
    close(support(rows, a, c), [[5.0, 7.0, 3.0]], rtol=0.1)


def test_analytic_hits():
    unit = np.eye(3, 4)[None]
    o = np.array([[0.3, 0.0, 0.3], [0.0, 0.0, 0.3], [5.0, 5.0, 5.0]])
    d = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, -1.0, -1.0]])
    cases = [
        (1.0, 1.0, 5.0 - np.sqrt(1 - 0.09), 0),  # the sphere
        (2.0, 2.0, 4.0, 1),  # the octahedron's tip
        (2.0, 2.0, 5.0 - 0.4, 2),  # its face |x| + |y| + |z| = 1
        (4.0, 4.0, 4.0, 1),  # the star's tip
    ]
    for e, n, expected, ray in cases:
        a, c = kernel.exponents(np.array([e]), np.array([n]))
        t = kernel.intersect(unit, a, c, o[:, ray : ray + 1], d[:, ray : ray + 1], 0.0, np.inf)
        assert t[0] == pytest.approx(expected, rel=1e-14), (e, n)
    # The star (e = n = 4) is thin: a ray at x = y = 0.3 passes between its spikes.
    a, c = kernel.exponents(np.array([4.0]), np.array([4.0]))
    assert np.isinf(kernel.intersect(unit, a, c, o[:, 2:], d[:, 2:], 0.0, np.inf)[0])


def test_intersect_all_and_pairs_agree():
    rng = np.random.default_rng(3)
    sq = superquadric_set([random_map(rng) for _ in range(7)], rng.choice(EXPONENTS, 7), 1.0)
    sq = SuperquadricSet(
        sq.world_from_object, sq.object_from_world, sq.material, e=sq.e, n=rng.choice(EXPONENTS, 7)
    )
    (shape,) = sq.shapes(0)
    origins = rng.normal(scale=8, size=(3, 300))
    targets = sq.world_from_object[rng.integers(0, 7, 300), :, 3].T + rng.normal(size=(3, 300))
    d = targets - origins
    d /= np.linalg.norm(d, axis=0)
    t_min, t_max = np.zeros(300), np.full(300, np.inf)
    every = shape.intersect_all(origins, d, t_min, t_max)
    assert np.isfinite(every).mean() > 0.05
    prims = np.repeat(np.arange(7), 300)
    rays = np.tile(np.arange(300), 7)
    pairs = shape.intersect_pairs(prims, origins[:, rays], d[:, rays], t_min[rays], t_max[rays])
    assert np.array_equal(pairs.reshape(7, 300), every)
    shared = shape.intersect_all(origins[:, :1], d, t_min, t_max)
    alone = shape.intersect_pairs(prims, origins[:, :1], d[:, rays], t_min[rays], t_max[rays])
    assert np.array_equal(alone.reshape(7, 300), shared)


def test_the_hit_surface():
    rng = np.random.default_rng(5)
    for e, n in [(0.2, 0.3), (1.0, 1.0), (3.0, 0.5), (0.5, 3.0), (4.0, 4.0)]:
        world = random_map(rng)
        (shape,) = superquadric_set(world, e, n).shapes(0)
        centre = world[:, 3:]
        # Random points, not the creases on the planes (their normals are one-sided).
        p_obj = surface_points(e, n, 500, 1)[:, :500]
        targets = world[:, :3] @ p_obj + centre
        origins = centre + 20 * np.abs(world).max() * rng.normal(size=(3, 1))
        d = targets - origins
        d /= np.linalg.norm(d, axis=0)
        size = d.shape[1]
        t = shape.intersect_all(origins, d, np.zeros(size), np.full(size, np.inf))[0]
        hit = np.isfinite(t)
        assert hit.mean() > 0.9
        s = shape.surface(np.zeros(hit.sum(), int), origins, d[:, hit], t[hit])
        assert np.all(np.isfinite(s.point)) and np.all(np.isfinite(s.normal))
        assert np.allclose(np.linalg.norm(s.normal, axis=0), 1.0)
        assert np.all(s.band > 0) and np.all(np.isfinite(s.band))
        # Outward: the solid is star-shaped about its centre; and a ray entering it
        # meets the outward normal head on.
        assert np.all(np.sum(s.normal * (s.point - centre), axis=0) > 0)
        assert np.all(np.sum(s.normal * d[:, hit], axis=0) < 1e-9)


def test_float32_is_finite_and_close():
    rng = np.random.default_rng(9)
    sq = superquadric_set([random_map(rng) for _ in range(6)], rng.choice(EXPONENTS, 6), 0.5)
    origins = rng.normal(scale=10, size=(3, 400))
    targets = sq.world_from_object[rng.integers(0, 6, 400), :, 3].T + rng.normal(size=(3, 400))
    d = targets - origins
    d /= np.linalg.norm(d, axis=0)
    t64 = sq.shapes(0)[0].intersect_all(origins, d, np.zeros(400), np.full(400, np.inf))
    (s32,) = sq.astype(np.float32).shapes(0)
    f32 = np.float32
    t32 = s32.intersect_all(
        origins.astype(f32), d.astype(f32), np.zeros(400, f32), np.full(400, np.inf, f32)
    )
    assert t32.dtype == np.float32 and not np.isnan(t32).any()
    both = np.isfinite(t32) & np.isfinite(t64)
    assert (np.isfinite(t32) == np.isfinite(t64)).mean() > 0.98
    assert np.allclose(t32[both], t64[both], rtol=1e-3)


# --------------------------------------------------------------------------------------
# Renders

SCENE = """
(Material red (color .8 .3 .2) (ma .2) (ml .6) (ms .4) (msp 30) (mr .25))
(Material blue (color .2 .4 .9) (ma .2) (ml .7) (ms .3) (msp 15))
(Material glass (color .9 .9 .9) (ma .05) (ml .1) (ms .5) (msp 60) (mt .8) (mtn 1.4))
(Material floor (color .7 .7 .6) (ma .2) (ml .7) (ms .1) (msp 5) (mr .3))
(Superquadric box (exponents .2 .3) (material red))
(Superquadric star (exponents 3 2.5) (material blue))
(Superquadric pill (exponents 1 .5) (material glass))
(Superquadric oct (exponents 2 2) (material red))
(Superquadric ground (exponents .1 .1) (material floor))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .5 .5 .5))
(Camera c (l -.5) (r .5) (b -.5) (t .5) (n 1))
(G g (I c1 c (T 0 .3 4.2) (R -8 1 0 0))
     (I a1 amb) (I p1 lamp (T 2 4 3)) (I s1 sun (R -50 1 0 0) (R 30 0 1 0))
     (I f1 ground (S 4 .1 4) (T 0 -1.2 0))
     (I b1 box (S .6 .4 .5) (R 25 0 1 0) (R 10 1 0 0) (T -1.1 -.4 -.5))
     (I t1 star (S .8 .8 .6) (R 40 1 1 0) (T 1 0 -.8))
     (I o1 oct (S -.5 .7 .5) (R 15 0 0 1) (T .1 -.3 -1.8))
     (I l1 pill (S .5 .9 .35) (R 70 1 0 0) (T .05 -.1 1.2)))
(Render g)
"""


@pytest.mark.parametrize("depth", [0, 3])
def test_superquadrics_render_as_the_reference_tracer_says(depth):
    # Non-uniform scales and rotations, a mirrored octahedron (S -.5 ...), a glass
    # pill in front of the others (mt, mtn), shadows, mirrors, transparent shadows.
    scene = parse_scene(SCENE)
    size = (40, 40)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    assert np.all(np.isfinite(image))
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    assert close.mean() >= 0.99, f"{(~close).sum()} pixels differ"


def test_float32_renders_close_to_float64():
    scene = parse_scene(SCENE)
    image64 = raytracer.render(scene, size=(32, 32), spp=1, depth=2)
    image32 = raytracer.render(scene, size=(32, 32), spp=1, depth=2, dtype=np.float32)
    assert np.all(np.isfinite(image32))
    close = np.abs(image32 - image64).max(axis=2) <= 2 / 255
    assert close.mean() >= 0.97


def test_many_superquadrics_in_the_bvh_render_as_brute_force():
    shapes = " ".join(
        f"(Superquadric q{k} (exponents {e} {n}) (material m))"
        for k, (e, n) in enumerate([(0.2, 1), (1, 3), (3, 0.5), (2, 2), (4, 1), (1, 1)])
    )
    rows = " ".join(
        f"(I s{i} q{i % 6} (S .35 .3 .4) (R {23 * i} 1 1 0) (T {i % 6 - 2.5} {i // 6 - 2} 0))"
        for i in range(30)
    )
    text = (
        "(Material m (color .6 .5 .4) (ma .2) (ml .6) (ms .3) (msp 20) (mr .3))"
        "(Light p (type 2) (color 1 1 1)) (Camera c (n 1.5))" + shapes
        + f"(G g (I c1 c (T 0 0 5)) (I p1 p (T 3 3 5)) {rows}) (Render g)"
    )  # fmt: skip
    scene = parse_scene(text)
    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "30 superquadrics should get a BVH"
    fast = raytracer.render(scene, size=(28, 28), spp=1, depth=2)
    brute = raytracer.render(scene, size=(28, 28), spp=1, depth=2, accelerate=False)
    assert np.array_equal(fast, brute)
    assert (fast.max(axis=2) > 0).mean() > 0.2


def test_a_ray_through_a_glass_superquadric_leaves_by_its_far_side():
    world = flatten(scene_with("(Superquadric q (exponents .3 2.5) (material m))"))
    aggregate = Aggregate(world)
    rays = Rays(np.array([[0.1], [0.2], [4.0]]), np.array([[0.0], [0.0], [-1.0]]))
    at = aggregate.surface(rays, aggregate.intersect_closest(rays))
    inward = rays.direction
    through = aggregate.intersect_closest(Rays(at.spawn(inward), inward, at.band, np.inf))
    far = reference_superquadric.first_root(
        at.point[:, 0], inward[:, 0], 0.3, 2.5, 1e-9, np.inf
    )  # the far side, by the reference
    assert through.prim[0] == 0 and through.t[0] == pytest.approx(far, rel=1e-9)

"""Tests of :mod:`raytracer.shapes.torus` (the ``Torus`` kind) and its kernel.

* the command: defaults, located errors for bad radii, spindle tori accepted;
* the flattener: the torus of outer radius 1 under ``M S(R + r)``;
* bounds and bounding spheres hold every point of the surface, and the boxes are tight;
* analytic hits (the equators, the hole, the axis, from inside the tube);
* ``intersect_all`` gives the very same distances as ``intersect_pairs``;
* float32 worlds: finite, and within float32 rounding of float64;
* the hit surface: points on the torus, unit outward normals (the gradient's direction);
* renders against the reference tracer (``tests/shapes/torus/reference.py``): transformed
  non-uniformly, mirrored, behind and made of glass, at depth 3; a spindle torus; the
  inner side of a torus shadowed by the torus itself; many tori in the BVH render the
  same as brute force.

The numerical hard cases (grazing rays, the axis, far and thin tori, spawned rays,
scale invariance) are in ``tests/shapes/torus/test_robustness.py``.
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
from raytracer.shapes import registry, torus_kernel
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.torus import Tori, Torus, TorusSet
from raytracer.world.model import flatten
from tests import reference_tracer

MATERIAL = "(Material m (color .8 .4 .2) (ma .2) (ml .7) (ms .3) (msp 20))"


def world_of(torus: str, *instances: str, dtype=np.float64):
    """A world of tori: the ``(Torus t ...)`` command and the instances' transforms."""
    rows = " ".join(f"(I i{k} t {x})" for k, x in enumerate(instances or ("",)))
    text = f"{MATERIAL} {torus} (Camera c) (G g (I c1 c) {rows}) (Render g)"
    return flatten(parse_scene(text)).astype(dtype)


def tori_of(world) -> Tori:
    (tori,) = world.of_kind("torus").shapes(0)
    return tori


def surface_points(major: float, minor: float, n: int, rng) -> np.ndarray:
    """``(3, n)`` points on the torus of radii ``major``, ``minor`` (object space)."""
    theta, phi = rng.uniform(0, 2 * np.pi, (2, n))
    ring = major + minor * np.cos(phi)
    return np.stack([ring * np.cos(theta), minor * np.sin(phi), ring * np.sin(theta)])


def torus_distance(p: np.ndarray, major: float, minor: float) -> np.ndarray:
    """Distance of ``(3, N)`` points from the torus surface (both sheets of a spindle)."""
    rho = np.hypot(p[0], p[2])
    near = np.abs(np.hypot(rho - major, p[1]) - minor)
    far = np.abs(np.hypot(rho + major, p[1]) - minor)
    return np.minimum(near, far)


# --------------------------------------------------------------------------------------
# The command


def test_the_kind_is_registered_as_the_torus_command():
    kind = registry.for_command("Torus")
    assert kind is not None and kind.name == "torus" and kind.definition is Torus


def test_defaults_are_major_one_minor_a_quarter():
    scene = parse_scene(f"{MATERIAL} (Torus t (material m)) (G g) (Render g)")
    t = scene.definitions["t"]
    assert (t.major, t.minor, t.material) == (1.0, 0.25, "m")


@pytest.mark.parametrize(
    ("radii", "message", "col"),
    [
        ("(minor 0)", "minor radius must be positive, got 0", 78),
        ("(minor -0.5)", "minor radius must be positive, got -0.5", 78),
        ("(major -1)", "major radius must be positive, got -1", 78),
        ("(major 0)", "counted twice: use a Sphere", 78),
    ],
)
def test_bad_radii_are_located_errors(radii, message, col):
    text = f"{MATERIAL}\n(Torus t {radii} (material m)) (G g) (Render g)"
    with pytest.raises(SceneError, match=message) as error:
        parse_scene(text)
    where = error.value.where
    assert where.line == 2 and where.col == text.split("\n")[1].index(radii) + 8


def test_a_torus_needs_a_material_and_names_it():
    with pytest.raises(SceneError, match="torus 't' has no"):
        parse_scene(f"{MATERIAL} (Torus t (major 2)) (G g) (Render g)")
    with pytest.raises(SceneError, match="'t' is a torus, not a material"):
        parse_scene(f"{MATERIAL} (Torus t (material m)) (Sphere s (material t)) (G g) (Render g)")


def test_a_spindle_torus_is_accepted():
    scene = parse_scene(f"{MATERIAL} (Torus t (major .2) (minor 1) (material m)) (G g) (Render g)")
    assert scene.definitions["t"].major == 0.2


def test_a_tube_too_thin_to_resolve_warns_where_it_is_given():
    text = f"{MATERIAL}\n(Torus t (major 1) (minor 1e-6) (material m)) (G g) (Render g)"
    with pytest.warns(UserWarning, match=r"<string>:2:\d+: a torus's tube thinner than 1e-05"):
        parse_scene(text)
    parse_scene(text.replace("1e-6", "1e-5"))  # the thinnest one resolved: no warning


def test_unknown_sub_commands_warn():
    with pytest.warns(UserWarning, match="unknown sub-command 'radius' in Torus"):
        parse_scene(f"{MATERIAL} (Torus t (radius 2) (material m)) (G g) (Render g)")


# --------------------------------------------------------------------------------------
# The flattener, bounds and spheres


def test_flattened_tori_have_outer_radius_one_under_their_map():
    world = world_of("(Torus t (major 3) (minor 1) (material m))", "(T 1 2 3)", "(S 2 1 1)")
    tori = world.of_kind("torus")
    assert isinstance(tori, ShapeSet) and isinstance(tori.shapes(0)[0], Shape)
    assert tori.count == 2 and world.primitive_counts() == {"torus": 2}
    np.testing.assert_allclose(tori.major, 0.75)
    np.testing.assert_allclose(tori.minor, 0.25)
    np.testing.assert_allclose(
        tori.world_from_object[0], [[4, 0, 0, 1], [0, 4, 0, 2], [0, 0, 4, 3]]
    )
    np.testing.assert_allclose(tori.world_from_object[1][0], [8, 0, 0, 0])
    # The extent and the thinnest tube: 1 x S(2, 1, 1) has its tube 1 thick at least.
    assert tori.extent() == pytest.approx(8.0, rel=1e-12)
    assert tori.smallest_feature() == pytest.approx(1.0)
    assert tori.astype(np.float32).major.dtype == np.float32


def random_instance(rng) -> str:
    """A transform with a non-uniform scale, maybe mirrored, rotated and moved."""
    s = rng.uniform(0.3, 3, 3) * rng.choice([-1, 1], 3)
    axis = rng.normal(size=3)
    t = rng.uniform(-5, 5, 3)
    return (
        f"(S {s[0]} {s[1]} {s[2]}) (R {rng.uniform(0, 360)} {axis[0]} {axis[1]} {axis[2]})"
        f" (T {t[0]} {t[1]} {t[2]})"
    )


@pytest.mark.parametrize("radii", ["(major 1) (minor .25)", "(major .2) (minor 1)", "(minor 1)"])
def test_bounds_and_spheres_hold_the_surface_and_boxes_are_tight(radii):
    rng = np.random.default_rng(1)
    world = world_of(f"(Torus t {radii} (material m))", *(random_instance(rng) for _ in range(8)))
    tori = world.of_kind("torus")
    lo, hi = tori.bounds()
    centre, radius = tori_of(world).bounding_spheres()
    for i in range(tori.count):
        p_obj = surface_points(tori.major[i], tori.minor[i], 20000, rng)
        p = tori.world_from_object[i, :, :3] @ p_obj + tori.world_from_object[i, :, 3:]
        assert np.all(p >= lo[i][:, None]) and np.all(p <= hi[i][:, None])
        assert np.all(np.linalg.norm(p - centre[:, i : i + 1], axis=0) <= radius[i])
        # Tight: the sampled surface reaches within 1% of every face of the box.
        size = hi[i] - lo[i]
        assert np.all(p.min(axis=1) - lo[i] < 0.01 * size)
        assert np.all(hi[i] - p.max(axis=1) < 0.01 * size)
    np.testing.assert_array_equal(tori_of(world).bounds()[0], lo)


# --------------------------------------------------------------------------------------
# Analytic hits, in a torus's own frame (major 0.8, minor 0.2: outer radius 1)


def kernel(o, d, major=0.8, minor=0.2, t_min=0.0, t_max=np.inf):
    o = np.asarray(o, float).reshape(3, -1)
    d = np.asarray(d, float).reshape(3, -1)
    n = max(o.shape[1], d.shape[1])
    maps = np.broadcast_to(np.eye(3, 4), (n, 3, 4))
    radii = np.full(n, major), np.full(n, minor)
    return torus_kernel.intersect(maps, *radii, o, d, t_min, t_max)


def test_analytic_hits():
    t = kernel(
        [[5, 0, 0.8, 0.8, 0, 0.9, 0], [0, 0, 5, 0.19, 3, 0, 0], [0, 0, 0, 0, 0, 0, 0]],
        [[-1, 1, 0, 0, 0, 1, 0], [0, 0, -1, -1, -1, 0, 1], [0, 0, 0, 0, 0, 0, 0]],
    )
    expected = [
        4.0,  # the outer equator from outside, down the x axis
        0.6,  # from the centre: the inner equator at x = 0.6
        4.8,  # down onto the top of the tube at y = 0.2
        0.39,  # from inside the tube (y = 0.19) down through it: its bottom at y = -0.2
        np.inf,  # down the axis, through the hole
        0.1,  # from inside the tube at x = 0.9: its outer wall at x = 1
        np.inf,  # from the centre up the axis
    ]
    np.testing.assert_allclose(t, expected, rtol=1e-14)


def test_nearest_root_in_the_open_range():
    # Down the x axis from x = 5: the roots are 4, 4.4, 5.6, 6 (x = 1, 0.6, -0.6, -1).
    o, d = [5, 0, 0], [-1, 0, 0]
    assert kernel(o, d, t_min=4.0).tolist() == pytest.approx([4.4])
    assert kernel(o, d, t_min=4.5, t_max=5.7).tolist() == pytest.approx([5.6])
    assert kernel(o, d, t_min=4.5, t_max=5.5).tolist() == [np.inf]
    # Directions need not be unit: t is in the ray's own units.
    assert kernel(o, [-2, 0, 0]).tolist() == pytest.approx([2.0])


def test_spindle_torus_has_the_lemon_inside():
    # R = 0.3, r = 0.7 (outer radius 1): down the x axis the apple's wall is at x = 1,
    # the lemon's at x = 0.4 (distance r from the far core point x = -0.3).
    assert kernel([5, 0, 0], [-1, 0, 0], 0.3, 0.7).tolist() == pytest.approx([4.0])
    assert kernel([5, 0, 0], [-1, 0, 0], 0.3, 0.7, t_min=4.1).tolist() == pytest.approx([4.6])
    # Up the axis from below: the apple and the lemon meet at the apex
    # y = -sqrt(r^2 - R^2), a double root (either a hit there or a miss, SPEC.md);
    # just off the axis the apple is met first, the lemon right after.
    apex = np.sqrt(0.7**2 - 0.3**2)
    t = kernel([0, -5, 0], [0, 1, 0], 0.3, 0.7)[0]
    assert t == np.inf or t == pytest.approx(5 - apex, abs=1e-6)
    # At x = 1e-3 the apple is r from the near core point (x = 0.3), the lemon r from
    # the far one (x = -0.3).
    near = kernel([1e-3, -5, 0], [0, 1, 0], 0.3, 0.7)[0]
    assert near == pytest.approx(5 - np.sqrt(0.7**2 - (0.3 - 1e-3) ** 2), rel=1e-12)
    lemon = kernel([1e-3, -5, 0], [0, 1, 0], 0.3, 0.7, t_min=near + 1e-6)[0]
    assert lemon == pytest.approx(5 - np.sqrt(0.7**2 - (0.3 + 1e-3) ** 2), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_intersect_all_equals_intersect_pairs(seed):
    rng = np.random.default_rng(seed)
    radii = "(major 1) (minor .4)" if seed % 2 else "(major .3) (minor 1)"
    world = world_of(f"(Torus t {radii} (material m))", *(random_instance(rng) for _ in range(6)))
    tori = tori_of(world)
    n = 300
    o = rng.uniform(-8, 8, (3, n))
    target = rng.uniform(-5, 5, (3, n))
    d = (target - o) / np.linalg.norm(target - o, axis=0)
    t_min, t_max = rng.uniform(0, 1, n), np.where(rng.random(n) < 0.5, np.inf, 12.0)
    every = tori.intersect_all(o, d, t_min, t_max)
    prims = np.repeat(np.arange(6), n)
    rays = np.tile(np.arange(n), 6)
    pairs = tori.intersect_pairs(prims, o[:, rays], d[:, rays], t_min[rays], t_max[rays])
    np.testing.assert_array_equal(every.ravel(), pairs)
    assert np.isfinite(every).any()
    # A shared origin gives the same as that origin repeated.
    shared = tori.intersect_all(o[:, :1], d, t_min, t_max)
    repeated = tori.intersect_all(np.repeat(o[:, :1], n, axis=1), d, t_min, t_max)
    np.testing.assert_array_equal(shared, repeated)


def test_float32_world_is_finite_and_close_to_float64():
    rng = np.random.default_rng(5)
    instances = [random_instance(rng) for _ in range(5)]
    torus = "(Torus t (major 1) (minor .3) (material m))"
    t64, t32 = (tori_of(world_of(torus, *instances, dtype=dt)) for dt in (np.float64, np.float32))
    n = 2000
    o = rng.uniform(-8, 8, (3, n))
    d = rng.uniform(-5, 5, (3, n)) - o
    d /= np.linalg.norm(d, axis=0)
    a = t64.intersect_all(o, d, np.zeros(n), np.full(n, np.inf))
    b = t32.intersect_all(
        o.astype(np.float32), d.astype(np.float32), np.zeros(n, np.float32), np.inf
    )
    assert b.dtype == np.float32 and not np.isnan(b).any()
    both = np.isfinite(a) & np.isfinite(b)
    assert (np.isfinite(a) == np.isfinite(b)).mean() > 0.99  # silhouettes may differ
    np.testing.assert_allclose(b[both], a[both], rtol=1e-4, atol=1e-4)
    hit = np.flatnonzero(np.isfinite(b).any(axis=0))
    prim = np.argmin(b[:, hit], axis=0)
    s = t32.surface(prim, o[:, hit].astype(np.float32), d[:, hit].astype(np.float32), b[prim, hit])
    assert s.point.dtype == s.normal.dtype == s.band.dtype == np.float32
    assert np.isfinite(s.point).all() and np.isfinite(s.normal).all() and (s.band > 0).all()


@pytest.mark.parametrize("radii", [(0.8, 0.2), (0.3, 0.7), (0.999, 0.001)])
def test_surface_points_lie_on_the_torus_with_outward_unit_normals(radii):
    major, minor = radii
    rng = np.random.default_rng(2)
    n = 3000
    o = rng.normal(size=(3, n))
    o *= 3 / np.linalg.norm(o, axis=0)
    target = surface_points(major, minor, n, rng)
    d = (target - o) / np.linalg.norm(target - o, axis=0)
    t = kernel(o, d, major, minor)
    hit = np.isfinite(t)
    assert hit.mean() > 0.9
    maps = np.broadcast_to(np.eye(3, 4), (n, 3, 4))[hit]
    s = torus_kernel.surface(
        maps,
        maps,
        np.full(hit.sum(), major),
        np.full(hit.sum(), minor),
        o[:, hit],
        d[:, hit],
        t[hit],
    )
    assert torus_distance(s.point, major, minor).max() < 1e-15
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=0), 1.0, rtol=1e-14)
    # The gradient of (|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + z^2), where it is not tiny
    # (the spindle's apexes), points the same way.
    p = s.point
    grad = 4 * (np.sum(p * p, axis=0) + major**2 - minor**2) * p
    grad[[0, 2]] -= 8 * major**2 * p[[0, 2]]
    length = np.linalg.norm(grad, axis=0)
    ok = length > 1e-3 * length.max()
    cos = np.sum(grad * s.normal, axis=0)[ok] / length[ok]
    assert cos.min() > 1 - 1e-9
    assert (s.band > 0).all() and s.band.max() < 1e-12


# --------------------------------------------------------------------------------------
# Renders against the reference tracer

SCENE = """
(Material gold (color .9 .7 .3) (ma .2) (ml .6) (ms .5) (msp 40) (mr .4))
(Material blue (color .3 .4 .9) (ma .2) (ml .7) (ms .3) (msp 20) (mr .2))
(Material glass (color .9 .9 .9) (ma .05) (ml .1) (ms .4) (msp 60) (mr .1) (mt .8) (mtn 1.5))
(Material floor (color .8 .8 .7) (ma .2) (ml .7) (ms .1) (msp 5) (mr .3))
(Torus ring (major 1) (minor .3) (material gold))
(Torus thin (major 1.2) (minor .12) (material blue))
(Torus lens (major .6) (minor .25) (material glass))
(Sphere ball (material glass))
(Sphere ground (material floor))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .4 .4 .4))
(Camera c (l -.45) (r .45) (b -.45) (t .45) (n 1))
(G g (I c1 c (T 0 1.2 6) (R -12 1 0 0))
     (I a1 amb) (I p1 lamp (T 2 5 3)) (I s1 sun (R -60 1 0 0) (R 25 0 1 0))
     (I r1 ring (S 1.3 .7 1) (R 35 1 0 0) (R 20 0 0 1) (T -.9 .3 0))
     (I r2 thin (S -1 1 1) (R 70 1 0 0) (R -30 0 1 0) (T 1.2 .4 -1))
     (I r3 lens (R 80 1 0 0) (T .3 .1 2.2))
     (I b1 ball (S .5 .5 .5) (T 1.5 -.3 1.6))
     (I f1 ground (S 20 .1 20) (T 0 -1.2 0)))
(Render g)
"""


def assert_matches_reference(text: str, size=(40, 40), depth=3, share=0.99):
    scene = parse_scene(text)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    assert np.all(np.isfinite(image))
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    assert close.mean() >= share, f"{(~close).sum()} of {close.size} pixels differ"
    return scene, image


@pytest.mark.parametrize("depth", [0, 3])
def test_tori_render_as_the_reference_tracer_says(depth):
    scene, _ = assert_matches_reference(SCENE, depth=depth)
    # The tori are really there: a ray at a point of the gold ring's core circle hits it.
    world = flatten(scene)
    tori = world.of_kind("torus")
    core = tori.world_from_object[0] @ [tori.major[0], 0.0, 0.0, 1.0]
    eye = world.camera.eye
    hit = raytracer.cast_rays(world, eye, core - eye)
    assert hit.material == world.materials.names.index("gold")


def test_a_glass_spindle_torus_renders_as_the_reference_tracer_says():
    text = SCENE.replace("(Torus lens (major .6) (minor .25)", "(Torus lens (major .2) (minor .5)")
    assert_matches_reference(text.replace("(R 80 1 0 0) (T .3 .1 2.2)", "(R 60 1 0 0) (T 0 .1 2)"))


SELF_SHADOW = """
(Material m (color .8 .8 .8) (ma .1) (ml .9) (ms 0) (msp 1))
(Torus t (major 1) (minor .35) (material m))
(Light amb (type 0) (color 1 1 1))
(Light lamp (type 2) (color 1 1 1) (falloff 0))
(Camera c (l -.6) (r .6) (b -.6) (t .6) (n 1))
(G g (I c1 c (R -60 1 0 0) (T 0 3 1.7)) (I a1 amb) (I p1 lamp (T 3 .9 0)) (I t1 t))
(Render g)
"""


def test_the_inner_side_is_shadowed_by_the_torus_itself():
    """Lit from low on one side, the far inner wall is partly behind the near tube."""
    scene, image = assert_matches_reference(SELF_SHADOW, size=(48, 48), depth=0)
    world = flatten(scene)
    aggregate = Aggregate(world)
    # Points on the far inner wall (x < 0, facing +x) that face the light at (3, .9, 0).
    phi = np.linspace(-1.2, 1.2, 41)
    theta = np.pi + np.linspace(-0.3, 0.3, 11)[:, None]
    ring = 1 - 0.35 * np.cos(phi)
    p = np.stack([ring * np.cos(theta), 0.35 * np.sin(phi) + 0 * theta, ring * np.sin(theta)])
    p = p.reshape(3, -1)
    eye = world.camera.eye[:, None]
    at = raytracer.cast_rays(aggregate, eye, p - eye)
    seen = at.prim == 0
    light = np.array([[3.0], [0.9], [0.0]])
    to_light = (light - at.point) / np.linalg.norm(light - at.point, axis=0)
    lit_side = seen & (np.sum(at.normal * to_light, axis=0) > 0.05)
    origin = at.spawn(to_light, same_side=True)
    reach = np.linalg.norm(light - origin, axis=0)
    blocked = aggregate.intersect_closest(Rays(origin, to_light, 0.0, reach)).prim == 0
    # Some of those points are in the torus's own shadow, and some are not.
    assert 0 < (blocked & lit_side).sum() < lit_side.sum()
    # The image agrees: shadowed pixels of the torus show ambient light only (0.08).
    assert np.isclose(image[..., 0], 0.08).sum() > 10


def test_many_tori_go_into_the_bvh_and_render_the_same():
    rows = " ".join(
        f"(I t{i} ring (S .35 .35 .35) (R {17 * i} 1 0 0) (T {i % 5 - 2} {i // 5 - 2} {-(i % 3)}))"
        for i in range(25)
    )
    text = SCENE.replace("(I r1 ring", f"{rows} (I r1 ring")
    scene = parse_scene(text)
    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "27 tori should get a BVH"
    fast = raytracer.render(scene, size=(24, 24), spp=1, depth=2)
    brute = raytracer.render(scene, size=(24, 24), spp=1, depth=2, accelerate=False)
    np.testing.assert_array_equal(fast, brute)


def test_tori_select_keeps_ids_and_maps():
    rng = np.random.default_rng(3)
    world = world_of("(Torus t (material m))", *(random_instance(rng) for _ in range(5)))
    tori = tori_of(world)
    some = tori.select(np.array([1, 3]))
    assert some.ids.tolist() == [1, 3]
    np.testing.assert_array_equal(some.bounds()[0], tori.bounds()[0][[1, 3]])
    o, d = np.zeros((3, 1)), np.array([[0.3], [0.2], [-1.0]])
    np.testing.assert_array_equal(
        some.intersect_all(o, d, np.zeros(1), np.full(1, np.inf)),
        tori.intersect_all(o, d, np.zeros(1), np.full(1, np.inf))[[1, 3]],
    )


def test_empty_torus_set():
    tori = TorusSet(
        *(np.zeros((0, 3, 4)),) * 2, np.zeros(0, np.intp), major=np.zeros(0), minor=np.zeros(0)
    )
    assert tori.count == 0 and tori.extent() == 0.0

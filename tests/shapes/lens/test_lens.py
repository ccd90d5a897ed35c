"""Tests of :mod:`raytracer.shapes.lens` and its kernel :mod:`raytracer.shapes.lens_kernel`.

* the reader: defaults (r = 1, w = 0.5), located errors for a radius that is not
  positive and a width outside (0, 2r];
* the geometry: hits along the axis and at the rim, the lens of width 2r is the ball,
  the student's thin lens (r = 10, w = 0.2) has its rim where the contract puts it;
* bounds hold every point of both faces, and touch them;
* ``intersect_all`` and ``intersect_pairs`` give identical distances; float32 is finite
  and close to float64;
* renders agree with the reference tracer (``tests/shapes/lens/reference.py``), lenses
  transformed non-uniformly, mirrored and made of glass, at depth 3; twenty-five of
  them in the BVH render exactly as brute force does;
* the student's scene reads and renders (when the course files are there).

The numerical properties (error bounds, spawned rays, the rim, scale) are in
``tests/shapes/lens/test_robustness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.core.errors import SceneError
from raytracer.scene import load_scene, parse_scene, transforms
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.lens import Lens, Lenses, LensSet, lens_bounds
from raytracer.world.model import flatten
from tests import reference_tracer

MATERIAL = "(Material m (color 1 1 1) (ml 1))"


def read(text: str) -> Lens:
    scene = parse_scene(f"{MATERIAL} {text} (G g) (Render g)")
    return next(d for d in scene.definitions.values() if isinstance(d, Lens))


def lenses(world_from_object, k, dtype=np.float64) -> Lenses:
    """A :class:`Lenses` of ``(P, 3, 4)`` maps of the radius-1 lens, inverted as flatten does."""
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    full = np.concatenate([w, np.tile([0.0, 0.0, 0.0, 1.0], (len(w), 1, 1))], axis=1)
    inverse = np.linalg.inv(full)[:, :3]
    lens_set = LensSet(w, inverse, np.zeros(len(w), np.intp), k=np.asarray(k, float))
    (shape,) = lens_set.astype(dtype).shapes(0)
    return shape


def affine(rng, n, scale=3.0, mirror=True):
    """``n`` random ``(3, 4)`` maps: rotation times non-uniform scale (some mirrored), moved."""
    maps = []
    for _ in range(n):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        s = np.diag(rng.uniform(0.3, scale, 3) * (rng.choice([-1, 1], 3) if mirror else 1))
        maps.append(np.concatenate([q @ s, rng.uniform(-2, 2, (3, 1))], axis=1))
    return np.array(maps)


def face_points(k: float, n: int) -> np.ndarray:
    """``(3, 2 n^2)`` points on a grid over the radius-1 lens's two faces, rim included."""
    rim = np.sqrt((1 - k) * (1 + k))
    # On the ball at -k (the z >= 0 face), the polar angle from +z up to the rim's.
    theta, phi = np.meshgrid(np.linspace(0, np.arctan2(rim, k), n), np.linspace(0, 2 * np.pi, n))
    theta, phi = theta.ravel(), phi.ravel()
    p = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta) - k])
    return np.concatenate([p, p * [[1], [1], [-1]]], axis=1)  # and the z < 0 face


# --------------------------------------------------------------------------------------
# The reader


def test_the_defaults_are_radius_1_and_width_half():
    lens = read("(Lens l (material m))")
    assert (lens.radius, lens.width, lens.material) == (1.0, 0.5, "m")
    assert read("(Lens l (radius 10) (width 0.2) (material m))").width == 0.2
    assert read("(Lens l (radius 2) (width 4) (material m))").width == 4.0  # w = 2r: a ball


@pytest.mark.parametrize(
    ("subs", "message", "at"),
    [
        ("(radius 0)", "radius must be positive", "(radius 0"),
        ("(radius -2)", "radius must be positive", "(radius -2"),
        ("(width 0)", r"width must be in \(0, 2 radius\] = \(0, 2\], got 0", "(width 0"),
        ("(width -1)", "width must be in", "(width -1"),
        ("(radius 1) (width 2.5)", r"got 2.5$", "(width 2.5"),
        ("(radius 0.2)", r"got 0.5 \(the default\)", "(radius 0.2"),
    ],
)
def test_bad_radius_or_width_is_a_located_error(subs, message, at):
    text = f"{MATERIAL} (Lens l {subs} (material m)) (G g) (Render g)"
    with pytest.raises(SceneError, match=message) as error:
        parse_scene(text)
    # Located at the offending value: the last word of ``at``.
    value = text.index(at) + len(at) - len(at.split()[-1]) + 1
    assert (error.value.where.line, error.value.where.col) == (1, value)


def test_a_lens_needs_a_material():
    with pytest.raises(SceneError, match="lens 'l' has no"):
        parse_scene("(Lens l (radius 1)) (G g) (Render g)")


def test_lenses_flatten_into_a_shape_set_with_their_maps():
    scene = parse_scene(
        f"{MATERIAL} (Lens l (radius 2) (width 1) (material m)) (Camera c)"
        " (G g (I c1 c) (I a l (T 1 2 3)) (I b l (S 1 2 3))) (Render g)"
    )
    world = flatten(scene)
    assert world.primitive_counts() == {"lens": 2}
    lens_set = world.of_kind("lens")
    assert isinstance(lens_set, ShapeSet) and isinstance(lens_set.shapes(0)[0], Shape)
    np.testing.assert_array_equal(lens_set.k, [0.75, 0.75])  # 1 - w / (2r)
    np.testing.assert_allclose(lens_set.world_from_object[0], np.c_[2 * np.eye(3), [1, 2, 3]])
    assert lens_set.smallest_feature() == pytest.approx(1.0)  # the width, at scale 1
    assert lens_set.astype(np.float32).k.dtype == np.float32


# --------------------------------------------------------------------------------------
# Geometry


def cast(shape, origin, direction, t_min=0.0):
    o = np.asarray(origin, float).reshape(3, 1)
    d = np.asarray(direction, float).reshape(3, -1)
    d = d / np.linalg.norm(d, axis=0)
    return shape.intersect_all(o, d, np.full(d.shape[1], t_min), np.full(d.shape[1], np.inf))[0]


def test_rays_along_the_axis_meet_the_faces_at_half_the_width():
    # The student's lens: r = 10, w = 0.2, so k = 0.99 and the faces are at z = +-0.1.
    shape = lenses(np.c_[10 * np.eye(3), np.zeros(3)], [0.99])
    assert cast(shape, (0, 0, 5), (0, 0, -1))[0] == pytest.approx(4.9, rel=1e-15)
    assert cast(shape, (0, 0, -5), (0, 0, 1))[0] == pytest.approx(4.9, rel=1e-15)
    # From inside, the exit: the far face.
    assert cast(shape, (0, 0, 0), (0, 0, -1))[0] == pytest.approx(0.1, rel=1e-14)
    surface = shape.surface(
        np.array([0]),
        np.array([[0.0], [0.0], [5.0]]),
        np.array([[0.0], [0.0], [-1.0]]),
        np.array([4.9]),
    )
    np.testing.assert_allclose(surface.point.ravel(), [0, 0, 0.1], atol=1e-15)
    np.testing.assert_array_equal(surface.normal.ravel(), [0, 0, 1])


def test_the_rim_is_where_the_contract_puts_it():
    r, w = 10.0, 0.2
    rim = np.sqrt(w * (r - w / 4))  # the circle where the faces meet
    shape = lenses(np.c_[r * np.eye(3), np.zeros(3)], [1 - w / (2 * r)])
    inside, outside = rim * (1 - 1e-9), rim * (1 + 1e-9)
    assert np.isfinite(cast(shape, (inside, 0, 5), (0, 0, -1))[0])
    assert np.isinf(cast(shape, (outside, 0, 5), (0, 0, -1))[0])
    # Along the rim's plane, from outside: entry at the rim itself.
    t = cast(shape, (5, 0, 0), (-1, 0, 0))[0]
    assert t == pytest.approx(5 - rim, rel=1e-14)
    _, hi = shape.bounds()
    np.testing.assert_allclose(hi[0], [rim, rim, w / 2], rtol=1e-13)


def test_a_lens_of_width_2r_is_the_ball():
    rng = np.random.default_rng(1)
    shape = lenses(np.c_[np.eye(3), np.zeros(3)], [0.0])
    o = rng.uniform(-3, 3, (3, 200))
    d = rng.normal(size=(3, 200))
    d /= np.linalg.norm(d, axis=0)
    t = shape.intersect_pairs(np.zeros(200, int), o, d, np.zeros(200), np.full(200, np.inf))
    b = np.einsum("ij,ij->j", o, d)
    disc = b * b - (np.einsum("ij,ij->j", o, o) - 1)
    roots = np.stack([-b - np.sqrt(np.maximum(disc, 0)), -b + np.sqrt(np.maximum(disc, 0))])
    expected = np.where(roots[0] > 0, roots[0], np.where(roots[1] > 0, roots[1], np.inf))
    expected[disc < 0] = np.inf
    np.testing.assert_allclose(t, expected, rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.999))
def test_bounds_hold_every_point_of_the_lens_and_touch_it(seed, k):
    rng = np.random.default_rng(seed)
    maps = affine(rng, 4)
    shape = lenses(maps, [k] * 4)
    lo, hi = shape.bounds()
    p = face_points(k, 120)
    for i, m in enumerate(maps):
        world = m[:, :3] @ p + m[:, 3:]
        assert np.all(world >= lo[i][:, None]) and np.all(world <= hi[i][:, None])
        # Tight: the farthest grid point is within 0.1% of the box's half size.
        half = (hi[i] - lo[i]) / 2
        reach = np.abs(world - m[:, 3:]).max(axis=1)
        assert np.all(reach >= 0.999 * half)
    centres, radii = shape.bounding_spheres()
    assert np.all(radii > 0) and centres.shape == (3, 4)


def test_all_and_pairs_give_identical_distances():
    rng = np.random.default_rng(7)
    shape = lenses(affine(rng, 6), rng.uniform(0, 0.99, 6))
    o = rng.uniform(-6, 6, (3, 300))
    d = rng.uniform(-1, 1, (3, 1)) * 2 - o  # towards the middle
    d /= np.linalg.norm(d, axis=0)
    t_min, t_max = np.zeros(300), np.full(300, np.inf)
    every = shape.intersect_all(o, d, t_min, t_max)
    assert np.isfinite(every).mean() > 0.1
    prims = np.repeat(np.arange(6), 300)
    rays = np.tile(np.arange(300), 6)
    pairs = shape.intersect_pairs(prims, o[:, rays], d[:, rays], t_min[rays], t_max[rays])
    np.testing.assert_array_equal(every.ravel(), pairs)
    # A shared origin, too.
    shared = shape.intersect_all(o[:, :1], d, t_min, t_max)
    pairs = shape.intersect_pairs(prims, o[:, :1], d[:, rays], t_min[rays], t_max[rays])
    np.testing.assert_array_equal(shared.ravel(), pairs)
    # select keeps the primitives' own answers.
    picked = shape.select(np.array([4, 1]))
    np.testing.assert_array_equal(picked.intersect_all(o, d, t_min, t_max), every[[4, 1]])


def test_float32_is_finite_and_close_to_float64():
    rng = np.random.default_rng(3)
    maps, k = affine(rng, 5), rng.uniform(0, 0.99, 5)
    o = rng.uniform(-6, 6, (3, 400))
    d = rng.uniform(-1, 1, (3, 400)) - o
    d /= np.linalg.norm(d, axis=0)
    t64 = lenses(maps, k).intersect_all(o, d, np.zeros(400), np.full(400, np.inf))
    shape32 = lenses(maps, k, np.float32)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    t32 = shape32.intersect_all(
        o32, d32, np.zeros(400, np.float32), np.full(400, np.inf, np.float32)
    )
    assert t32.dtype == np.float32
    both = np.isfinite(t64) & np.isfinite(t32)
    assert (np.isfinite(t64) == np.isfinite(t32)).mean() > 0.99  # silhouettes may differ
    np.testing.assert_allclose(t32[both], t64[both], rtol=1e-3, atol=1e-4)
    hit = np.flatnonzero(np.isfinite(t32[0]))
    s = shape32.surface(np.zeros(hit.size, int), o32[:, hit], d32[:, hit], t32[0, hit])
    assert s.point.dtype == np.float32 and np.isfinite(s.point).all() and np.all(s.band > 0)


# --------------------------------------------------------------------------------------
# Renders

SCENE = """
(Material floor (color .8 .7 .5) (ma .2) (ml .7) (ms .3) (msp 20) (mr 0))
(Material ball (color .3 .5 .9) (ma .2) (ml .6) (ms .4) (msp 40) (mr .2))
(Material glass (color .9 .95 1) (ma 0) (ml .1) (ms .3) (msp 60) (mr .1) (mt .8) (mtn 1.5))
(Material red (color .9 .2 .2) (ma .2) (ml .6) (ms .5) (msp 30) (mr .2))
(Lens magnifier (radius 1.5) (width 0.8) (material glass))
(Lens thin (radius 3) (width 0.4) (material red))
(Lens bead (radius 0.6) (width 1.2) (material ball))
(Sphere wall (radius 30) (material floor))
(Sphere s (material ball))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .4 .4 .4))
(Camera c (l -.4) (r .4) (b -.4) (t .4) (n 1))
(G g (I c1 c (T 0 0.5 6) (R -5 1 0 0))
     (I a1 amb) (I p1 lamp (T 2 4 3)) (I s1 sun (R -60 1 0 0) (R 20 0 1 0))
     (I w1 wall (T 0 -31 0))
     (I l1 magnifier (S .7 .5 .6) (R 20 0 1 0) (T .2 .3 1.5))
     (I l2 thin (S 1 .6 -1) (R 40 1 0 0) (R 30 0 1 0) (T -1.4 .3 -1.5))
     (I l3 bead (T 1.6 -.4 -.5))
     (I b1 s (S .6 .6 .6) (T .2 .2 -1)))
(Render g)
"""


@pytest.mark.parametrize("depth", [0, 3])
def test_lenses_render_as_the_reference_tracer_says(depth):
    scene = parse_scene(SCENE)
    size = (30, 30)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    assert np.all(np.isfinite(image))
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    # A few samples within a pixel of a silhouette or of the rim may rightly differ.
    assert close.mean() >= 0.99, f"{(~close).sum()} pixels differ"
    world = flatten(scene)
    assert world.primitive_counts() == {"sphere": 2, "lens": 3}


def test_many_lenses_go_into_the_bvh_and_render_the_same():
    rows = " ".join(
        f"(I t{i} thin (S .3 .3 .3) (R {17 * i} 1 1 0) (T {i % 5 - 2} {i // 5 - 2} {-(i % 3)}))"
        for i in range(25)
    )
    text = SCENE.replace("(I b1 s (S .6 .6 .6) (T .2 .2 -1))", rows)
    scene = parse_scene(text)
    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "28 lenses should get a BVH"
    fast = raytracer.render(scene, size=(24, 24), spp=1, depth=2)
    brute = raytracer.render(scene, size=(24, 24), spp=1, depth=2, accelerate=False)
    assert np.array_equal(fast, brute)


def test_lens_bounds_are_conservative_for_the_bvh():
    # lens_bounds on (P, 3, 4) maps equals the shape's own.
    rng = np.random.default_rng(5)
    maps, k = affine(rng, 3), np.array([0.0, 0.5, 0.99])
    lo, hi = lens_bounds(maps, k)
    lo2, hi2 = lenses(maps, k).bounds()
    np.testing.assert_array_equal(lo, lo2)
    np.testing.assert_array_equal(hi, hi2)
    # A scale-only map: the box is the scaled unit lens's.
    lo, hi = lens_bounds(np.c_[np.diag([2.0, 3.0, 4.0]), np.zeros(3)][None], np.array([0.5]))
    rim = np.sqrt(0.75)
    np.testing.assert_allclose(hi[0], [2 * rim, 3 * rim, 4 * 0.5], rtol=1e-14)
    assert transforms.scale(1, 1, 1).shape == (4, 4)


def test_the_students_lens_scene_reads_and_renders(shared_dir):
    path = shared_dir / "cs148/students/Aakash1312+RayTracer/data/lens.scd"
    if not path.is_file():
        pytest.skip("the student's lens scene is not available")
    with pytest.warns(UserWarning, match="undefined 'dir'"):
        scene = load_scene(path)
    world = flatten(scene)
    assert world.primitive_counts()["lens"] == 1
    image = raytracer.render(scene, size=(16, 16), spp=1, depth=3)
    assert np.isfinite(image).all()
    # The middle of the image looks through the lens: it is there.
    hit = raytracer.cast_rays(world, world.camera.eye, np.array([0.0, 0.0, -1.0]))
    assert world.first_ids()[world.shapes.index(world.of_kind("lens"))] == hit.prim

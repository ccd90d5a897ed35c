"""Area lights at their edges (issue 14, item 5; docs/contract.md section 8).

Small renders (24 x 24, 1 spp, depth 1) of scenes written here, under
``np.errstate(all="raise")`` with warnings as errors:

* a square cutting through a ball (sample points inside it, on it and outside), a square
  with a sample point exactly on a surface, a square cutting a radius-1e5 wall sphere:
  finite, non-negative, and the same image as brute force (no BVH, no culling, no light
  buffer); every
  shadow ray of an area light starts within the radius it gives the light buffers;
* a sample point on a surface does not shadow what is outside it (the image is that of
  the square moved 1e-12 off the surface), and a light turned by a tiny angle renders
  under ``all="raise"`` as a point light does;
* an area light flattened along an axis: ``(S 1 0 1)`` (its square's normal: no change),
  ``(S 1 1 0)`` (a segment of light) and ``(S 0 1 0)`` (a point);
* N = 1, or side 0 at any N, is exactly the point light at the centre; a square of side
  1e-9 is that point light to 1e-6; the image converges as N grows;
* with jitter, the image is a function of the seed alone: the same for any number of
  workers, any memory budget (tiles) and any block of (hit, sample) pairs.

The scene reader accepts the singular scalings above: only objects and cameras must have
invertible transforms (a light is only placed by its matrix), so they are tested as
written, not approximated by ``(S 1 1e-12 1)``.
"""

from __future__ import annotations

import importlib
import warnings
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from raytracer.accel import tree
from raytracer.accel.aggregate import Aggregate
from raytracer.accel.cull import Walls
from raytracer.accel.lightbuffer import GROW, LightBuffer
from raytracer.core.settings import RenderSettings
from raytracer.integrator import loop as integrator
from raytracer.jobs.render import render, render_full, tile_grid
from raytracer.lights import area as area_lights
from raytracer.scene import parse_scene
from raytracer.world.model import flatten

# The module (``raytracer.render`` is also the package's render function).
render_module = importlib.import_module("raytracer.jobs.render")

SIZE = (24, 24)
RENDERS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# A 53-degree view down -z from the origin onto a floor (a radius-50 sphere whose top is
# at y = -1 below the camera) with a red ball, a stone ball and a ring of 20 marbles on it
# (23 spheres: the default aggregate tests the floor densely and builds a BVH for the
# rest), lit by {lamp}.
SCENE = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .1 .1 .12))
(Material stone (color .8 .75 .6) (ma .3) (ml .6) (ms .1) (msp 5))
(Material red (color .9 .2 .15) (ma .2) (ml .7) (ms .3) (msp 20))
(Sphere ball (material red))
(Sphere rock (material stone))
{lights}
(G marbles {marbles})
(G g (I c cam) (I a amb) (I f rock (S 50 50 50) (T 0 -51 -5))
  (I b ball (S .6 .6 .6) (T -.2 -.4 -4)) (I r rock (S .3 .3 .3) (T .9 -.7 -4.6))
  (I m marbles) {lamp})
(Render g)"""
MARBLES = " ".join(
    f"(I m{k} rock (S .08 .08 .08) (T {1.4 * np.cos(a):.4f} -.92 {-4.3 + 1.4 * np.sin(a):.4f}))"
    for k, a in enumerate(np.linspace(0, 2 * np.pi, 20, endpoint=False))
)
BALL_CENTRE, BALL_RADIUS = np.array([-0.2, -0.4, -4.0]), 0.6
# The light, as an area light (type 3) or as a point light (type 2) of the same colour,
# falloff and deaddistance.
AREA = "(Light lamp (type 3) (color 2 1.8 1.6) (falloff {falloff}) (deaddistance {dead}) {side})"
POINT = "(Light lamp (type 2) (color 2 1.8 1.6) (falloff {falloff}) (deaddistance {dead}))"
# Above and in front of the balls, tilted towards the camera.
OVERHEAD = "(R 20 1 0 0) (T .3 1.2 -3.8)"


def num(x: float) -> str:
    """A number as scene text, exactly (the shortest repr round-trips)."""
    return repr(float(x))


def scene_text(place=OVERHEAD, *, side="(size 1.5)", point=False, falloff=1, dead=0.2):
    """The scene, its lamp placed by the transforms ``place``."""
    light = (POINT if point else AREA).format(falloff=falloff, dead=dead, side=side)
    return SCENE.format(lights=light, marbles=MARBLES, lamp=f"(I l lamp {place})")


def strict_render(text: str, full: bool = False, **options):
    """Render at SIZE, 1 spp, depth 1, every floating-point exception and warning raised;
    with ``full``, the :class:`~raytracer.jobs.render.RenderResult` (with its ray counts)."""
    options = {"size": SIZE, "spp": 1, "depth": 1, **options}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return (render_full if full else render)(parse_scene(text), **options)


def check_finite(image):
    assert image.shape == (SIZE[1], SIZE[0], 3)
    assert np.isfinite(image).all() and (image >= 0).all()


def brute_force_render(text: str, **options):
    """The render with every shadow ray tested against every primitive: ``accelerate=False``
    (no BVH, no wall culling) and no light buffers either (the dense parts of an
    ``accelerate=False`` aggregate use one for an area light's rays, dense.py)."""
    with mock.patch.object(tree, "cached_buffer", lambda *args: None):
        return strict_render(text, accelerate=False, **options)


def check_as_brute_force(text: str, lit: bool | None = None, **options):
    """Finite, non-negative and what brute force renders; with ``lit`` True, brighter than
    the ambient light alone somewhere, with ``lit`` False nowhere. Returns the image."""
    image = strict_render(text, **options)
    check_finite(image)
    np.testing.assert_array_equal(image, brute_force_render(text, **options))
    if lit is not None:
        dark = strict_render(text.replace("(color 2 1.8 1.6)", "(color 0 0 0)"), **options)
        assert (image > dark).any() == lit, "lit" if not lit else "the area light lights nothing"
    return image


def unit(v):
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------------------
# Sample points inside, on and beyond surfaces


@RENDERS
@given(
    depth=st.floats(0.0, 1.3),
    side=st.floats(-2.0, 0.5).map(lambda e: 10.0**e),
    # whole degrees: a turn by a tiny angle is test_a_slightly_turned_light_renders below
    tilt=st.tuples(st.integers(-90, 90), st.integers(-90, 90)),
    samples=st.sampled_from([4, 16, 64]),
    seed=st.integers(0, 2**32 - 1),
)
def test_a_square_cutting_a_ball_renders_as_brute_force(depth, side, tilt, samples, seed):
    """The square's centre at ``depth`` ball radii from the ball's centre (0: at the centre;
    1: on its surface; beyond 1: just outside), tilted at random, sides 0.01 to 3: sample
    points inside the ball, on it and outside."""
    rng = np.random.default_rng(seed)
    centre = BALL_CENTRE + depth * BALL_RADIUS * unit(rng.normal(size=3) + np.array([0, 1, 1]))
    place = f"(R {tilt[0]} 1 0 0) (R {tilt[1]} 0 0 1) (T {' '.join(map(num, centre))})"
    check_as_brute_force(scene_text(place, side=f"(size {num(side)})"), light_samples=samples)


@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize(
    "place",
    [OVERHEAD, f"(S 2 1 .5) (R 50 0 1 1) {OVERHEAD}", f"(S 1 1 0) {OVERHEAD}"],
    ids=["square", "sheared", "segment"],
)
def test_every_shadow_ray_starts_within_the_radius_it_gives(monkeypatch, place, jitter):
    """The integrator's half of the buffers' claim, in a whole render: every shadow ray of an
    area light (a batch with ``light_radius > 0``) starts within ``light_radius`` of the
    ``light_position`` it names, and that is the light's centre. Squares tilted, sheared
    (S 2 1 .5 then turned), and a segment; samples at cell centres and jittered."""
    centre = flatten(parse_scene(scene_text(place))).lights.of_kind("area").position[0]
    seen = []

    def spy(method):
        def wrapped(self, rays, *args):
            if rays.light_radius > 0:
                held = np.linalg.norm(rays.origin - rays.light_position, axis=0)
                seen.append((held.max(), rays.light_radius, rays.light_position[:, 0], rays.size))
            return method(self, rays, *args)

        return wrapped

    monkeypatch.setattr(Aggregate, "intersect_any", spy(Aggregate.intersect_any))
    monkeypatch.setattr(Aggregate, "transmittance", spy(Aggregate.transmittance))
    strict_render(scene_text(place, side="(size 1.5)"), light_samples=16, jitter=jitter)
    assert sum(size for *_, size in seen) > SIZE[0] * SIZE[1]
    margin = GROW * max(1.0, float(np.abs(centre).max()))  # the buffers' own, for rounding
    for held, radius, position, _ in seen:
        assert held <= radius + margin, f"a sample {held - radius:.3g} beyond the radius {radius}"
        np.testing.assert_array_equal(position, centre)


UP, OUT = np.array([0.0, 1.0, 0.0]), unit(np.array([1.0, 1.0, 1.0]))


def sample_on_ball(samples: int, side: float) -> np.ndarray:
    """The centre of a horizontal square whose first grid sample (``area_offsets``: at
    (1/2g - 1/2) of the side along both edges) lies on the ball's surface, at ``OUT``."""
    g = int(np.sqrt(samples))
    surface = BALL_CENTRE + BALL_RADIUS * OUT
    return surface + (0.5 - 0.5 / g) * side * np.array([1.0, 0.0, 1.0])


# name: (the square's centre, the surface's outward normal at the sample on it, its side,
# light samples, whether it lights anything)
ON_A_SURFACE = {
    # The square lies in the floor's tangent plane at its top, its centre on the floor.
    "tangent to the floor": (np.array([0.0, -1.0, -5.0]), UP, 1.0, 16, True),
    "a grid sample on the ball, N=4": (sample_on_ball(4, 0.5), OUT, 0.5, 4, True),
    "a grid sample on the ball, N=64": (sample_on_ball(64, 0.8), OUT, 0.8, 64, True),
    # The centre on the ball's top. With N = 1, the point light there: everything else in
    # the scene is below the ball's tangent plane, so every shadow ray goes into the ball
    # and nothing but the ambient light is seen.
    "the centre on the ball, N=1": (np.array([-0.2, 0.2, -4.0]), UP, 0.5, 1, False),
    "the centre on the ball, N=16": (np.array([-0.2, 0.2, -4.0]), UP, 0.5, 16, True),
    # The point light (N = 1) where the grid samples above sit.
    "the centre on the ball at OUT, N=1": (BALL_CENTRE + BALL_RADIUS * OUT, OUT, 0.5, 1, True),
}


def placed_at(centre) -> str:
    return f"(T {' '.join(map(num, centre))})"


@pytest.mark.parametrize("name", list(ON_A_SURFACE))
def test_a_sample_point_on_a_surface(name):
    centre, _, side, samples, lit = ON_A_SURFACE[name]
    text = scene_text(placed_at(centre), side=f"(size {side})")
    check_as_brute_force(text, lit, light_samples=samples)


# A known bug, shared with point lights: a light exactly on a sphere shadows points
# whose shadow ray leaves the sphere at a grazing angle, since the shadow ray's margin
# off the light is a fixed 64 ulps while the root's rounding grows like 1 / cos (a
# margin of 2048 ulps passes; it would move other scenes' pixels, so it waits for its
# own change). Strict: the marks go when the bug does.
GRAZING_FROM_A_LIGHT_ON_A_SPHERE = pytest.mark.xfail(
    strict=True, reason="shadow margin off a light on a sphere ignores grazing (known bug)"
)
SURFACE_CASES = [
    pytest.param(name, marks=GRAZING_FROM_A_LIGHT_ON_A_SPHERE)
    if name
    in (
        "a grid sample on the ball, N=4",
        "a grid sample on the ball, N=64",
        "the centre on the ball at OUT, N=1",
    )
    else name
    for name in ON_A_SURFACE
]


@pytest.mark.parametrize("name", SURFACE_CASES)
def test_a_sample_point_on_a_surface_does_not_shadow_what_is_outside(name):
    """docs/contract.md section 3: a shadow ray is blocked by what it meets *before* reaching
    the light, and a surface a light sits on does not shadow it (lights.py's margin). So the
    square with a sample on the surface renders as the square moved 1e-12 off it, outwards
    (no point sees a sample through the surface, and a shadow ray that leaves the surface
    outwards meets nothing there), up to what 1e-12 changes in the attenuation."""
    centre, outward, side, samples, _ = ON_A_SURFACE[name]
    on = strict_render(scene_text(placed_at(centre), side=f"(size {side})"), light_samples=samples)
    off = placed_at(centre + 1e-12 * outward)
    moved = strict_render(scene_text(off, side=f"(size {side})"), light_samples=samples)
    difference = np.abs(on - moved).max(axis=-1)
    changed = np.argwhere(difference > 1e-9).tolist()
    assert not changed, f"pixels (row, column) {changed} differ, by up to {difference.max():.3g}"


def test_a_slightly_turned_light_renders_under_raise():
    """A lamp turned by 1e-200 degrees: its edges have components ~1e-202, whose squares
    underflow. A point light turned so (and a ball) renders under ``all="raise"``; so must
    an area light, which is the same light to within 1e-200."""
    for point in (True, False):
        text = scene_text(f"(R 1e-200 0 0 1) {OVERHEAD}", point=point)
        np.testing.assert_array_equal(strict_render(text), strict_render(scene_text(point=point)))


# A course-style room: a radius-1e5 floor sphere whose top is at y = -1.
WALL_FLOOR = "(I f rock (S 50 50 50) (T 0 -51 -5))", "(I f rock (S 1e5 1e5 1e5) (T 0 -100001 -5))"


WALL_CUTS = {
    "tilted through": "(R 40 1 0 0) (T .2 -.9 -4.5)",
    "upright on": "(R 90 0 0 1) (T 0 -1 -4.8)",
    "through a marble too": "(R 40 1 0 0) (T 1.3 -.95 -4.3)",
}


@pytest.mark.parametrize("samples", [16, 256])
@pytest.mark.parametrize(("side", "buffered"), [(0.3, True), (1.2, False)])
@pytest.mark.parametrize("place", list(WALL_CUTS))
def test_a_light_cutting_a_wall_sphere(monkeypatch, place, side, buffered, samples):
    """A square tilted through the floor (about half its samples below it, inside the wall
    sphere), one standing upright on it, one through the floor and a marble: the wall is
    culled by its tangent plane (cull.py), the marbles and balls go through the BVH's
    light buffer (side 0.3) or, where the grown spheres crowd it (side 1.2), the BVH
    alone; the image is brute force's."""
    text = scene_text(WALL_CUTS[place], side=f"(size {side})").replace(*WALL_FLOOR)
    assert any(isinstance(p, Walls) for p in Aggregate(flatten(parse_scene(text))).parts)
    built = []
    cached_buffer = tree.cached_buffer

    def spy(*args):
        built.append(cached_buffer(*args))
        return built[-1]

    monkeypatch.setattr(tree, "cached_buffer", spy)
    check_as_brute_force(text, True, light_samples=samples)
    assert built and all(isinstance(b, LightBuffer) == buffered for b in built)


# --------------------------------------------------------------------------------------
# Degenerate squares, and the point light they must equal


def point_light_image(place=OVERHEAD, **options):
    return strict_render(scene_text(place, point=True), **options)


@pytest.mark.parametrize("samples", [1, 16, 256])
def test_an_area_light_flattened_along_an_axis(samples):
    """Scalings the reader accepts for a light although they are singular."""
    image = strict_render(scene_text(), light_samples=samples)
    check_finite(image)
    # (S 1 0 1) flattens the light's local y, its square's normal: the square is the same.
    normal = strict_render(scene_text(f"(S 1 0 1) {OVERHEAD}"), light_samples=samples)
    np.testing.assert_array_equal(normal, image)
    # (S 1 1 0): a segment of light along its x edge, as the limit of thinner oblongs.
    segment = strict_render(scene_text(f"(S 1 1 0) {OVERHEAD}"), light_samples=samples)
    thin = strict_render(scene_text(f"(S 1 1 1e-12) {OVERHEAD}"), light_samples=samples)
    check_finite(segment)
    np.testing.assert_allclose(segment, thin, rtol=0, atol=1e-9)
    # (S 0 1 0): both edges vanish; the light is the point light at its centre.
    point = strict_render(scene_text(f"(S 0 1 0) {OVERHEAD}"), light_samples=samples)
    np.testing.assert_array_equal(point, point_light_image())
    if samples > 1:  # a segment is neither the square nor the point
        assert not np.array_equal(segment, image) and not np.array_equal(segment, point)


PLACES = {
    "overhead": OVERHEAD,
    # scaled, tilted and turned: only the centre, M's translation, matters
    "scaled and tilted": "(S 2 .5 3) (R 35 1 0 1) (R -70 0 1 0) (T -.4 1.1 -3.5)",
}


@pytest.mark.parametrize("place", list(PLACES))
@pytest.mark.parametrize(
    ("side", "samples", "jitter"),
    [
        ("(size 1.5)", 1, False),
        ("(size 1.5)", 1, True),
        ("(size 0)", 1, False),
        ("(size 0)", 16, False),
        ("(side 0)", 256, True),
        ("(offset 0)", 4, False),
    ],
)
def test_one_sample_or_side_zero_is_the_point_light_exactly(place, side, samples, jitter):
    """docs/contract.md section 8: "A light of side 0, or with N = 1, is exactly a point light
    at its centre", with or without jitter (a single sample has nowhere to go), at any N
    for side 0."""
    place = PLACES[place]
    options = {"light_samples": samples, "jitter": jitter, "seed": 5}
    image = strict_render(scene_text(place, side=side), **options)
    np.testing.assert_array_equal(image, point_light_image(place, **options))


@pytest.mark.parametrize(("falloff", "dead"), [(0, 0), (1, 0.2), (2, 0), (2, 1.5)])
@pytest.mark.parametrize("samples", [4, 256])
def test_a_tiny_square_is_the_point_light(falloff, dead, samples):
    area = strict_render(
        scene_text(side="(size 1e-9)", falloff=falloff, dead=dead), True, light_samples=samples
    )
    point = strict_render(scene_text(point=True, falloff=falloff, dead=dead), True)
    check_finite(area.image)
    np.testing.assert_allclose(area.image, point.image, rtol=0, atol=1e-6)
    # It was sampled as a square (not taken for a point): N shadows per lit point, each
    # traced or settled for the whole light at once (raytracer.lights.penumbra).
    settled = area.stats.shadow_by_light["area"] + area.stats.decided_by_light["area"]
    assert settled > (samples - 1) * point.stats.shadow_by_light["point"]
    assert point.stats.shadow_by_light["point"] > 0


def test_the_image_converges_as_the_light_samples_grow():
    """A large panel over the balls: the regular grid's error against N = 256 shrinks as
    N grows (4, 16, 64), in the mean and at the worst pixel."""
    text = scene_text("(R 30 1 0 0) (T .2 1.0 -4)", side="(size 2.5)")
    images = {n: strict_render(text, light_samples=n) for n in (4, 16, 64, 256)}
    for image in images.values():
        check_finite(image)
    error = {n: np.abs(images[n] - images[256]) for n in (4, 16, 64)}
    assert error[4].mean() > error[16].mean() > error[64].mean() > 0
    assert error[4].max() > error[64].max()
    # The soft shadow is there: N = 4 and N = 256 disagree by more than rounding.
    assert error[4].max() > 0.01


@pytest.mark.parametrize("falloff", [-1, 0, 2])
@pytest.mark.parametrize("samples", [1, 256])
def test_n_1_and_n_256_stay_finite_next_to_a_surface(falloff, samples):
    """The panel a hair above the floor (1e-9) and tilted into the ball: sample points at
    distance ~0 from shaded points, no deaddistance, falloff up to 2 (the attenuation cap)."""
    for place in ("(T .1 -.999999999 -4.5)", "(R 60 0 0 1) (T -.2 -.3 -4)"):
        text = scene_text(place, side="(size 1.4)", falloff=falloff, dead=0)
        check_finite(strict_render(text, light_samples=samples))


# --------------------------------------------------------------------------------------
# Jitter: a function of the seed alone


JITTERED = {"light_samples": 16, "jitter": True}


def test_jittered_images_are_reproducible_and_differ_between_seeds(monkeypatch):
    text = scene_text(side="(size 2)")
    first = strict_render(text, seed=3, **JITTERED)
    check_finite(first)
    np.testing.assert_array_equal(strict_render(text, seed=3, **JITTERED), first)
    assert np.abs(strict_render(text, seed=4, **JITTERED) - first).max() > 1e-3
    # The light's own jitter, not only the camera's: with every camera ray jittered as by
    # seed 0, seeds 3 and 4 still give different images, and the same seed the same one.
    camera_rays = integrator.camera_rays

    def camera_of_seed_0(*args, jitter_seed=None, **kwargs):
        return camera_rays(*args, jitter_seed=None if jitter_seed is None else 0, **kwargs)

    monkeypatch.setattr(integrator, "camera_rays", camera_of_seed_0)
    held = strict_render(text, seed=3, **JITTERED)
    np.testing.assert_array_equal(strict_render(text, seed=3, **JITTERED), held)
    assert np.abs(strict_render(text, seed=4, **JITTERED) - held).max() > 1e-3
    # (The camera is held: a single sample, which has no jitter, sees no seed.)
    point = strict_render(text, seed=3, light_samples=1, jitter=True)
    np.testing.assert_array_equal(strict_render(text, seed=4, light_samples=1, jitter=True), point)


def test_jittered_images_do_not_depend_on_workers_tiles_or_pair_blocks(monkeypatch):
    """The same jittered image rendered whole (one tile), in tiles of two memory budgets that
    cut it differently (9 tiles of 8 x 8; 4 of 16 x 16 and their remainders), by two worker
    processes, and with the (hit, sample) pairs shaded in blocks of 4 hits."""
    text = scene_text("(R 30 1 0 0) (T .2 1.0 -4)", side="(size 2)")
    whole = strict_render(text, seed=11, **JITTERED)
    check_finite(whole)
    # Let small images be cut into tiles (a tile holds at least 16384 rays otherwise).
    monkeypatch.setattr(render_module, "MIN_TILE_RAYS", 16)
    grids = []
    for options in ({"memory": 1200 * 64}, {"memory": 1200 * 300}, {"workers": 2}):
        grids.append(tile_grid(RenderSettings.of(None, size=SIZE, spp=1, **options)))
        assert len(grids[-1]) >= 4, options
        np.testing.assert_array_equal(
            strict_render(text, seed=11, **JITTERED, **options), whole, err_msg=str(options)
        )
    assert grids[0] != grids[1]
    monkeypatch.setattr(area_lights, "PAIR_BLOCK", 64)  # 4 hits of 16 samples a block
    np.testing.assert_array_equal(strict_render(text, seed=11, **JITTERED), whole)

"""The light buffer lists every primitive a ray from the light may meet (lightbuffer.py).

Its lists may hold extra primitives, never lose one: for every (ray, primitive) pair
the sphere test reports a hit on, the pair is a candidate or the ray is in a long cell
(left to the tree). Checked with lights far, near, on and inside spheres, with
directions along cube-face edges and corners, and in float32; and the shadow queries
that use the buffer answer exactly what brute force answers, for spheres, ellipsoids
and triangles.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sphere_worlds import make_world
from test_intersect_bvh import normalize, random_scene

from raytracer.intersect import Geometry
from raytracer.lightbuffer import LONG_LIST, LightBuffer, ParallelBuffer
from raytracer.shapes import spheres
from raytracer.vecmath import cube_cell
from raytracer.world import TriangleSet

CASES = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def edge_directions(rng, n):
    """Directions on cube-face edges and corners (|x| = |y|, |x| = |y| = |z|), and axes."""
    d = rng.choice([-1.0, 1.0], (3, n)) * rng.choice([0.0, 1.0], (3, n))
    d[rng.integers(0, 3, n), np.arange(n)] = rng.choice([-1.0, 1.0], n)
    d = d + rng.normal(size=(3, n)) * rng.choice([0.0, 1e-12, 1e-3], n)
    return normalize(d)


@CASES
@given(
    count=st.integers(1, 120),
    light=st.sampled_from(["far", "near", "inside", "surface"]),
    dtype=st.sampled_from([np.float64, np.float32]),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_hit_is_a_candidate_or_left_to_the_tree(count, light, dtype, seed):
    rng = np.random.default_rng(seed)
    center = rng.normal(size=(3, count)) * 10.0 ** rng.uniform(0, 2)
    radius = 10.0 ** rng.uniform(-1.5, 0.5, count)
    pick = rng.integers(count)
    position = {
        "far": rng.normal(size=3) * 1e3,
        "near": center[:, pick] + radius[pick] * 1.001 * normalize(rng.normal(size=(3, 1)))[:, 0],
        "inside": center[:, pick] + 0.5 * radius[pick] * normalize(rng.normal(size=(3, 1)))[:, 0],
        "surface": center[:, pick] + radius[pick] * normalize(rng.normal(size=(3, 1)))[:, 0],
    }[light]
    center, radius, position = center.astype(dtype), radius.astype(dtype), position.astype(dtype)
    buffer = LightBuffer.build(position, center, radius, size=int(rng.choice([4, 32, 64])))
    if buffer is None:  # too full to build: the tree does it all
        return
    n = 1500
    aimed = normalize(center[:, rng.integers(count, size=n)] - position[:, None])
    d = np.where(rng.random(n) < 0.5, aimed, edge_directions(rng, n)).astype(dtype)
    t_max = (10.0 ** rng.uniform(-2, 3, n)).astype(dtype)
    origin = position[:, None]
    with np.errstate(all="raise"):
        ray, prim, rest = buffer.candidates(origin, d, dtype(0), t_max)
        t = spheres.intersect(center[:, :, None], radius[:, None], origin, d, dtype(0), t_max)
    listed = np.zeros((count, n), dtype=bool)
    listed[prim, ray] = True
    listed[:, rest] = True
    lost = np.isfinite(t) & ~listed
    assert not lost.any(), f"{lost.sum()} hits not listed, e.g. (prim, ray) {np.argwhere(lost)[0]}"


def test_long_cells_list_nothing_and_send_their_rays_on():
    # A cloud of 12 small spheres straight ahead of the light along +z, and 200
    # spread all around it, each in a cell of its own.
    rng = np.random.default_rng(3)
    cloud = np.vstack([rng.normal(size=(2, 12)) * 0.05, 20 + rng.uniform(0, 5, (1, 12))])
    around = normalize(rng.normal(size=(3, 200))) * 30
    around = around[:, around[2] < 20]
    center = np.hstack([cloud, around])
    buffer = LightBuffer.build(np.zeros(3), center, np.full(center.shape[1], 0.05))
    d = np.array([[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]])
    ray, _, rest = buffer.candidates(np.zeros((3, 1)), d, 0.0, np.full(2, np.inf))
    assert rest.tolist() == [0] and not (ray == 0).any()
    counts = np.diff(buffer.start)
    assert buffer.long[cube_cell(d[:, :1], buffer.size)[0]]
    assert counts.max() <= LONG_LIST and counts[buffer.long].sum() == 0
    # The cloud alone: most entries would be in long cells, and no buffer is built.
    assert LightBuffer.build(np.zeros(3), cloud, np.full(12, 0.05)) is None


def assert_point_light_shadows_match(world, rng, n):
    """Shadow rays from a random light, the integrator's way (own primitive excluded)
    and without exclusion: with light buffers (and trees) as by brute force."""
    light = rng.normal(size=(3, 1))
    d = normalize(rng.normal(size=(3, n)))
    brute = Geometry(world, accelerate=False)
    hits = brute.closest(light, d)
    # Segments short of the nearest hit, and past it (some blocked by what is behind).
    t_max = np.where(np.isfinite(hits.t), hits.t, 10) * rng.uniform(0.3, 3, n)
    tree = Geometry(world, accelerate=True)
    for exclude in (hits.prim, None):
        got = tree.occluded(light, d, 0.0, t_max, exclude=exclude)
        assert np.array_equal(got, brute.occluded(light, d, 0.0, t_max, exclude=exclude))
    # Past the nearest hit, with nothing excluded: blocked by that very primitive.
    assert got[hits.t < t_max].all()


@CASES
@given(count=st.integers(2, 80), seed=st.integers(0, 2**32 - 1))
def test_shadows_of_spheres_and_ellipsoids_equal_brute_force(count, seed):
    """A point light in the middle of them, and a directional light."""
    rng = np.random.default_rng(seed)
    world = make_world(random_scene(rng, count, 0.4, (-2.0, 0.0), (0.0, 1.0), 0.1))
    assert_point_light_shadows_match(world, rng, 2000)
    assert_directional_shadows_match(world, rng, 1500)


@pytest.mark.parametrize("seed", range(3))
def test_point_light_shadows_of_triangles_equal_brute_force(seed):
    rng = np.random.default_rng(seed)
    corners = rng.normal(size=(300, 1, 3)) * 3 + rng.normal(size=(300, 3, 3)) * 0.4
    world = replace(
        make_world(np.zeros((0, 3, 4))),
        triangles=TriangleSet(corners, np.zeros(300, dtype=np.intp)),
    )
    assert_point_light_shadows_match(world, rng, 3000)
    assert_directional_shadows_match(world, rng, 3000)


def test_a_light_inside_a_helix_of_spheres_gets_a_buffer():
    """scene5's arrangement: the buffer is built, used, and agrees with brute force."""
    turn = np.arange(40) * (2 * np.pi / 10)
    centres = np.stack([6 * np.sin(turn), 6 * np.cos(turn), -100 + 2 * np.arange(40)], axis=1)
    world = make_world(
        np.concatenate([np.tile(1.5 * np.eye(3), (40, 1, 1)), centres[:, :, None]], 2)
    )
    light = np.array([[2.0], [2.0], [-45.0]])
    tree, brute = Geometry(world, accelerate=True), Geometry(world, accelerate=False)
    assert tree._shadow_buffer(0, origin=light) is not None
    rng = np.random.default_rng(0)
    d = normalize(rng.normal(size=(3, 4000)))
    t_max = 10.0 ** rng.uniform(0, 2, 4000)
    got = tree.occluded(light, d, 0.0, t_max)
    assert np.array_equal(got, brute.occluded(light, d, 0.0, t_max)) and got.any()


# --------------------------------------------------------------------------------------
# Rays along one direction (a directional light's shadow rays)


@CASES
@given(
    count=st.integers(1, 120),
    axis_aligned=st.booleans(),
    dtype=st.sampled_from([np.float64, np.float32]),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_hit_along_one_direction_is_a_candidate_or_left_to_the_tree(
    count, axis_aligned, dtype, seed
):
    rng = np.random.default_rng(seed)
    center = rng.normal(size=(3, count)) * 10.0 ** rng.uniform(0, 2)
    radius = 10.0 ** rng.uniform(-1.5, 0.5, count)
    w = edge_directions(rng, 1)[:, 0] if axis_aligned else normalize(rng.normal(size=(3, 1)))[:, 0]
    center, radius, w = center.astype(dtype), radius.astype(dtype), w.astype(dtype)
    buffer = ParallelBuffer.build(w, center, radius, size=int(rng.choice([8, 128])))
    if buffer is None:  # does not pay: the tree does it all
        return
    n = 1500
    # Origins on the spheres (shadow rays leave hit points), near them, and anywhere.
    pick = rng.integers(count, size=n)
    on = center[:, pick] + radius[pick] * normalize(rng.normal(size=(3, n)))
    anywhere = rng.normal(size=(3, n)) * np.abs(center).max() * 1.5
    o = np.where(rng.random(n) < 0.6, on, anywhere).astype(dtype)
    d = np.broadcast_to(w[:, None], (3, n))
    t_min = np.where(rng.random(n) < 0.5, 0.0, 1e-6).astype(dtype)
    t_max = np.where(rng.random(n) < 0.5, np.inf, 10.0 ** rng.uniform(-2, 3, n)).astype(dtype)
    with np.errstate(all="raise"):
        ray, prim, rest = buffer.candidates(o, d, t_min, t_max)
        t = spheres.intersect(center[:, :, None], radius[:, None], o, d, t_min, t_max)
    listed = np.zeros((count, n), dtype=bool)
    listed[prim, ray] = True
    listed[:, rest] = True
    lost = np.isfinite(t) & ~listed
    assert not lost.any(), f"{lost.sum()} hits not listed, e.g. (prim, ray) {np.argwhere(lost)[0]}"


def assert_directional_shadows_match(world, rng, n):
    """Shadow rays from hit points along one direction, given as a broadcast column as
    the integrator does: with parallel buffers (and trees) as by brute force."""
    brute = Geometry(world, accelerate=False)
    eye = rng.normal(size=(3, 1)) * 20
    view = normalize(rng.normal(size=(3, n)) * 0.3 - eye)
    hits = brute.closest(eye, view)
    seen = np.flatnonzero(hits.prim >= 0)
    o = eye + hits.t[seen] * view[:, seen]
    o = np.hstack([o, rng.normal(size=(3, n)) * 5])  # and from anywhere
    d = np.broadcast_to(normalize(rng.normal(size=(3, 1))), o.shape)
    exclude = np.concatenate([hits.prim[seen], np.full(n, -1)])
    tree = Geometry(world, accelerate=True)
    for args in [(o, d, 1e-9, np.inf), (o, d, 0.0, rng.uniform(0.1, 20, o.shape[1]))]:
        got = tree.occluded(*args, exclude=exclude)
        assert np.array_equal(got, brute.occluded(*args, exclude=exclude))


def test_a_cloud_of_spheres_seen_along_the_light_gets_a_parallel_buffer():
    rng = np.random.default_rng(5)
    centres = rng.uniform(-10, 10, (200, 3))
    world = make_world(
        np.concatenate([np.tile(0.5 * np.eye(3), (200, 1, 1)), centres[:, :, None]], 2)
    )
    tree = Geometry(world, accelerate=True)
    along = normalize(np.array([[1.0], [-1.0], [-0.5]]))[:, 0]
    assert tree._shadow_buffer(0, along=along) is not None
    assert_directional_shadows_match(world, rng, 3000)

"""Tangent-plane bounds for wall spheres (cull.py) and the shadow queries that use them.

The bound may only be early, never late: wherever the sphere test reports a hit at
``t``, the bound is at most ``t``, for huge and tiny spheres, grazing rays, rays
starting on the plane, and in float32. And shadow queries of a room built from
wall spheres, culled by the bound, must answer exactly what brute force answers.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from raytracer.accel.aggregate import BVH_THRESHOLD, Aggregate, shapes_of
from raytracer.accel.cull import TangentPlanes, Walls, wall_spheres
from raytracer.accel.dense import Dense
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.shapes import spheres
from tests.helpers import make_world, normalize

CASES = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def tangent_and_plane_rays(rng, center, radius, planes, n):
    """Rays of five kinds against one sphere: random, aimed, grazing, from its plane,
    and along its plane through the tangent point."""
    reach = np.abs(center).max() + radius
    o = rng.uniform(-1, 1, (3, n)) * reach * rng.choice([1e-3, 1, 3], n)
    d = normalize(rng.normal(size=(3, n)))
    kind = np.arange(n) % 5
    d = np.where(kind == 1, normalize(center - o), d)
    # Tangent: through a surface point p, at right angles to its normal.
    u = normalize(rng.normal(size=(3, n)))
    p = center + radius * u
    t = normalize(np.cross(u.T, rng.normal(size=(n, 3))).T)
    back = rng.uniform(0, 2, n) * radius
    o = np.where(kind == 2, p - back * t, o)
    d = np.where(kind == 2, t, d)
    # From the tangent plane (offset by a few ulps either way), in any direction.
    normal = planes.normal[0][:, None]
    foot = center + radius * normal
    in_plane = normalize(np.cross(normal.T, rng.normal(size=(n, 3))).T)
    shift = rng.uniform(-1, 1, n) * reach
    ulps = rng.integers(-8, 9, n) * np.spacing(reach)
    o = np.where(kind >= 3, foot + shift * in_plane + ulps * normal, o)
    # ... and half of those along the plane through the tangent point: touching it.
    d = np.where(kind == 4, -np.sign(shift) * in_plane, d)
    return o, d


@CASES
@given(
    radius_exp=st.floats(-2, 6),
    offset_exp=st.floats(-2, 6),
    dtype=st.sampled_from([np.float64, np.float32]),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_bound_is_never_later_than_a_hit(radius_exp, offset_exp, dtype, seed):
    rng = np.random.default_rng(seed)
    radius = 10.0**radius_exp
    center = rng.normal(size=(3, 1)) * 10.0**offset_exp
    eye = rng.normal(size=3) * 10.0 ** rng.uniform(-2, 6)
    planes = TangentPlanes.facing(center.astype(dtype), np.array([radius], dtype), eye)
    o, d = tangent_and_plane_rays(rng, center, radius, planes, 2000)
    o, d = o.astype(dtype), normalize(d.astype(np.float64)).astype(dtype)
    with np.errstate(all="raise"):
        enter = planes.entry(o, d)[0]
        t = spheres.intersect(
            center.astype(dtype), np.array([radius], dtype), o, d, dtype(0), dtype(np.inf)
        )
    hit = np.isfinite(t)
    assert not np.isnan(enter).any()
    late = hit & (enter > t)
    assert not late.any(), (
        f"{late.sum()} hits before the bound, e.g. t={t[late][0]!r} < {enter[late][0]!r}"
    )


def room(rng, half, radius, inside):
    """Six wall spheres of ``radius`` around a box of ``half`` size, and small spheres."""
    maps = []
    for axis in range(3):
        for sign in (-1, 1):
            c = np.zeros(3)
            c[axis] = sign * (half + radius)
            maps.append(np.hstack([radius * np.eye(3), c[:, None]]))
    for _ in range(inside):
        r = rng.uniform(0.05, 0.3) * half
        maps.append(np.hstack([r * np.eye(3), rng.uniform(-0.6, 0.6, (3, 1)) * half]))
    return np.array(maps)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    half=st.floats(0.5, 100),
    ratio_exp=st.floats(2, 5),
    inside=st.integers(0, 20),
    seed=st.integers(0, 2**32 - 1),
)
def test_shadow_rays_in_a_room_are_answered_as_by_brute_force(half, ratio_exp, inside, seed):
    """Shadow rays from a light to the room's surfaces (the integrator's form), and
    random segments: the culled query equals brute force, ray for ray."""
    rng = np.random.default_rng(seed)
    world = make_world(room(rng, half, half * 10.0**ratio_exp, inside))
    default, brute = Aggregate(world), Aggregate(world, accelerate=False)
    (walls,) = [part for part in default.parts if isinstance(part, Walls)]
    assert walls.walls.ids.tolist() == [0, 1, 2, 3, 4, 5]

    light = rng.uniform(-0.9, 0.9, (3, 1)) * half
    n = 3000
    d = normalize(rng.normal(size=(3, n)))
    hits = brute.intersect_closest(Rays(light, d))
    # Segments to the surfaces seen (a little short, as the integrator's are), and
    # random segments from per-ray origins anywhere in the room.
    t_max = hits.t * (1 - rng.choice([0.0, 1e-12, 1e-6], n))
    o = rng.uniform(-1, 1, (3, n)) * half
    lo = rng.choice([0.0, 1e-9], n)
    hi = 10.0 ** rng.uniform(-3, 3, n) * half
    with np.errstate(all="raise"):
        for args, exclude, source in [
            ((light, d, 0.0, t_max), hits.prim, light),
            ((light, d, 0.0, t_max), None, light),
            ((o, d, lo, hi), None, None),
        ]:
            batch = ShadowBatch(*args, light_position=source, exclude=exclude)
            got = default.intersect_any(batch)
            want = brute.intersect_any(batch)
            assert np.array_equal(got, want), f"{(got != want).sum()} rays differ"


def walls_of(world):
    """The wall ids of a world, with the eye and the point lights as the aggregate counts."""
    points = np.concatenate([world.camera.eye[None], world.lights.positions()])
    return wall_spheres(shapes_of(world), points, BVH_THRESHOLD)


def test_walls_are_the_spheres_far_larger_than_the_rest_of_the_scene():
    rng = np.random.default_rng(1)
    walls = make_world(room(rng, 9.0, 1e5, 5))
    assert walls_of(walls).tolist() == [0, 1, 2, 3, 4, 5]
    # A floor sphere of radius 1000 under spheres of radius 1 (bench/spheres-5).
    floor = np.hstack([1000 * np.eye(3), [[0.0], [-1001.0], [-6.0]]])
    ball = np.hstack([np.eye(3), [[0.0], [0.0], [-5.0]]])
    world = make_world(np.array([floor, ball, ball + [[0, 0, 0, 2.5]] * 3]))
    assert walls_of(world).tolist() == [0]
    # Spheres of like sizes: none.
    world = make_world(np.array([ball, 3 * ball, ball + [[0, 0, 0, 9]] * 3]))
    assert walls_of(world).size == 0


def test_split_marks_the_walls_of_a_shape_of_exact_spheres():
    rng = np.random.default_rng(2)
    world = make_world(room(rng, 9.0, 1e5, 5))
    (shape,) = shapes_of(world)
    eye = world.camera.eye
    split = Walls.split(shape, np.array([1, 4]), eye)
    assert isinstance(split, Walls) and not split.tree and split.shape is shape
    assert split.walls.ids.tolist() == [1, 4]
    assert split.rest.ids.tolist() == [0, 2, 3, 5, 6, 7, 8, 9, 10]
    assert split.planes.normal.shape == (2, 3)
    # Every sphere a wall: nothing left to test densely.
    every = Walls.split(shape, shape.ids, eye)
    assert every.walls.ids.tolist() == shape.ids.tolist() and every.rest is None
    # Ids of other shapes do not count.
    assert Walls.split(shape.select(np.arange(6, 11)), np.arange(6), eye) is None


def test_split_leaves_shapes_without_walls_or_exact_spheres_alone():
    rng = np.random.default_rng(2)
    maps = room(rng, 9.0, 1e5, 5)
    eye = np.zeros(3)
    (round_,) = shapes_of(make_world(maps))
    assert Walls.split(round_, np.zeros(0, dtype=np.intp), eye) is None
    # The same huge spheres, slightly squashed: ellipsoids, whose bounding spheres are
    # not the primitives, so their tangent planes would bound nothing.
    squashed = maps.copy()
    squashed[:, :, :3] = squashed[:, :, :3] @ np.diag([1.0, 1.0, 0.999])
    (ellipsoids,) = shapes_of(make_world(squashed))
    assert not ellipsoids.exact_spheres
    assert Walls.split(ellipsoids, ellipsoids.ids, eye) is None
    # A default aggregate keeps such spheres in plain dense parts.
    parts = Aggregate(make_world(squashed)).parts
    assert not any(isinstance(part, Walls) for part in parts)
    assert any(isinstance(part, Dense) and 0 in part.shape.ids for part in parts)

"""The light buffer lists every primitive a ray from the light may meet (lightbuffer.py).

Its lists may hold extra primitives, never lose one: for every (ray, primitive) pair
the sphere test reports a hit on, the pair is a candidate or the ray is in a long cell
(left to the tree). Checked with lights far, near, on and inside spheres, with
directions along cube-face edges and corners, and in float32; and the shadow queries
that use the buffer answer exactly what brute force answers, for spheres, ellipsoids
and triangles.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from raytracer.accel import tree
from raytracer.accel.aggregate import Aggregate, shapes_of
from raytracer.accel.cull import Walls
from raytracer.accel.dense import Dense
from raytracer.accel.lightbuffer import GROW, LONG_LIST, LightBuffer, ParallelBuffer
from raytracer.accel.tree import MAX_BUFFERS, Tree
from raytracer.core.hits import NO_HIT
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.core.vecmath import cube_cell
from raytracer.lights.area import sample as area
from raytracer.lights.base import grid_offsets as area_offsets
from raytracer.shapes import spheres
from raytracer.shapes.mesh_set import TriangleSet
from raytracer.world.model import MaterialTable
from tests.helpers import make_world, normalize, random_scene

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


def trees_of(aggregate):
    return [part for part in aggregate.parts if isinstance(part, Tree)]


def assert_point_light_shadows_match(world, rng, n):
    """Shadow rays from a random light, the integrator's way (cast from the light, given
    as its rays, own primitive excluded) and without exclusion: with light buffers (and
    trees) as by brute force.

    Returns the light buffers the trees used (None where one did not pay)."""
    light = rng.normal(size=(3, 1))
    d = normalize(rng.normal(size=(3, n)))
    brute = Aggregate(world, accelerate=False)
    hits = brute.intersect_closest(Rays(light, d))
    # Segments short of the nearest hit, and past it (some blocked by what is behind).
    t_max = np.where(np.isfinite(hits.t), hits.t, 10) * rng.uniform(0.3, 3, n)
    accelerated = Aggregate(world, accelerate=True)
    for exclude in (hits.prim, None):
        batch = ShadowBatch(light, d, 0.0, t_max, light_position=light, exclude=exclude)
        got = accelerated.intersect_any(batch)
        assert np.array_equal(got, brute.intersect_any(batch))
    # Past the nearest hit, with nothing excluded: blocked by that very primitive.
    assert got[hits.t < t_max].all()
    # Every tree looked up this light's buffer (the first tree sees every ray).
    trees = trees_of(accelerated)
    key = (True, light.tobytes(), 0.0)
    assert trees and list(trees[0].buffers) == [key]
    return [part.buffers[key] for part in trees if key in part.buffers]


@CASES
@given(count=st.integers(2, 80), seed=st.integers(0, 2**32 - 1))
def test_shadows_of_spheres_and_ellipsoids_equal_brute_force(count, seed):
    """A point light in the middle of them, and a directional light."""
    rng = np.random.default_rng(seed)
    world = make_world(random_scene(rng, count, 0.4, (-2.0, 0.0), (0.0, 1.0), 0.1))
    assert_point_light_shadows_match(world, rng, 2000)
    assert_directional_shadows_match(world, rng, 1500)


def test_random_scenes_do_use_the_buffers():
    """The property test above is not vacuous: in scenes like its own, the buffers are
    built and used, for both kinds of light."""
    used = {"point": 0, "directional": 0}
    for seed in range(8):
        rng = np.random.default_rng(seed)
        world = make_world(random_scene(rng, 60, 0.4, (-2.0, 0.0), (0.0, 1.0), 0.1))
        point = assert_point_light_shadows_match(world, rng, 500)
        directional = assert_directional_shadows_match(world, rng, 500)
        used["point"] += sum(isinstance(b, LightBuffer) for b in point)
        used["directional"] += sum(isinstance(b, ParallelBuffer) for b in directional)
    assert used["point"] >= 4 and used["directional"] >= 4, used


@pytest.mark.parametrize("spread", [3.0, 10.0])
@pytest.mark.parametrize("seed", range(3))
def test_point_light_shadows_of_triangles_equal_brute_force(seed, spread):
    """A crowd of triangles round the lights (spread 3: too full for buffers, the trees
    answer) and a sparser one (spread 10: the buffers answer)."""
    rng = np.random.default_rng(seed)
    corners = rng.normal(size=(300, 1, 3)) * spread + rng.normal(size=(300, 3, 3)) * 0.4
    world = replace(
        make_world(np.zeros((0, 3, 4))),
        shapes=(TriangleSet(corners, np.zeros(300, dtype=np.intp)),),
    )
    assert world.primitive_counts() == {"triangle": 300}
    point = assert_point_light_shadows_match(world, rng, 3000)
    directional = assert_directional_shadows_match(world, rng, 3000)
    if spread == 3.0:
        assert point == [None] and directional == [None]
    else:
        assert [type(b) for b in point] == [LightBuffer]
        assert [type(b) for b in directional] == [ParallelBuffer]


def test_a_light_inside_a_helix_of_spheres_gets_a_buffer(monkeypatch):
    """scene5's arrangement: the buffer is built, used, and agrees with brute force."""
    turn = np.arange(40) * (2 * np.pi / 10)
    centres = np.stack([6 * np.sin(turn), 6 * np.cos(turn), -100 + 2 * np.arange(40)], axis=1)
    world = make_world(
        np.concatenate([np.tile(1.5 * np.eye(3), (40, 1, 1)), centres[:, :, None]], 2)
    )
    light = np.array([[2.0], [2.0], [-45.0]])
    accelerated = Aggregate(world, accelerate=True)
    brute = Aggregate(world, accelerate=False)
    (part,) = accelerated.parts
    looked_up = spy(monkeypatch, LightBuffer, "candidates")
    rng = np.random.default_rng(0)
    d = normalize(rng.normal(size=(3, 4000)))
    t_max = 10.0 ** rng.uniform(0, 2, 4000)
    batch = ShadowBatch(light, d, 0.0, t_max, light_position=light)
    got = accelerated.intersect_any(batch)
    assert np.array_equal(got, brute.intersect_any(batch)) and got.any()
    buffer = part.buffers[(True, light.tobytes(), 0.0)]
    assert isinstance(buffer, LightBuffer) and buffer.position.tolist() == light[:, 0].tolist()
    assert looked_up == [4000]  # every ray looked up its cell
    # The same light again: the cached buffer, not a new one.
    accelerated.intersect_any(batch)
    assert len(part.buffers) == 1 and part.buffers[(True, light.tobytes(), 0.0)] is buffer
    # The same rays of no particular light: no buffer, the tree alone; same answer.
    assert np.array_equal(accelerated.intersect_any(ShadowBatch(light, d, 0.0, t_max)), got)
    assert looked_up == [4000, 4000]


def spy(monkeypatch, cls, name):
    """Record the number of rays of each call of ``cls.name`` (a candidates method)."""
    calls = []
    original = getattr(cls, name)

    def wrapper(self, origins, directions, t_min, t_max):
        calls.append(directions.shape[1])
        return original(self, origins, directions, t_min, t_max)

    monkeypatch.setattr(cls, name, wrapper)
    return calls


def sphere_cloud(rng, count, size=10.0):
    centres = rng.uniform(-size, size, (count, 3))
    return make_world(
        np.concatenate([np.tile(0.5 * np.eye(3), (count, 1, 1)), centres[:, :, None]], 2)
    )


def test_tree_keeps_the_most_recently_used_buffers(monkeypatch):
    """``Tree.buffer_for`` caches one buffer per light, at most ``MAX_BUFFERS``: a light
    asked for again gets the same buffer, and the least recently used goes, not all."""
    built = []
    build = LightBuffer.build

    def counting_build(*args, **kwargs):
        built.append(args[0])
        return build(*args, **kwargs)

    monkeypatch.setattr(LightBuffer, "build", counting_build)
    (part,) = Aggregate(sphere_cloud(np.random.default_rng(1), 40), accelerate=True).parts
    d = normalize(np.ones((3, 1)))

    def batch(k):  # rays of a point light at (k / 4, 0, 0), amid the cloud
        position = np.array([[k / 4], [0.0], [0.0]])
        return ShadowBatch(position, d, light_position=position)

    first = [part.buffer_for(batch(k)) for k in range(MAX_BUFFERS)]
    assert all(isinstance(b, LightBuffer) for b in first)
    assert len(part.buffers) == MAX_BUFFERS and len(built) == MAX_BUFFERS
    assert part.buffer_for(batch(0)) is first[0]  # cached, and now the most recent
    assert len(built) == MAX_BUFFERS
    part.buffer_for(batch(MAX_BUFFERS))  # one more light: light 1 goes, light 0 stays
    assert len(part.buffers) == MAX_BUFFERS and len(built) == MAX_BUFFERS + 1
    assert part.buffer_for(batch(0)) is first[0]
    assert all(part.buffer_for(batch(k)) is first[k] for k in range(2, MAX_BUFFERS))
    assert len(built) == MAX_BUFFERS + 1
    assert part.buffer_for(batch(1)) is not first[1]  # built again
    assert len(built) == MAX_BUFFERS + 2 and len(part.buffers) == MAX_BUFFERS


def test_tree_keeps_one_buffer_per_light_and_none_without_a_light(monkeypatch):
    monkeypatch.setattr(tree, "MAX_BUFFERS", 2)
    (part,) = Aggregate(sphere_cloud(np.random.default_rng(1), 40), accelerate=True).parts
    o = np.array([[0.0], [0.0], [30.0]])
    d = normalize(np.ones((3, 2)))
    # Of no particular light, or a "point light" whose rays do not share its origin.
    assert part.buffer_for(ShadowBatch(o, d)) is None
    assert part.buffer_for(ShadowBatch(np.hstack([o, o]), d, light_position=o)) is None
    assert not part.buffers
    # A point light and a directional light with the same three numbers: two buffers.
    w = o[:, 0] / 30
    point = part.buffer_for(ShadowBatch(w[:, None], d, light_position=w[:, None]))
    along = part.buffer_for(
        ShadowBatch(np.hstack([o, o]), np.repeat(w[:, None], 2, 1), light_direction=w)
    )
    assert isinstance(point, LightBuffer) and isinstance(along, ParallelBuffer)
    assert list(part.buffers) == [(True, w.tobytes(), 0.0), (False, w.tobytes())]
    part.buffer_for(ShadowBatch(o, d, light_position=o))  # a third light: the first goes
    assert list(part.buffers) == [(False, w.tobytes()), (True, o.tobytes(), 0.0)]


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


def assert_directional_shadows_match(world, rng, n, along=None):
    """Shadow rays from hit points along one direction (``along``, else random), given
    as the integrator gives them (``light_direction``): with parallel buffers (and
    trees) as by brute force.

    Returns the parallel buffers the trees used (None where one did not pay)."""
    brute = Aggregate(world, accelerate=False)
    eye = rng.normal(size=(3, 1)) * 20
    view = normalize(rng.normal(size=(3, n)) * 0.3 - eye)
    hits = brute.intersect_closest(Rays(eye, view))
    seen = np.flatnonzero(hits.prim >= 0)
    o = eye + hits.t[seen] * view[:, seen]
    o = np.hstack([o, rng.normal(size=(3, n)) * 5])  # and from anywhere
    w = normalize(rng.normal(size=(3, 1)))[:, 0] if along is None else along
    d = np.broadcast_to(w[:, None], o.shape)
    exclude = np.concatenate([hits.prim[seen], np.full(n, -1)])
    accelerated = Aggregate(world, accelerate=True)
    for args in [(o, d, 1e-9, np.inf), (o, d, 0.0, rng.uniform(0.1, 20, o.shape[1]))]:
        batch = ShadowBatch(*args, light_direction=w, exclude=exclude)
        got = accelerated.intersect_any(batch)
        assert np.array_equal(got, brute.intersect_any(batch))
    # Every tree looked up this light's buffer (the first tree sees every ray).
    trees = trees_of(accelerated)
    key = (False, w.tobytes())
    assert trees and list(trees[0].buffers) == [key]
    return [part.buffers[key] for part in trees if key in part.buffers]


def test_a_cloud_of_spheres_seen_along_the_light_gets_a_parallel_buffer(monkeypatch):
    rng = np.random.default_rng(5)
    world = sphere_cloud(rng, 200)
    along = normalize(np.array([[1.0], [-1.0], [-0.5]]))[:, 0]
    looked_up = spy(monkeypatch, ParallelBuffer, "candidates")
    (buffer,) = assert_directional_shadows_match(world, rng, 3000, along)
    assert isinstance(buffer, ParallelBuffer) and np.allclose(buffer.direction, along)
    assert len(looked_up) == 2 and all(n > 3000 for n in looked_up)


def test_directional_rays_from_one_point_are_answered_without_a_parallel_buffer():
    # A parallel buffer finds cells from each ray's origin; rays that share one origin
    # (one (3, 1) column) must not use it, or every ray but the first goes unchecked.
    world = sphere_cloud(np.random.default_rng(5), 200)
    fast, brute = Aggregate(world, accelerate=True), Aggregate(world, accelerate=False)
    w = normalize(np.array([[1.0], [-1.0], [-0.5]]))[:, 0]
    o = np.array([[-20.0], [20.0], [10.0]])
    d = np.broadcast_to(w[:, None], (3, 5))
    t = np.linspace(1, 60, 5)
    expected = brute.intersect_any(ShadowBatch(o, d, 0.0, t))
    assert expected.any() and not expected.all()
    got = fast.intersect_any(ShadowBatch(o, d, 0.0, t, light_direction=w))
    assert np.array_equal(got, expected)
    per_ray = ShadowBatch(np.repeat(o, 5, axis=1), d, 0.0, t, light_direction=w)
    assert np.array_equal(fast.intersect_any(per_ray), expected)


# --------------------------------------------------------------------------------------
# Area lights (issue 14): rays from a square's sample points, one buffer at its centre
#
# An area light's shadow rays leave from its sample points, anywhere on its square; each
# accelerator builds one light buffer at the square's centre with every bounding sphere
# grown by the square's half diagonal R (``ShadowBatch.light_radius``). The claim: a ray
# from a point within R of the centre that meets a primitive, moved to the centre along
# its own direction, passes within R of where it met it, so it meets the grown sphere at
# the same distance through the cell of the same direction, and the buffer lists every
# primitive a ray from any sample point can meet.

AREA_CASES = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# Transmission coefficients of the materials of the transparent worlds.
CLEAR = (0.0, 0.3, 0.6, 1.0)
# A course-style wall: a radius-1e5 sphere whose top passes 2 below the origin.
WALL = np.hstack([1e5 * np.eye(3), [[0.0], [-1e5 - 2.0], [0.0]]])


def cloud_world(rng, spheres, triangles, *, wall=False, clear=False):
    """Spheres and ellipsoids (:func:`random_scene`: radii 0.03 to 1, within 3 of the origin),
    then ``triangles`` triangles about as big among them, and with ``wall`` the
    :data:`WALL` sphere; one opaque material, or with ``clear`` the four of :data:`CLEAR`
    drawn at random."""
    maps = random_scene(rng, spheres, 0.4, (-1.5, 0.0), (-1.0, 0.5), 0.1).reshape(-1, 3, 4)
    if wall:
        maps = np.concatenate([maps, WALL[None]])
    shapes = list(make_world(maps).shapes) if len(maps) else []
    if triangles:
        corners = (
            rng.normal(size=(triangles, 1, 3)) * 1.5 + rng.normal(size=(triangles, 3, 3)) * 0.4
        )
        shapes.append(TriangleSet(corners, np.zeros(triangles, dtype=np.intp)))
    kinds = len(CLEAR) if clear else 1
    shapes = [replace(s, material=rng.integers(0, kinds, s.count)) for s in shapes]
    zeros = np.zeros(kinds)
    materials = MaterialTable(
        tuple(f"m{k}" for k in range(kinds)),
        np.ones((kinds, 3)),
        *[zeros] * 6,
        np.array(CLEAR[:kinds]),
        zeros,
    )
    return replace(make_world(np.zeros((0, 3, 4))), shapes=tuple(shapes), materials=materials)


def random_square(rng, world, where):
    """An area light's square ``(centre (3,), u (3,), v (3,))``: tilted at random, sides
    from 0.01 to about 6, a third of them sheared (an instance's matrix may shear them).

    ``where``: ``"far"`` from the primitives, ``"amid"`` them, or ``"cuts"`` one: its
    centre inside the bounding sphere of a primitive (not a wall) or on its surface, or a
    little off the wall's top, so that the square cuts through the primitive."""
    side = 10.0 ** rng.uniform(-2, 0.8, 2)
    frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    u, v = frame[:, 0] * side[0], frame[:, 1] * side[1]
    if rng.random() < 0.3:
        v = v + rng.uniform(-0.9, 0.9) * frame[:, 0] * side[1]
    if where == "far":
        centre = normalize(rng.normal(size=(3, 1)))[:, 0] * rng.uniform(5, 12)
    elif where == "amid":
        centre = rng.normal(size=3) * 1.5
    else:
        centres, radii = bounding_spheres(world)
        small = np.flatnonzero(radii < 1e3)
        if not small.size or (rng.random() < 0.2 and len(small) < len(radii)):
            centre = np.array([*rng.normal(size=2), -2.0 + rng.uniform(-0.3, 0.3)])[[0, 2, 1]]
        else:
            k = rng.choice(small)
            off = normalize(rng.normal(size=(3, 1)))[:, 0] * radii[k] * rng.choice([0.0, 0.5, 1.0])
            centre = centres[:, k] + off
    return centre, u, v


def half_diagonal(u, v):
    """The radius round the centre of a square (or parallelogram) of edges u, v that holds it."""
    return 0.5 * float(max(np.linalg.norm(u + v), np.linalg.norm(u - v)))


def bounding_spheres(world):
    """Every primitive's bounding sphere, ``(3, P)`` centres and ``(P,)`` radii."""
    spheres = [shape.bounding_spheres() for shape in shapes_of(world)]
    return np.hstack([c for c, _ in spheres]), np.concatenate([r for _, r in spheres])


def area_segments(rng, world, centre, u, v, n):
    """``n`` shadow segments from points of the square (its corners, its edges, the cell
    centres of a grid, anywhere on it), ``(origin, direction, t_min, t_max, exclude)``:

    * a third the integrator's way, to points on the primitives (what rays from a random
      eye hit, with that primitive as ``exclude`` for half of them), ending short of the
      target (as the integrator's do), at it, or before or beyond it;
    * a third to points anywhere, ending at them;
    * a third aimed at a primitive's bounding sphere, at its centre or near its rim (grazing
      what a ray from the centre, the buffer's viewpoint, would see), ending just past the
      first hit: these fail when a sphere is grown too little, in its cone of directions
      or in the distance before which it is listed as not reached.
    """
    ab = rng.uniform(-0.5, 0.5, (2, n))
    ab[:, : n // 4] = rng.choice([-0.5, 0.5], (2, n // 4))
    ab[0, n // 4 : n // 3] = rng.choice([-0.5, 0.5], n // 3 - n // 4)
    g = int(rng.choice([2, 4, 16]))
    ab[:, n // 3 : n // 2] = area_offsets(g * g)[:, rng.integers(g * g, size=n // 2 - n // 3)]
    origin = centre[:, None] + ab[0] * u[:, None] + ab[1] * v[:, None]
    origin = origin[:, rng.permutation(n)]
    brute = Aggregate(world, accelerate=False)
    kind = np.arange(n) % 3
    # Targets on the primitives, as seen from an eye, and anywhere.
    eye = rng.normal(size=(3, 1)) * 4
    view = normalize(rng.normal(size=(3, n)) * 1.5 - eye)
    hits = brute.intersect_closest(Rays(eye, view))
    on = np.isfinite(hits.t) & (kind == 0)
    target = np.where(on, eye + np.where(on, hits.t, 0.0) * view, rng.normal(size=(3, n)) * 2.5)
    # Aimed at a sphere: its centre, or a point near its rim.
    centres, radii = bounding_spheres(world)
    k = rng.integers(len(radii), size=n)
    rim = normalize(rng.normal(size=(3, n))) * radii[k] * rng.choice([0.0, 0.9, 1.0, 1.1], n)
    target = np.where(kind == 2, centres[:, k] + rim, target)
    distance = np.linalg.norm(target - origin, axis=0)
    keep = distance > 0
    origin, target, distance, kind = origin[:, keep], target[:, keep], distance[keep], kind[keep]
    direction = (target - origin) / distance
    m = len(distance)
    first = brute.intersect_closest(Rays(origin, direction)).t
    end = np.select(
        [kind == 1, rng.random(m) < 0.4, rng.random(m) < 0.5],
        [distance, distance * (1 - 1e-9), distance],
        distance * rng.uniform(0.2, 3, m),
    )
    just_past = np.isfinite(first) & (kind == 2)
    end = np.where(just_past, first * (1 + 10.0 ** rng.uniform(-6, -2, m)), end)
    t_min = np.where(rng.random(m) < 0.5, 0.0, 1e-9 * distance)
    exclude = np.where(on[keep] & (rng.random(m) < 0.5), hits.prim[keep], NO_HIT)
    return origin, direction, t_min, end, exclude


def looks_up_buffers(part) -> bool:
    """Whether a part answers area lights' shadow rays through a light buffer."""
    if isinstance(part, Tree):
        return True
    if isinstance(part, Dense):
        return len(part.shape.ids) > 1
    assert isinstance(part, Walls)
    return part.rest is not None and len(part.rest.ids) > 1


def assert_area_shadows_match(world, segments, centre, radius, mt=None):
    """The segments as an area light's shadow rays (from its sample points, ``light_position``
    its centre, ``light_radius`` the ``radius`` round it), with and without ``exclude``,
    through every accelerator (``accelerate`` True and None) equal brute force given no
    light: ``intersect_any``, or with ``mt`` ``transmittance``. Every part that can use a
    buffer and that an unblocked ray reaches looked this light's buffer up.

    Returns ``(part kind, buffer)`` for each buffer the parts used (None where one did not
    pay), and the brute-force answers."""
    origin, direction, t_min, t_max, exclude = segments
    light = centre[:, None].astype(origin.dtype)
    key = (True, light.tobytes(), radius)
    brute = Aggregate(world, accelerate=False)
    used, answers = [], []
    for ignored in (exclude, None):
        plain = ShadowBatch(origin, direction, t_min, t_max, exclude=ignored)
        expected = brute.intersect_any(plain) if mt is None else brute.transmittance(plain, mt)
        answers.append(expected)
        for accelerate in (True, None):
            aggregate = Aggregate(world, accelerate=accelerate)
            batch = replace(plain, light_position=light, light_radius=radius)
            if mt is None:
                got, parts = aggregate.intersect_any(batch), aggregate.parts
            else:
                got, opaque = aggregate.transmittance(batch, mt), aggregate.by_opacity(mt)[0]
                parts = [] if opaque is None else opaque.parts
            np.testing.assert_array_equal(
                got, expected, err_msg=f"accelerate={accelerate}, exclude={ignored is not None}"
            )
            unblocked = (~expected if mt is None else expected > 0).any()
            for part in filter(looks_up_buffers, parts):
                assert key in part.buffers or not unblocked, f"{type(part).__name__} skipped it"
                if key in part.buffers:
                    used.append((type(part).__name__, part.buffers[key]))
    return used, answers


@AREA_CASES
@given(
    spheres=st.integers(2, 60),
    triangles=st.sampled_from([0, 3, 12, 40]),
    wall=st.booleans(),
    where=st.sampled_from(["far", "amid", "cuts"]),
    dtype=st.sampled_from([np.float64, np.float32]),
    seed=st.integers(0, 2**32 - 1),
)
def test_area_light_shadows_through_the_grown_buffer_equal_brute_force(
    spheres, triangles, wall, where, dtype, seed
):
    """Dense shapes of a few primitives and trees, spheres, ellipsoids and triangles, with
    and without a wall; squares far, amid and cutting through a primitive."""
    rng = np.random.default_rng(seed)
    world = cloud_world(rng, spheres, triangles, wall=wall)
    centre, u, v = random_square(rng, world, where)
    segments = area_segments(rng, world, centre, u, v, 600)
    world = world.astype(dtype)
    segments = tuple(np.asarray(a, dtype=dtype) if a.dtype.kind == "f" else a for a in segments)
    # In float32 the sample points round off the square: R holds them as they are (the
    # renderer's own radius is checked below, test_every_sample_point_lies_within_reach).
    held = np.linalg.norm(segments[0] - centre.astype(dtype)[:, None].astype(float), axis=0)
    assert_area_shadows_match(world, segments, centre, max(half_diagonal(u, v), held.max()))


@AREA_CASES
@given(
    spheres=st.integers(2, 40),
    triangles=st.sampled_from([0, 12]),
    where=st.sampled_from(["far", "amid", "cuts"]),
    seed=st.integers(0, 2**32 - 1),
)
def test_area_light_transmittance_through_the_grown_buffer_equals_brute_force(
    spheres, triangles, where, seed
):
    rng = np.random.default_rng(seed)
    world = cloud_world(rng, spheres, triangles, clear=True)
    centre, u, v = random_square(rng, world, where)
    segments = area_segments(rng, world, centre, u, v, 400)
    assert_area_shadows_match(world, segments, centre, half_diagonal(u, v), world.materials.mt)


def test_area_light_buffers_are_built_and_used():
    """The properties above are not vacuous: in scenes like theirs, light buffers are built
    (not just looked up) for dense shapes and for trees, and some rays are blocked, some
    not, some only dimmed."""
    built = Counter()
    answers = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        clear = seed % 4 == 0
        world = cloud_world(rng, [6, 14, 40][seed % 3], [0, 12][seed % 2], clear=clear)
        centre, u, v = random_square(rng, world, ["far", "amid", "cuts"][seed % 3])
        segments = area_segments(rng, world, centre, u, v, 300)
        mt = world.materials.mt if clear else None
        used, got = assert_area_shadows_match(world, segments, centre, half_diagonal(u, v), mt)
        answers.append(np.concatenate(got))
        for kind, buffer in used:
            built[kind] += isinstance(buffer, LightBuffer)
    answers = np.concatenate(answers).astype(float)
    assert built["Dense"] >= 4 and built["Tree"] >= 4, built
    assert (answers == 0).any() and (answers == 1).any() and ((answers > 0) & (answers < 1)).any()


# The renderer's own radius: every sample point ``lights.area`` makes lies within the
# ``reach`` it gives the shadow rays (the buffers' margins, GROW of the coordinates, absorb
# rounding far below them, as everywhere in lightbuffer.py).


@AREA_CASES
@given(
    kind=st.sampled_from(["square", "oblong", "sheared", "segment", "collinear"]),
    coordinates=st.floats(-1, 3),
    side=st.floats(-6, 1),
    samples=st.sampled_from([4, 9, 16, 256]),
    jitter=st.sampled_from(["centres", "random", "extremes"]),
    seed=st.integers(0, 2**32 - 1),
)
@example(kind="segment", coordinates=3.0, side=0.0, samples=4, jitter="extremes", seed=3)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_every_sample_point_lies_within_reach(
    dtype, kind, coordinates, side, samples, jitter, seed
):
    """Squares, oblongs, sheared ones, segments (an instance scaled to zero along one edge,
    (S 1 1 0)) and parallelograms with both edges along one line; sides from 1e-6 to 10 at
    coordinates up to 1e3; samples at the cell centres, jittered anywhere in their cells or
    to the cells' very edges (jitter 0 and just below 1): the square's corners."""
    rng = np.random.default_rng(seed)
    centre = rng.normal(size=3) * 10.0**coordinates
    frame = np.linalg.qr(rng.normal(size=(3, 3)))[0] * 10.0**side
    u, v = (
        frame[:, 0],
        {
            "square": frame[:, 1],
            "oblong": frame[:, 1] * rng.uniform(0.01, 1),
            "sheared": frame[:, 1] + rng.uniform(-0.9, 0.9) * frame[:, 0],
            "segment": np.zeros(3),
            "collinear": frame[:, 0] * rng.uniform(-1, 1),
        }[kind],
    )
    m = 7
    offsets = {
        "centres": None,
        "random": rng.random((2, samples, m)),
        "extremes": rng.choice([0.0, 1 - 2**-53], (2, samples, m)),
    }[jitter]
    points = (rng.normal(size=(3, m)) * 3).astype(dtype)
    light = area(centre, u, v, np.ones(3), 1.0, 0.0, points, samples, offsets)
    held = np.linalg.norm(samples_of(light).astype(float) - light.center.astype(float), axis=0)
    margin = GROW * max(1.0, float(np.abs(light.center).max()))
    assert held.max() <= light.reach + margin, (
        f"a sample point {held.max() - light.reach:.3g} beyond reach {light.reach:.6g} "
        f"(margin {margin:.3g})"
    )


def samples_of(light) -> np.ndarray:
    """An area light's sample points, ``(3, S)`` or ``(3, S M)`` jittered."""
    return light.position.reshape(3, -1)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_corner_sample_of_a_segment_light_sees_the_sphere_ahead_of_it(dtype):
    """A minimal case of the property above, through the shadow query: a light scaled to
    zero along one edge at about 1000 from the origin, its corner sample (jitter just below
    1), a unit sphere 2 ahead of it straight away from the centre, and a shadow ray that
    ends just past its near side. Brute force finds the sphere; so must the buffer."""
    c = np.array([966.0131, 986.0562, 805.0256])
    u = np.array([-0.9152254, 0.5706183, 1.2367555])
    points = np.zeros((3, 1), dtype=dtype)
    light = area(c, u, np.zeros(3), np.ones(3), 0.0, 0.0, points, 4, np.full((2, 4, 1), 1 - 2**-30))
    corner = int(np.argmax(np.linalg.norm(samples_of(light) - light.center, axis=0)))
    origin = samples_of(light)[:, corner : corner + 1]
    away = normalize(origin.astype(float) - light.center.astype(float))
    sphere = origin.astype(float) + 2 * away
    # and a second sphere far off, so that the dense shape has a buffer (more than one)
    world = make_world(
        np.stack([np.hstack([np.eye(3), sphere]), np.hstack([np.eye(3), np.zeros((3, 1))])]),
        dtype=dtype,
    )
    direction = normalize(sphere - origin.astype(float)).astype(dtype)
    brute = Aggregate(world, accelerate=False)
    t_hit = brute.intersect_closest(Rays(origin, direction)).t
    t_max = (t_hit + 1e-6).astype(dtype)
    expected = brute.intersect_any(ShadowBatch(origin, direction, dtype(0), t_max))
    assert expected.all()
    batch = ShadowBatch(
        origin,
        direction,
        dtype(0),
        t_max,
        light_position=light.center,
        light_radius=light.reach,
    )
    for accelerate in (None, True):
        got = Aggregate(world, accelerate=accelerate).intersect_any(batch)
        assert np.array_equal(got, expected), f"accelerate={accelerate}: the sphere was missed"

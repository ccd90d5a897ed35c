"""Tests of :mod:`raytracer.shapes.sphere_set`: the sphere kind's set and its split for rays.

* :meth:`SphereSet.shapes` splits the spheres into :class:`RoundSpheres` and
  :class:`Ellipsoids` and keeps every sphere's global id (``first_id + i``, each once), its
  material and its map;
* :func:`round_spheres` tells a rotation times a uniform scale (mirror images included)
  from every other linear map (non-uniform scales, shears), and returns the radius.

The kernels themselves are tested in ``tests/shapes/sphere/test_robustness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer import cast_rays
from raytracer.scene import transforms
from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.sphere_set import Ellipsoids, RoundSpheres, SphereSet, round_spheres
from tests.helpers import make_world

EPS = np.finfo(np.float64).eps

# --------------------------------------------------------------------------------------
# Linear maps


def rotation(angle: float, axis) -> np.ndarray:
    """The 3x3 rotation a scene's ``(R angle x y z)`` gives (with its rounding)."""
    return transforms.rotate(angle, axis)[:3, :3]


axes = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda k: np.linalg.norm(k) > 1e-3)
rotations = st.builds(rotation, st.floats(-360.0, 360.0), axes)
radii = st.floats(-4.0, 4.0).map(lambda e: 10.0**e)
# The mirror images: -I, one axis flipped, or none.
mirrors = st.sampled_from([np.eye(3), -np.eye(3), np.diag([1.0, -1.0, 1.0])])


def sphere_map(linear, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The ``(3, 4)`` world_from_object map of the unit sphere under ``linear``, moved."""
    return np.concatenate([np.asarray(linear, float), np.asarray(centre, float)[:, None]], axis=1)


def sphere_set(maps, material=None) -> SphereSet:
    """A SphereSet of ``(S, 3, 4)`` maps, inverted as the flattener inverts them."""
    (s,) = make_world(np.asarray(maps).reshape(-1, 3, 4)).shapes
    if material is not None:
        s = SphereSet(s.world_from_object, s.object_from_world, np.asarray(material, np.intp))
    return s


# --------------------------------------------------------------------------------------
# round_spheres


@settings(max_examples=300, deadline=None)
@given(rotations, radii, mirrors, st.sampled_from([np.float64, np.float32]))
def test_rotation_times_uniform_scale_is_round(r, radius, mirror, dtype):
    """``R S(r)`` (and its mirror images) is round, radius ``r``, in float64 and float32."""
    linear = (r @ mirror * radius).astype(dtype)
    is_round, found = round_spheres(linear[None])
    assert is_round.tolist() == [True]
    assert found.dtype == dtype
    assert float(found[0]) == pytest.approx(radius, rel=8 * float(np.finfo(dtype).eps))


@settings(max_examples=300, deadline=None)
@given(
    rotations,
    radii,
    st.floats(-9.0, 0.0).map(lambda e: 10.0**e),
    st.sampled_from([(0, 1), (1, 2), (2, 0), (1, 0)]),
    st.booleans(),
)
def test_shear_and_non_uniform_scale_are_not_round(r, radius, amount, pair, shear):
    """A shear ``I + s e_i e_j^T`` or a stretch ``I + s e_i e_i^T`` (``s >= 1e-9``) is not."""
    i, j = pair
    distortion = np.eye(3)
    if shear:
        distortion[i, j] = amount
    else:
        distortion[i, i] += amount
    is_round, _ = round_spheres((r @ distortion * radius)[None])
    assert is_round.tolist() == [False]


def test_round_spheres_by_hand():
    maps = np.array(
        [
            2.0 * np.eye(3),  # uniform scale
            np.diag([-3.0, -3.0, -3.0]),  # a point mirror: the same sphere
            np.diag([2.0, -2.0, 2.0]),  # a plane mirror
            rotation(30.0, (1, 2, 3)) * 0.5,
            np.diag([1.0, 2.0, 3.0]),  # an ellipsoid
            [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],  # sheared
            [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],  # axes swapped: a mirror
        ]
    )
    is_round, radius = round_spheres(maps)
    assert is_round.tolist() == [True, True, True, True, False, False, True]
    np.testing.assert_allclose(radius[is_round], [2.0, 3.0, 2.0, 0.5, 1.0], rtol=4 * EPS)
    # No spheres: nothing to split.
    assert round_spheres(np.zeros((0, 3, 3)))[0].shape == (0,)


# --------------------------------------------------------------------------------------
# SphereSet.shapes


def random_map(rng, round_: bool) -> np.ndarray:
    """A round map (rotation, uniform scale, maybe mirrored) or an ellipsoid's, moved."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    radius = 10.0 ** rng.uniform(-2, 2)
    if round_:
        linear = q * radius
    else:
        linear = q * radius * (1 + np.array([0.0, 0.5, 2.0]) * rng.uniform(0.1, 1))
    return sphere_map(linear, rng.normal(size=3) * 10)


def check_split(spheres: SphereSet, first_id: int, expected_round: np.ndarray) -> list:
    """Every property of ``spheres.shapes(first_id)``; returns the shapes."""
    shapes = spheres.shapes(first_id)
    assert all(isinstance(s, Shape) for s in shapes)
    kinds = [type(s) for s in shapes]
    # At most one shape of each, round spheres first; none for an empty set.
    assert kinds == [RoundSpheres] * bool(expected_round.any()) + [Ellipsoids] * bool(
        (~expected_round).any()
    )
    ids = np.concatenate([s.ids for s in shapes]) if shapes else np.zeros(0, np.intp)
    # Global ids first_id .. first_id + count - 1, each once, ascending within a shape.
    assert sorted(ids.tolist()) == list(range(first_id, first_id + spheres.count))
    for s in shapes:
        local = s.ids - first_id
        assert np.all(np.diff(s.ids) > 0)
        assert np.array_equal(s.material, spheres.material[local])
        assert (expected_round[local] == isinstance(s, RoundSpheres)).all()
        w = spheres.world_from_object[local]
        if isinstance(s, RoundSpheres):
            assert np.array_equal(s.center, w[:, :, 3].T)
            linear = w[:, :, :3]
            np.testing.assert_allclose(
                s.radius, np.linalg.svd(linear, compute_uv=False)[:, 0], rtol=16 * EPS
            )
        else:
            assert np.array_equal(s.world_cm.transpose(2, 0, 1), w)
            assert np.array_equal(s.object_cm.transpose(2, 0, 1), spheres.object_from_world[local])
    return shapes


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.booleans(), max_size=12),
    st.integers(0, 10_000),
    st.integers(0, 2**32 - 1),
)
def test_shapes_split_keeps_every_global_id_once(which, first_id, seed):
    """Round spheres and ellipsoids together hold ids ``first_id + i``, each once."""
    rng = np.random.default_rng(seed)
    expected = np.array(which, dtype=bool)
    maps = np.array([random_map(rng, w) for w in which]).reshape(-1, 3, 4)
    material = rng.integers(0, 5, len(which))
    spheres = sphere_set(maps, material)
    assert isinstance(spheres, ShapeSet) and spheres.count == len(which)
    check_split(spheres, first_id, expected)


def test_shapes_by_hand():
    maps = [
        sphere_map(np.diag([1.0, 2.0, 1.0]), (0, 0, 0)),  # ellipsoid
        sphere_map(np.eye(3), (3, 0, 0)),  # round
        sphere_map(-2.0 * np.eye(3), (6, 0, 0)),  # round (a mirror image)
        sphere_map([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], (9, 0, 0)),  # sheared
    ]
    spheres = sphere_set(maps, [7, 8, 9, 10])
    round_, ellipsoids = check_split(spheres, 5, np.array([False, True, True, False]))
    assert round_.ids.tolist() == [6, 7] and round_.material.tolist() == [8, 9]
    assert round_.radius.tolist() == [1.0, 2.0]
    assert ellipsoids.ids.tolist() == [5, 8] and ellipsoids.material.tolist() == [7, 10]
    # All of one kind: one shape; none: no shape.
    assert [type(s) for s in sphere_set(maps[1:3]).shapes(0)] == [RoundSpheres]
    assert [type(s) for s in sphere_set(maps[::3]).shapes(0)] == [Ellipsoids]
    empty = SphereSet(np.zeros((0, 3, 4)), np.zeros((0, 3, 4)), np.zeros(0, np.intp))
    assert empty.shapes(3) == []


def test_rays_report_the_global_id_whichever_shape_holds_the_sphere():
    """End to end: a ray at sphere i reports id i, round spheres and ellipsoids mixed."""
    kinds = [False, True, False, True, True, False]
    maps = [
        sphere_map(np.diag([0.4, 0.3, 0.2]) if not round_ else 0.3 * np.eye(3), (i, 0, -5))
        for i, round_ in enumerate(kinds)
    ]
    world = make_world(maps)
    assert [type(s) for s in world.shapes[0].shapes(0)] == [RoundSpheres, Ellipsoids]
    targets = np.array([[i, 0.0, -5.0] for i in range(len(kinds))]).T
    hits = cast_rays(world, np.zeros(3), targets)
    assert hits.prim.tolist() == list(range(len(kinds)))
    assert hits.material.tolist() == [0] * len(kinds)

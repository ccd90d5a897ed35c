"""Tests of :mod:`raytracer.shapes.mesh_set`: the mesh kind's :class:`TriangleSet`.

What the world asks of the set (its ``extent`` and ``smallest_feature``, for the float32
check; ``astype``) and the shape it hands to the aggregate (``shapes(first_id)``: one
:class:`~raytracer.shapes.mesh_set.TriangleShapes` holding ids ``first_id ..
first_id + count - 1``). The triangle kernel is tested in ``tests/shapes/mesh/test_triangles.py``.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.shapes.base import Shape, ShapeSet
from raytracer.shapes.mesh_set import TriangleSet, TriangleShapes


def triangle_set(corners, material=None, normals=None) -> TriangleSet:
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 3, 3)
    if material is None:
        material = np.zeros(len(corners), dtype=np.intp)
    return TriangleSet(corners, np.asarray(material, dtype=np.intp), normals)


# A 3-4-5 right triangle (longest edge 5), the same at 1/8 the size (0.625) far from the
# origin, and one shrunk to a point (no size: left out of the smallest feature). Every edge
# length is exact in binary.
BY_HAND = [
    [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]],
    [[10.0, -7.5, 2.0], [10.375, -7.5, 2.0], [10.0, -7.0, 2.0]],
    [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]],
]


def test_extent_and_smallest_feature_by_hand():
    mesh = triangle_set(BY_HAND)
    assert isinstance(mesh, ShapeSet) and mesh.kind == "triangle" and mesh.count == 3
    assert mesh.extent() == 10.375  # the largest |coordinate|, whatever its sign or axis
    assert triangle_set([[[0, 0, 0], [1, 0, 0], [0, -12.0, 0]]]).extent() == 12.0
    assert mesh.smallest_feature() == 0.625
    # The longest edge counts, not the shortest: the right triangle alone is 5 across.
    assert triangle_set(BY_HAND[:1]).smallest_feature() == 5.0
    # A set of nothing but points has no feature to resolve.
    assert triangle_set(BY_HAND[2:]).smallest_feature() == np.inf
    empty = triangle_set(np.zeros((0, 3, 3)))
    assert empty.count == 0 and empty.extent() == 0.0


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 20), st.integers(0, 2**32 - 1), st.floats(-3.0, 3.0))
def test_extent_and_smallest_feature_bound_the_triangles(n, seed, exponent):
    rng = np.random.default_rng(seed)
    corners = rng.normal(size=(n, 3, 3)) * 10.0**exponent + rng.normal(size=3) * 10.0**exponent
    mesh = triangle_set(corners)
    # extent: reached by some corner, and no corner goes beyond it.
    assert mesh.extent() == np.abs(corners).max()
    # smallest_feature: the least, over the triangles, of the longest edge.
    longest = [
        max(np.linalg.norm(c[1] - c[0]), np.linalg.norm(c[2] - c[1]), np.linalg.norm(c[0] - c[2]))
        for c in corners
    ]
    np.testing.assert_allclose(mesh.smallest_feature(), min(longest), rtol=1e-15)
    # Computed in float64 whatever the set's precision.
    single = mesh.astype(np.float32)
    assert single.vertices.dtype == np.float32 and single.material.dtype == np.intp
    assert isinstance(single.smallest_feature(), float)
    np.testing.assert_allclose(single.smallest_feature(), min(longest), rtol=1e-6)


def test_astype_keeps_missing_normals_missing():
    flat = triangle_set(BY_HAND).astype(np.float32)
    assert flat.vertex_normals is None
    smooth = triangle_set(BY_HAND, normals=np.ones((3, 3, 3))).astype(np.float32)
    assert smooth.vertex_normals.dtype == np.float32


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 30), st.integers(0, 10_000), st.integers(0, 2**32 - 1), st.booleans())
def test_shapes_hold_global_ids_from_first_id(n, first_id, seed, smooth):
    rng = np.random.default_rng(seed)
    corners = rng.normal(size=(n, 3, 3))
    material = rng.integers(0, 4, n)
    normals = rng.normal(size=(n, 3, 3)) if smooth else None
    mesh = triangle_set(corners, material, normals)
    (shape,) = mesh.shapes(first_id)
    assert isinstance(shape, TriangleShapes) and isinstance(shape, Shape)
    assert shape.ids.tolist() == list(range(first_id, first_id + n))
    assert np.array_equal(shape.material, material)
    assert shape.smooth == smooth
    # Triangle i of the set is local triangle i of the shape.
    for k in range(3):
        assert np.array_equal(shape.vertices[k].T, corners[:, k])

"""Tests of :mod:`raytracer.shapes.triangles`: the watertight ray-triangle kernel.

Ray-triangle intersection: hits, watertightness, degenerate cases and spawned rays, and
the kernel's :class:`~raytracer.shapes.mesh_set.TriangleShapes` (the mesh kind's
:class:`~raytracer.shapes.base.Shape`).

Properties in the spirit of pbrt-v4's ``shapes_test.cpp`` (``Triangle.Reintersect``,
``Triangle.Watertight``) and ROBUSTNESS.md HC20 / B11: hit points on the plane,
barycentrics in range, rays aimed exactly at the shared edges and vertices of closed meshes
never slip through, rays from inside a closed mesh always hit it, degenerate triangles are
never hit and never give NaN, rays spawned from a hit do not hit the triangle again.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from raytracer.core import vecmath
from raytracer.core.hits import offset_origin
from raytracer.shapes import triangles as tri
from raytracer.shapes.base import Shape
from raytracer.shapes.mesh_set import TriangleSet, TriangleShapes
from tests.helpers import octahedron, subdivide

U = np.finfo(np.float64).eps / 2
INF = np.inf

# --------------------------------------------------------------------------------------
# Helpers


def col(*vs):
    """Points as a component-major (3, N) array."""
    return np.array(vs, dtype=np.float64).reshape(-1, 3).T


def dense(corners):
    """(T, 3, 3) triangles as the three (3, T, 1) corner arrays of a dense call."""
    c = np.asarray(corners, dtype=np.float64)
    return [np.ascontiguousarray(c[:, k].T)[:, :, None] for k in range(3)]


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


def kind_of(corners, normals=None, first_id=0):
    c = np.asarray(corners, dtype=np.float64)
    return TriangleShapes.from_world(
        TriangleSet(c, np.zeros(len(c), dtype=np.intp), normals), first_id=first_id
    )


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def edges_of(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def closed_meshes(rng):
    """Closed meshes whose shared vertices are bit-identical in every triangle."""
    v, f = octahedron()
    yield "octahedron", v, f
    # Flat faces split in four: neighbours in the same plane, all coordinates exact.
    yield "octahedron split (coplanar, exact)", *subdivide(v, f, 2, project=False)
    # On the unit sphere, randomly rotated: rounded coordinates everywhere.
    sv, sf = subdivide(v, f, 2, project=True)
    yield "sphere", sv, sf
    r = random_rotation(rng)
    yield "sphere rotated and moved", sv @ r.T * 3.7 + [10.0, -2.5, 1e3], sf


def hits_any(corners, origins, directions, t_min=0.0):
    v0, v1, v2 = dense(corners)
    t = tri.intersect(v0, v1, v2, origins, directions, t_min, INF)
    return np.isfinite(t).any(axis=0), t


def naive_hits(corners, origins, directions):
    """Whether rays hit any triangle by Moller-Trumbore in float: not watertight."""
    v0 = corners[:, 0].T[:, :, None]
    e1 = (corners[:, 1] - corners[:, 0]).T[:, :, None]
    e2 = (corners[:, 2] - corners[:, 0]).T[:, :, None]
    d, s = directions[:, None, :], origins[:, None, :] - v0
    p = np.cross(d, e2, axis=0)
    q = np.cross(s, e1, axis=0)
    with np.errstate(all="ignore"):
        inv = 1 / np.sum(e1 * p, axis=0)
        u, v, t = (
            np.sum(s * p, axis=0) * inv,
            np.sum(d * q, axis=0) * inv,
            np.sum(e2 * q, axis=0) * inv,
        )
        return ((u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)).any(axis=0)


# Triangles for hypothesis: corners at a log-uniform scale around a far-flung offset.
# No subnormal or tiny coordinates: products of those underflow, which np.errstate(all="raise")
# would report (harmless gradual underflow, not a NaN source; see the kernel's notes).
coordinate = st.floats(-1.0, 1.0, allow_subnormal=False).map(lambda x: x if abs(x) > 1e-30 else 0.0)
scale = st.floats(-3.0, 3.0).map(lambda e: 10.0**e)
offset = st.floats(-4.0, 4.0).map(lambda e: 10.0**e) | st.just(0.0)


@st.composite
def triangles(draw):
    s, c = draw(scale), np.array([draw(offset) * draw(st.sampled_from([-1, 1])) for _ in range(3)])
    corners = np.array([[draw(coordinate) for _ in range(3)] for _ in range(3)]) * s + c
    a, b = corners[1] - corners[0], corners[2] - corners[0]
    # Reasonably shaped: the smallest height at least 1e-3 of the longest edge.
    longest = max(np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(corners[2] - corners[1]))
    assume(longest > 0 and np.linalg.norm(np.cross(a, b)) > 1e-3 * longest**2)
    return corners


@st.composite
def barycentric(draw, margin=1e-3):
    w = np.array([draw(st.floats(margin, 1.0)) for _ in range(3)])
    return w / w.sum()


@st.composite
def unit_vectors(draw):
    v = np.array([draw(st.floats(-1, 1, allow_subnormal=False)) for _ in range(3)])
    assume(np.linalg.norm(v) > 1e-3)
    return v / np.linalg.norm(v)


def aimed_ray(corners, b, direction, distance):
    """A ray from ``distance`` away along ``direction`` aimed at the point ``b . corners``."""
    target = b @ corners
    size = np.abs(corners - target).max()
    origin = target + direction * distance * size
    d = unit(target - origin)
    return target, origin, d


# --------------------------------------------------------------------------------------
# Basic hits, by hand


def test_straight_hit_by_hand():
    v0, v1, v2 = dense([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]])
    o = col((0, 0, 5))
    d = col((0, 0, -1), (0, 1, 0), (0, 0, 1), (1, 0, 0))
    t = tri.intersect(v0, v1, v2, o, d, 0.0, INF)
    assert t.tolist() == [[5.0, INF, INF, INF]]
    # The range is open at both ends.
    assert tri.intersect(v0, v1, v2, o, d[:, :1], 5.0, INF).tolist() == [[INF]]
    assert tri.intersect(v0, v1, v2, o, d[:, :1], 0.0, 5.0).tolist() == [[INF]]
    assert tri.intersect(v0, v1, v2, o, d[:, :1], 4.999, 5.001).tolist() == [[5.0]]


def test_both_sides_hit_and_the_normal_follows_the_winding():
    corners = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    for z, d in ((3.0, -1.0), (-3.0, 1.0)):
        o, direction = col((0.25, 0.25, z)), col((0, 0, d))
        hit, t = hits_any(corners, o, direction)
        assert hit.all() and t[0, 0] == 3.0
        s = tri.surface(*[col(c) for c in corners[0]], o, direction, t[0])
        assert s.normal[:, 0].tolist() == [0.0, 0.0, 1.0]  # counter-clockwise seen from +z
        assert s.geometric is None
        np.testing.assert_allclose(s.point[:, 0], [0.25, 0.25, 0.0], atol=1e-16)


def test_axes_take_the_largest_component_cyclically():
    d = col((0.1, -0.9, 0.2), (-0.5, 0.5, 0.5), (0, 0, -1), (0.6, 0.0, -0.6), (0, 0, 0))
    kx, ky, kz = tri.axes(d)
    assert kz.tolist() == [1, 0, 2, 0, 0]  # ties go to the first axis, as argmax
    assert kx.tolist() == [2, 1, 0, 1, 1] and ky.tolist() == [0, 2, 1, 2, 2]


# --------------------------------------------------------------------------------------
# Properties of hits


@settings(max_examples=300, deadline=None)
@given(triangles(), barycentric(), unit_vectors(), st.floats(0.01, 100.0))
def test_aimed_ray_hits_at_the_right_distance_on_the_plane(corners, b, direction, distance):
    target, origin, d = aimed_ray(corners, b, direction, distance)
    normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    cos = abs(normal @ d) / np.linalg.norm(normal)
    assume(cos > 0.05)
    v = [col(c) for c in corners]
    with np.errstate(all="raise"):
        t = tri.intersect(*v, col(origin), col(d), 0.0, INF)
        assert np.isfinite(t[0])
        s = tri.surface(*v, col(origin), col(d), t)
        bary, inside = tri.barycentrics(*v, col(origin), col(d))
    scale_v = np.abs(corners).max()
    expected = np.linalg.norm(target - origin)
    tolerance = 64 * U * (expected + np.abs(corners - target).max() + scale_v) / cos
    assert abs(t[0] - expected) <= tolerance
    # Barycentrics: in [0, 1], summing to 1, near the aimed ones.
    assert inside[0]
    assert np.all((bary >= 0) & (bary <= 1))
    assert abs(bary.sum() - 1) <= 4 * U
    # The point lies on the plane of the corners to a few ulps of their size.
    ld = np.longdouble
    n = np.cross(corners[1].astype(ld) - corners[0], corners[2].astype(ld) - corners[0])
    n = n / np.sqrt(np.sum(n * n))
    residual = abs(np.sum(n * (s.point[:, 0].astype(ld) - corners[0])))
    assert residual <= 8 * U * scale_v
    # The band covers the point's error along the normal, and is tiny.
    assert residual <= s.band[0]
    assert s.band[0] <= 1e3 * U * (scale_v + np.abs(corners - target).max())
    np.testing.assert_allclose(np.linalg.norm(s.normal[:, 0]), 1.0, rtol=4 * U)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 9), st.booleans())
def test_dense_and_pair_forms_give_identical_distances(seed, n_tri, n_ray, shared):
    rng = np.random.default_rng(seed)
    corners = rng.normal(size=(n_tri, 3, 3)) * 10.0 ** rng.uniform(-3, 3)
    origin = rng.normal(size=(3, 1)) * 5 if shared else rng.normal(size=(3, n_ray)) * 5
    # Half the rays aimed at some triangle's interior, so that there are hits to compare.
    aim = corners[rng.integers(0, n_tri, n_ray)]
    target = np.einsum("nk,nki->in", rng.dirichlet([1, 1, 1], n_ray), aim)
    d = np.where(rng.random(n_ray) < 0.5, target - origin, rng.normal(size=(3, n_ray)))
    d = unit(d)
    t_min = rng.uniform(0, 1, n_ray) * (rng.random(n_ray) < 0.3)
    t_max = np.where(rng.random(n_ray) < 0.2, rng.uniform(0, 10, n_ray), INF)

    v0, v1, v2 = dense(corners)
    all_t = tri.intersect(v0, v1, v2, origin, d, t_min, t_max)
    kind = kind_of(corners)
    assert np.array_equal(kind.intersect_all(origin, d, t_min, t_max), all_t)
    # Every (triangle, ray) pair, flattened.
    prims, rays = (
        a.ravel() for a in np.meshgrid(np.arange(n_tri), np.arange(n_ray), indexing="ij")
    )
    o_pairs = origin if shared else origin[:, rays]
    pair_t = kind.intersect_pairs(prims, o_pairs, d[:, rays], t_min[rays], t_max[rays])
    assert np.array_equal(pair_t, all_t.ravel())
    c = kind.vertices[:, :, prims]
    module_t = tri.intersect(
        c[0], c[1], c[2], np.broadcast_to(origin, (3, n_ray))[:, rays], d[:, rays],
        t_min[rays], t_max[rays],
    )  # fmt: skip
    assert np.array_equal(module_t, all_t.ravel())


# --------------------------------------------------------------------------------------
# Exact decisions at edges


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.integers(-8, 8), min_size=4, max_size=4),
    st.sampled_from([1.0, 0.5, 3.0, 1e-3, 1e5]),
    st.booleans(),
)
def test_edge_decisions_are_exact_for_the_projected_corners(abcd, size, above):
    # A ray down -z through the origin sees the corners' x and y exactly (no shear), so
    # the exact answer is the sign of the edge functions in rational arithmetic. The edge
    # p -> q passes within ~1e-32 of the origin: its two products round to the same double
    # and the edge function to exactly 0, whatever its true sign.
    a, b, c, d = abcd
    eps = 2.0**-52
    p = np.array([1 + a * eps, 1 + b * eps, 0.0]) * size
    q = -np.array([1 + c * eps, 1 + d * eps, 0.0]) * size
    r = np.array([-1.0, 1.0, 0.0]) * size * (1 if above else -1)
    origin, direction = col((0, 0, 1)), col((0, 0, -1))
    for corners in ([p, q, r], [q, p, -r]):  # two triangles sharing the edge p-q
        x = [Fraction(float(v[0])) for v in corners]
        y = [Fraction(float(v[1])) for v in corners]
        e = [x[i] * y[j] - y[i] * x[j] for i, j in ((1, 2), (2, 0), (0, 1))]
        exact_inside = all(v >= 0 for v in e) or all(v <= 0 for v in e)
        hit, _ = hits_any(np.array([corners]), origin, direction)
        assert hit[0] == exact_inside, (e, corners)
    # And between them, the two always cover the origin (watertight).
    both = np.array([[p, q, r], [q, p, -r]])
    assert hits_any(both, origin, direction)[0][0]


def test_a_ray_exactly_through_a_shared_edge_hits_both_triangles():
    square = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]], float)
    o, d = col((0.5, 0.5, 2.0)), col((0, 0, -1))
    _, t = hits_any(square, o, d)
    assert t[:, 0].tolist() == [2.0, 2.0]
    # Through the shared corner as well.
    _, t = hits_any(square, col((0, 0, 2.0)), d)
    assert t[:, 0].tolist() == [2.0, 2.0]


# --------------------------------------------------------------------------------------
# Watertightness (ROBUSTNESS.md HC20, B11)


def edge_points(v, faces, fractions):
    """Points on every edge at the given fractions (0: a vertex), computed in float."""
    e = edges_of(faces)
    a, b = v[e[:, 0]], v[e[:, 1]]
    return np.concatenate([a + s * (b - a) for s in fractions])


@pytest.mark.parametrize("case", range(4))
def test_rays_aimed_at_shared_edges_and_vertices_never_slip_through(case):
    rng = np.random.default_rng(case)
    name, v, faces = list(closed_meshes(rng))[case]
    corners = v[faces]
    centre = v.mean(axis=0)
    targets = edge_points(v, faces, (0.0, 0.5, 0.25, 1 / 3, 0.1, 0.9, *rng.uniform(size=4)))
    kind = kind_of(corners)
    inner = [centre, centre + 0.1 * rng.normal(size=3) * np.abs(v - centre).max()]
    naive_slips = 0
    for start in inner:
        d = unit((targets - start).T)
        with np.errstate(all="raise"):
            t = kind.intersect_all(col(start), d, 0.0, INF)
        slips = ~np.isfinite(t).any(axis=0)
        assert not slips.any(), f"{name}: {slips.sum()} of {slips.size} rays slipped through"
        # The rays are hard ones: a naive test lets some of them through.
        naive_slips += (~naive_hits(corners, col(start), d)).sum()
    # From outside, aimed through the edge points at the centre.
    assert naive_slips > 0
    outside = targets + 3 * (targets - centre)
    d = unit((centre - outside).T)
    t = kind.intersect_all(outside.T, d, 0.0, INF)
    assert np.isfinite(t).any(axis=0).all(), name
    # And through the pairs form, which the BVH uses.
    m = d.shape[1]
    prims, rays = (
        a.ravel() for a in np.meshgrid(np.arange(len(faces)), np.arange(m), indexing="ij")
    )
    pair_t = kind.intersect_pairs(prims, outside.T[:, rays], d[:, rays], 0.0, INF)
    assert np.isfinite(pair_t.reshape(len(faces), m)).any(axis=0).all(), name


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rays_from_inside_a_closed_mesh_always_hit_it(seed):
    rng = np.random.default_rng(seed)
    v, faces = subdivide(*octahedron(), 2, project=True)
    v = v @ random_rotation(rng).T * 10.0 ** rng.uniform(-3, 3) + rng.normal(size=3) * 100
    corners = v[faces]
    kind = kind_of(corners)
    # Origins anywhere inside the inscribed sphere (the nearest face plane's distance).
    centre = v.mean(axis=0)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inradius = np.abs(np.sum(normals * (corners[:, 0] - centre), axis=1)).min()
    n = 2000
    origins = centre[:, None] + unit(rng.normal(size=(3, n))) * rng.uniform(0, 0.99, n) * inradius
    d = unit(rng.normal(size=(3, n)))
    t = kind.intersect_all(origins, d, 0.0, INF)
    hits = np.isfinite(t).sum(axis=0)
    assert np.all(hits >= 1)
    # The mesh is convex: a ray from inside leaves it once (at an edge or a vertex, through
    # the two to six triangles that meet there).
    assert np.all(hits <= 6)


# --------------------------------------------------------------------------------------
# Degenerate triangles and rays


def degenerate_triangles(rng):
    p = rng.normal(size=3) * 3
    q = rng.normal(size=3) * 3
    yield np.array([p, p, p])  # one point
    yield np.array([p, q, p])  # a repeated corner
    yield np.array([p, p, q])
    yield np.array([p, q, q])
    # Exactly collinear: small integers times a power of two, so all arithmetic is exact.
    step = 2.0 ** int(rng.integers(-20, 20))
    a = rng.integers(-50, 50, size=3) * step
    b = rng.integers(-50, 50, size=3) * step
    m = int(rng.integers(-5, 6))
    yield np.array([a, a + b, a + m * b])
    yield np.array([a, a + m * b, a + b])
    yield np.zeros((3, 3))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_degenerate_triangles_are_never_hit_and_give_no_nan(seed):
    rng = np.random.default_rng(seed)
    corners = np.array(list(degenerate_triangles(rng)))
    kind = kind_of(corners)
    assert kind.degenerate.all()
    # Rays aimed at their corners and midpoints, from everywhere, plus random ones.
    targets = np.concatenate([corners.reshape(-1, 3), corners.mean(axis=1)])
    origins = targets + unit(rng.normal(size=(len(targets), 3)).T).T * rng.uniform(0.1, 10)
    d = unit((targets - origins).T)
    with np.errstate(all="raise"):
        hit, _ = hits_any(corners, origins.T, d)
        assert not hit.any()
        assert not np.isfinite(kind.intersect_all(origins.T, d, 0.0, INF)).any()
        # surface() on them anyway: finite, a zero normal, the centroid.
        k = np.arange(len(corners))
        for ray in range(3):
            s = kind.surface(k, col(origins[ray]), d[:, [ray]].repeat(len(k), 1), np.ones(len(k)))
            assert np.isfinite(s.point).all() and np.isfinite(s.band).all()
            assert np.isfinite(s.normal).all() and not s.normal.any()


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-1e3, 1e3))
def test_nearly_degenerate_triangles_never_give_nan(seed, s):
    rng = np.random.default_rng(seed)
    p, q = rng.normal(size=(2, 3)) * 10.0 ** rng.uniform(-5, 5, size=(2, 1))
    corners = np.array([[p, q, p + s * (q - p)], [p, q, p + 1e-300 * q], [p, q, q * (1 + U)]])
    origins = rng.normal(size=(3, 50)) * np.abs(corners).max() * 2
    targets = corners[rng.integers(0, 3, 50), rng.integers(0, 3, 50)]
    d = unit(targets.T - origins)
    with np.errstate(all="raise"):
        _, t = hits_any(corners, origins, d)
        assert not np.isnan(t).any()
        k = rng.integers(0, 3, 50)
        v = corners[k].transpose(1, 2, 0)
        s = tri.surface(v[0], v[1], v[2], origins, d, np.ones(50))
    assert np.isfinite(s.point).all() and np.isfinite(s.normal).all()
    assert np.isfinite(s.band).all()


def test_zero_directions_never_hit():
    corners = np.array([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]], float)
    with np.errstate(all="raise"):
        hit, t = hits_any(corners, col((0, 0, 0), (0, 0, 1)), np.zeros((3, 2)))
    assert not hit.any() and not np.isnan(t).any()


def test_degenerate_flags():
    z, x, y = col((0, 0, 0)), col((1, 0, 0)), col((0, 1, 0))
    assert tri.degenerate(z, x, y).tolist() == [False]
    assert tri.degenerate(z, x, 3 * x).tolist() == [True]
    assert tri.degenerate(x, x, y).tolist() == [True]
    assert tri.degenerate(z, x, col((np.nan, 0, 1))).tolist() == [True]
    assert tri.degenerate(z, x, col((np.inf, 0, 1))).tolist() == [True]
    # Thin but real: the cross product is exact, the normal well defined.
    assert tri.degenerate(z, x, col((0.5, 1e-20, 0))).tolist() == [False]


# --------------------------------------------------------------------------------------
# Spawned rays (pbrt-v4 Triangle.Reintersect)


@settings(max_examples=200, deadline=None)
@given(triangles(), barycentric(1e-6), unit_vectors(), st.floats(0.01, 100.0), st.integers(0, 99))
def test_spawned_rays_do_not_hit_the_triangle_again(corners, b, direction, distance, seed):
    _, origin, d = aimed_ray(corners, b, direction, distance)
    v = [col(c) for c in corners]
    t = tri.intersect(*v, col(origin), col(d), 0.0, INF)
    assume(np.isfinite(t[0]))
    s = tri.surface(*v, col(origin), col(d), t)
    # The side the ray came from; spawned rays leave on it.
    facing = s.normal * np.where(vecmath.dot(s.normal, col(d)) > 0, -1.0, 1.0)
    rng = np.random.default_rng(seed)
    n = 200
    out = unit(rng.normal(size=(3, n)))
    out *= np.where(vecmath.dot(out, facing) < 0, -1.0, 1.0)
    # Also towards random points of the half-space, and grazing ones.
    to_points = unit(rng.normal(size=(3, n)) * np.abs(corners).max() + facing - s.point)
    to_points *= np.where(vecmath.dot(to_points, facing) < 0, -1.0, 1.0)
    graze = unit(out - vecmath.dot(out, facing) * facing * (1 - 1e-9))
    with np.errstate(all="raise"):
        for dirs in (out, to_points, graze):
            # Each ray's origin on the side it leaves to (the outward normal is given: the
            # side comes from the direction), which is the side the incoming ray came from.
            start = offset_origin(s.point, s.normal, s.band, dirs)
            assert np.array_equal(start, np.broadcast_to(s.point + s.band * facing, start.shape))
            # Not even with t_min = 0: the offset and the t > delta_t test suffice.
            t_again = tri.intersect(*v, start, dirs, 0.0, INF)
            assert not np.isfinite(t_again).any()


def test_a_spawned_ray_still_sees_a_neighbour_in_a_crease():
    # Two triangles at a right-angled (concave) crease: a ray leaving one near the crease
    # towards the other must hit it: the band is small, not a blanket epsilon.
    floor = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    wall = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    o, d = col((0.001, 0.2, 5.0)), col((0, 0, -1))
    s = tri.surface(*[col(c) for c in floor], o, d, np.array([5.0]))
    towards = col(unit([-1.0, 0.0, 0.01]))
    start = offset_origin(s.point, s.normal, s.band, towards)
    t = tri.intersect(*[col(c) for c in wall], start, towards, s.band, INF)
    assert np.isfinite(t[0])
    assert t[0] == pytest.approx(0.001 * np.sqrt(1 + 1e-4), rel=1e-9)


# --------------------------------------------------------------------------------------
# Smooth shading


def test_smooth_normals_interpolate_and_fall_back():
    corners = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    v = [col(c) for c in corners[0]]
    o, d = col((0.25, 0.25, 1.0)), col((0, 0, -1))
    tilted = unit([0.0, 1.0, 1.0])
    n = np.repeat(tilted[None, :, None], 3, axis=0)  # (corner, component, ray): all alike
    s = tri.surface(*v, o, d, np.array([1.0]), n)
    np.testing.assert_allclose(s.normal[:, 0], tilted, rtol=1e-15)
    assert s.geometric[:, 0].tolist() == [0.0, 0.0, 1.0]
    # Corner normals pointing the other way: the geometric normal follows them.
    s = tri.surface(*v, o, d, np.array([1.0]), -n)
    assert s.geometric[:, 0].tolist() == [0.0, 0.0, -1.0]
    # Interpolated to zero: the geometric normal shades.
    zero = np.zeros((3, 3, 1))
    s = tri.surface(*v, o, d, np.array([1.0]), zero)
    assert s.normal[:, 0].tolist() == [0.0, 0.0, 1.0]
    # Barycentric weights: at b = (0.5, 0.25, 0.25) with corner normals x, y, z.
    corner_n = np.eye(3)[:, :, None]
    s = tri.surface(*v, o, d, np.array([1.0]), corner_n)
    np.testing.assert_allclose(s.normal[:, 0], unit([0.5, 0.25, 0.25]).ravel(), rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=0), 1.0, rtol=1e-15)


# --------------------------------------------------------------------------------------
# The Shape the mesh kind hands to the aggregate


def test_kind_protocol():
    rng = np.random.default_rng(3)
    corners = rng.normal(size=(20, 3, 3))
    normals = rng.normal(size=(20, 3, 3))
    kind = kind_of(corners, normals, first_id=7)
    assert isinstance(kind, Shape)
    assert kind.ids.tolist() == list(range(7, 27)) and kind.smooth
    assert not kind_of(corners).smooth
    lo, hi = kind.bounds()
    assert lo.shape == (20, 3)
    assert np.array_equal(lo, corners.min(axis=1)) and np.array_equal(hi, corners.max(axis=1))
    assert np.array_equal(kind.v1, corners[:, 1].T)
    part = kind.select(np.array([3, 5]))
    assert part.ids.tolist() == [10, 12]
    assert np.array_equal(part.vertices, kind.vertices[:, :, [3, 5]])
    assert np.array_equal(part.normals, kind.normals[:, :, [3, 5]])
    # surface() through the kind is the module's surface on the gathered corners.
    target = corners[[3, 5]].mean(axis=1).T
    o = target + 5.0
    d = unit(target - o)
    t = part.intersect_pairs(np.array([0, 1]), o, d, 0.0, INF)
    s = part.surface(np.array([0, 1]), o, d, t)
    c = corners[[3, 5]].transpose(1, 2, 0)
    ref = tri.surface(c[0], c[1], c[2], o, d, t, normals[[3, 5]].transpose(1, 2, 0))
    assert np.array_equal(s.point, ref.point) and np.array_equal(s.normal, ref.normal)
    assert np.array_equal(s.band, ref.band) and np.array_equal(s.geometric, ref.geometric)


def test_float32_kind_works_and_stays_float32():
    corners = np.array([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]], np.float32)
    kind = TriangleShapes.from_world(TriangleSet(corners, np.zeros(1, dtype=np.intp)), 0)
    o, d = np.array([[0], [0], [5]], np.float32), np.array([[0], [0], [-1]], np.float32)
    t = kind.intersect_all(o, d, np.float32(0), np.float32(np.inf))
    assert t.dtype == np.float32 and t[0, 0] == 5
    s = kind.surface(np.array([0]), o, d, t[0])
    assert s.point.dtype == np.float32 and s.band.dtype == np.float32


def test_mixed_precision_computes_in_the_wider_one_in_every_form():
    rng = np.random.default_rng(11)
    corners = rng.normal(size=(6, 3, 3)).astype(np.float32)
    kind = TriangleShapes.from_world(TriangleSet(corners, np.zeros(6, dtype=np.intp)), 0)
    target = corners.astype(np.float64).mean(axis=1).T  # (3, 6)
    origin = target + rng.normal(size=(3, 6)) * 3
    d = unit(target - origin)
    dense_t = kind.intersect_all(origin, d, 0.0, INF)
    assert dense_t.dtype == np.float64 and np.isfinite(np.diag(dense_t)).all()
    prims, rays = (a.ravel() for a in np.meshgrid(np.arange(6), np.arange(6), indexing="ij"))
    pair_t = kind.intersect_pairs(prims, origin[:, rays], d[:, rays], 0.0, INF)
    assert np.array_equal(pair_t, dense_t.ravel())


def test_t_range_must_broadcast_to_the_rays():
    v0, v1, v2 = dense([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]])
    with pytest.raises(ValueError, match="broadcast"):
        tri.intersect(v0, v1, v2, col((0, 0, 5)), col((0, 0, -1)), np.zeros(3), INF)

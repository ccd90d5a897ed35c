"""A bounding volume hierarchy, built and traversed with whole-array operations.

Brute force costs rays x primitives. The BVH here replaces most primitive tests
by box tests, all vectorised, so that Python only loops over tree levels:

1. **Traversal** (:func:`traverse`) goes breadth first, one tree level per step,
   over ``(packet, node)`` and ``(ray, node)`` pairs. Consecutive rays of a batch
   are spatially coherent (camera rays come in pixel blocks, and compaction
   keeps their order), so runs of ``PACKET_SIZES[0]`` rays whose directions agree
   travel together as a packet, bounded by the box of their origins and the
   interval of their inverse directions and slab-tested with interval arithmetic
   (Boulos et al., "Interval arithmetic for ray packets"); other rays go alone.
   At a leaf a packet is split into its rays, each slab-tested on its own. The
   result is every ``(ray, leaf)`` pair whose box the ray's segment meets.
2. **Leaves** are then tested as flat ``(ray, primitive)`` lists by the caller
   (:class:`raytracer.intersect.Geometry`), nearest-entered leaves first.

The build uses the binned surface area heuristic (SAH), with leaves of at most
``leaf_size`` primitives.

Every box test is conservative: boxes are grown by a few ulps, ``t_far`` by
pbrt's ``1 + 2 gamma_3``, and an axis on which a packet's directions change sign
constrains nothing. A box test can only admit extra rays, never lose one, so the
image is the same as brute force: the same primitive tests decide every hit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

LEAF_SIZE = 8


@dataclass(frozen=True)
class BVH:
    """A binary BVH in flat arrays; node 0 is the root.

    Attributes
    ----------
    lo, hi : (K, 3) float
        Node boxes.
    child : (K,) intp
        Index of the first of two adjacent children; -1 marks a leaf.
    start, count : (K,) intp
        For a leaf, its primitives are ``order[start:start + count]``.
    order : (P,) intp
        Primitive ids, leaf by leaf.
    lo_t, hi_t : (3, K) float
        The node boxes again, component-major, for fast gathers.
    leaf_prims : (K, leaf_size) intp
        A leaf's primitive ids, padded with -1 (all -1 for inner nodes).
    """

    lo: NDArray
    hi: NDArray
    child: NDArray
    start: NDArray
    count: NDArray
    order: NDArray
    lo_t: NDArray
    hi_t: NDArray
    leaf_prims: NDArray

    @property
    def leaves(self) -> NDArray:
        """Node ids of the leaves."""
        return np.flatnonzero(self.child < 0)


def build(lo: NDArray, hi: NDArray, *, leaf_size: int = LEAF_SIZE) -> BVH:
    """Build a BVH over primitive boxes with the binned surface area heuristic.

    Parameters
    ----------
    lo, hi : (P, 3) float
        Primitive bounding boxes.
    leaf_size : int
        The most primitives a leaf may hold.

    Returns
    -------
    BVH

    Notes
    -----
    At every node the primitives' centroids are sorted into ``SAH_BINS`` bins per
    axis, and the split between bins that minimises
    ``area(L) N_L + area(R) N_R`` (the expected number of primitive tests of a ray
    that enters the node, up to a constant) is taken (pbrt-v4 section 7.3), as
    long as it is cheaper than testing all of the node's primitives; a node with
    more than ``leaf_size`` primitives is always split. A node whose centroids all
    coincide is split at its middle. A primitive much larger than its neighbours
    (the course's radius-1e5 walls) so ends in a leaf of its own, and does not
    drag small ones into every ray's tests.

    The tree is built a level at a time, every node of a level in the same array
    operations, so Python loops over levels, not nodes (6320 triangles: 14 ms).

    Examples
    --------
    >>> lo = np.arange(20.0)[:, None] * [1, 0, 0]
    >>> tree = build(lo, lo + 0.5, leaf_size=4)
    >>> int(tree.count[tree.leaves].sum()), bool(np.all(tree.count[tree.leaves] <= 4))
    (20, True)
    """
    n = len(lo)
    centroid = 0.5 * (lo + hi)
    # Per node, filled in as levels are processed (node 0 is the root).
    n_lo, n_hi, n_child, n_start, n_count = [], [], [], [], []
    order_parts = []  # the leaves' primitives, leaf by leaf
    placed = 0
    # The current level: its node ids and, concatenated, their primitives.
    level_ids = np.array([0])
    prims = np.arange(n)
    counts = np.array([n])
    next_id = 1
    while level_ids.size:
        k = len(level_ids)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        node_lo = np.minimum.reduceat(lo[prims], starts)
        node_hi = np.maximum.reduceat(hi[prims], starts)
        side, splittable = _sah_sides(
            lo[prims], hi[prims], centroid[prims], starts, counts, node_lo, node_hi, leaf_size
        )
        # Record this level's nodes.
        first_child = np.full(k, -1, dtype=np.intp)
        first_child[splittable] = next_id + 2 * np.arange(int(splittable.sum()))
        next_id += 2 * int(splittable.sum())
        leaf_start = np.full(k, -1, dtype=np.intp)
        is_leaf = ~splittable
        if is_leaf.any():
            leaf_start[is_leaf] = placed + np.concatenate([[0], np.cumsum(counts[is_leaf])[:-1]])
            placed += int(counts[is_leaf].sum())
            # The leaves' primitives, ids ascending within each leaf: ties between
            # equal hit distances then go to the lowest id, as in brute force.
            in_leaf = is_leaf[np.repeat(np.arange(k), counts)]
            key = np.repeat(np.arange(k), counts)[in_leaf] * (n + 1) + prims[in_leaf]
            order_parts.append(np.sort(key) % (n + 1))
        n_lo.append(node_lo)
        n_hi.append(node_hi)
        n_child.append(first_child)
        n_start.append(leaf_start)
        n_count.append(counts)
        # The next level: children of the split nodes, left ones first.
        node_of = np.repeat(np.arange(k), counts)
        child_of = first_child[node_of] + (~side)
        keep = splittable[node_of]
        order = np.argsort(child_of[keep], kind="stable")
        prims = prims[keep][order]
        children, counts = np.unique(child_of[keep], return_counts=True)
        level_ids = children

    # Levels were appended in id order (children get ids in level order).
    tree_lo, tree_hi = _grow(np.concatenate(n_lo), np.concatenate(n_hi))
    child = np.concatenate(n_child)
    start = np.concatenate(n_start)
    count = np.concatenate(n_count)
    order = np.concatenate(order_parts) if order_parts else np.zeros(0, dtype=np.intp)
    leaf_prims = np.full((len(child), leaf_size), -1, dtype=np.intp)
    leaves = np.flatnonzero(child < 0)
    slot = _ranges(np.zeros(len(leaves), dtype=np.intp), count[leaves])
    leaf_prims[np.repeat(leaves, count[leaves]), slot] = order[
        _ranges(start[leaves], count[leaves])
    ]
    return BVH(
        lo=tree_lo,
        hi=tree_hi,
        child=child,
        start=start,
        count=count,
        order=order,
        lo_t=np.ascontiguousarray(tree_lo.T),
        hi_t=np.ascontiguousarray(tree_hi.T),
        leaf_prims=leaf_prims,
    )


SAH_BINS = 16
MIN_LEAF = 4
# What visiting a node costs, in units of one primitive test: a node visit (two
# box tests of a pair) costs about one pair test of a sphere or triangle; 2 and 4
# were slower on every course scene measured.
SAH_TRAVERSAL_COST = 1.0


def _sah_sides(lo, hi, centroid, starts, counts, node_lo, node_hi, leaf_size):
    """The best SAH split of every node of a level at once.

    Parameters
    ----------
    lo, hi, centroid : (M, 3) float
        The level's primitives, node after node.
    starts, counts : (K,) intp
        Where each node's primitives begin in those arrays, and how many.
    node_lo, node_hi : (K, 3) float
        The nodes' boxes.
    leaf_size : int

    Returns
    -------
    left : (M,) bool
        For each primitive, whether it goes to its node's left child.
    split : (K,) bool
        Which nodes are split (the others become leaves).
    """
    k, m = len(counts), len(lo)
    node_of = np.repeat(np.arange(k), counts)
    c_lo = np.minimum.reduceat(centroid, starts)
    c_hi = np.maximum.reduceat(centroid, starts)
    extent = c_hi - c_lo
    best_cost = np.full(k, np.inf)
    best_axis = np.zeros(k, dtype=np.intp)
    best_plane = np.zeros(k, dtype=np.intp)
    bins_of = np.zeros((3, m), dtype=np.intp)
    for axis in range(3):
        width = extent[:, axis]
        scale = np.divide(SAH_BINS, width, out=np.zeros(k), where=width > 0)
        bins = ((centroid[:, axis] - c_lo[node_of, axis]) * scale[node_of]).astype(np.intp)
        bins = np.minimum(bins, SAH_BINS - 1)
        bins_of[axis] = bins
        key = node_of * SAH_BINS + bins
        b_count = np.bincount(key, minlength=k * SAH_BINS).reshape(k, SAH_BINS)
        b_lo = np.full((k * SAH_BINS, 3), np.inf)
        b_hi = np.full((k * SAH_BINS, 3), -np.inf)
        np.minimum.at(b_lo, key, lo)
        np.maximum.at(b_hi, key, hi)
        b_lo, b_hi = b_lo.reshape(k, SAH_BINS, 3), b_hi.reshape(k, SAH_BINS, 3)
        # Counts and boxes left of each of the SAH_BINS - 1 planes, and right of them.
        left_n = np.cumsum(b_count, axis=1)[:, :-1]
        right_n = counts[:, None] - left_n
        left_area = box_area(
            np.minimum.accumulate(b_lo, axis=1)[:, :-1], np.maximum.accumulate(b_hi, axis=1)[:, :-1]
        )
        right_area = box_area(
            np.minimum.accumulate(b_lo[:, ::-1], axis=1)[:, ::-1][:, 1:],
            np.maximum.accumulate(b_hi[:, ::-1], axis=1)[:, ::-1][:, 1:],
        )
        both = (left_n > 0) & (right_n > 0)  # an empty side has an infinite "area"
        cost = np.full(left_n.shape, np.inf)
        cost[both] = left_area[both] * left_n[both] + right_area[both] * right_n[both]
        plane = np.argmin(cost, axis=1)
        cost = cost[np.arange(k), plane]
        better = (cost < best_cost) & (width > 0)
        best_cost[better], best_axis[better], best_plane[better] = (
            cost[better],
            axis,
            plane[better],
        )
    # Split while the two children cost less than testing everything here, and
    # always when a leaf could not hold everything.
    area = box_area(node_lo, node_hi)
    split_cost = np.full(k, np.inf)
    positive = area > 0
    split_cost[positive] = SAH_TRAVERSAL_COST + best_cost[positive] / area[positive]
    split = ((counts > leaf_size) | (split_cost < counts)) & (counts > 1)
    left = bins_of[best_axis[node_of], np.arange(m)] <= best_plane[node_of]
    # Every centroid in one place (no plane separates them): halve the list.
    stuck = split & ~np.isfinite(best_cost)
    if stuck.any():
        rank = np.arange(m) - starts[node_of]
        halve = stuck[node_of]
        left[halve] = rank[halve] < (counts[node_of[halve]] // 2)
    return left, split


def box_area(lo: NDArray, hi: NDArray) -> NDArray:
    """Surface areas of boxes (half of it: the constant factor does not matter)."""
    e = np.maximum(hi - lo, 0)
    return e[..., 0] * e[..., 1] + e[..., 1] * e[..., 2] + e[..., 2] * e[..., 0]


def _grow(lo: NDArray, hi: NDArray) -> tuple[NDArray, NDArray]:
    """Grow boxes by 4 ulps of their largest coordinate, so rounding never shrinks them."""
    pad = 4 * np.spacing(np.maximum(np.abs(lo), np.abs(hi)).max(axis=1, keepdims=True))
    return lo - pad, hi + pad


# --------------------------------------------------------------------------------------
# Traversal


def safe_inverse(directions: NDArray) -> NDArray:
    """``1 / d`` per component, with zeros replaced by a tiny number of the same sign.

    Slab tests divide by direction components; a zero one would give
    ``0 * inf = NaN`` for an origin on a slab plane (ROBUSTNESS.md HC11). The floor
    ``2^(-maxexp/3)`` keeps ``(box - origin) / d`` finite for any coordinate below
    ``2^(2 maxexp / 3)`` (1e205 in float64). Components at the floor (zeros, of
    either sign, and anything smaller) are *parallel* to their slabs, and the
    slab tests below treat them exactly: such a ray is inside the slab at every
    ``t`` if its origin is (a ray running in a box face included), and never if not.
    """
    finfo = np.finfo(directions.dtype)
    floor = directions.dtype.type(2.0 ** -(finfo.maxexp // 3))
    return 1.0 / np.copysign(np.maximum(np.abs(directions), floor), directions)


def _parallel(inverse: NDArray) -> NDArray:
    """Where :func:`safe_inverse` met a zero (or smaller than its floor) component."""
    finfo = np.finfo(inverse.dtype)
    return np.abs(inverse) >= inverse.dtype.type(2.0 ** (finfo.maxexp // 3))


@dataclass(frozen=True)
class Pairs:
    """Which rays may hit which leaves: one ``(ray, leaf)`` pair per row.

    Attributes
    ----------
    ray : (P,) intp
        Index of the ray in its batch.
    leaf : (P,) intp
        Node id of the leaf.
    enter : (P,) float
        Where the ray enters the leaf's box (at least its ``t_min``).
    """

    ray: NDArray
    leaf: NDArray
    enter: NDArray


# Rays travel in packets of 32 consecutive rays while the packet is coherent:
# at the root, every direction component must vary by at most COHERENT_SPREAD
# across it (camera rays of a pixel block, shadow rays towards one light), else
# its rays start on their own (mirror bounces off curved surfaces); further down,
# a packet whose beam is much wider than the node it has reached goes on as
# single rays, since its box tests would then admit rays the node's children
# exclude. Measured over the course scenes, 32 beat 64, and a middle size of 8
# cost more in bookkeeping than it saved.
PACKET_SIZES = (32, 1)
COHERENT_SPREAD = 0.2
# A packet is wide once its beam is this many times its node's size (measured: 1
# split too eagerly for camera rays, 16 too late for shadow rays).
SPLIT_FACTOR = 4.0


def traverse(
    bvh: BVH,
    origins: NDArray,
    inverse: NDArray,
    t_min: NDArray,
    t_max: NDArray,
    *,
    packet_sizes: tuple[int, ...] = PACKET_SIZES,
    coherent_spread: float = COHERENT_SPREAD,
) -> Pairs:
    """Find every (ray, leaf) pair whose box the ray's segment meets.

    Breadth first over ``(packet, node)`` pairs of every packet size (the last
    size, 1, being single rays), one level of the tree per step. A packet that
    reaches a leaf is expanded into its rays, and each is slab-tested against the
    leaf's box on its own, so the result is exact per ray (and conservative).

    Parameters
    ----------
    bvh : BVH
    origins : (3, N) or (3, 1) float
    inverse : (3, N) float
        :func:`safe_inverse` of the directions.
    t_min, t_max : (N,) float
        The ray segments.
    packet_sizes : tuple of int
        Packet sizes, each a multiple of the next, ending with 1.
    coherent_spread : float
        Largest spread of a unit direction component within a coherent packet.

    Returns
    -------
    Pairs
    """
    n = inverse.shape[1]
    rays = _RayBounds(origins, inverse, t_min, t_max)
    bounds = [_PacketBounds.of(rays, size) for size in packet_sizes[:-1]] + [rays]
    # Incoherent top-level packets start as single rays.
    top = bounds[0]
    loose = np.flatnonzero(top.spread > coherent_spread)
    starts = loose * packet_sizes[0]
    single = _ranges(starts, np.minimum(packet_sizes[0], n - starts))
    fronts = [np.flatnonzero(top.spread <= coherent_spread)]
    fronts += [np.zeros(0, dtype=np.intp)] * (len(packet_sizes) - 2) + [single]
    nodes = [np.zeros(len(ids), dtype=np.intp) for ids in fronts]
    node_size = (bvh.hi - bvh.lo).max(axis=1)
    found = []  # (packet size index, ids, leaf, enter)
    while any(len(ids) for ids in fronts):
        next_fronts = [[] for _ in packet_sizes]
        next_nodes = [[] for _ in packet_sizes]
        for level, (ids, node) in enumerate(zip(fronts, nodes, strict=True)):
            if not ids.size:
                continue
            enter, hit = bounds[level].slab(bvh, ids, node)
            ids, node, enter = ids[hit], node[hit], enter[hit]
            first_child = bvh.child[node]
            leaf = first_child < 0
            found.append((level, ids[leaf], node[leaf], enter[leaf]))
            ids, first_child, node = ids[~leaf], first_child[~leaf], node[~leaf]
            enter = enter[~leaf]
            keep = np.ones(len(ids), dtype=bool)
            if level + 1 < len(packet_sizes):
                # Packets wider than the node they are in go on as smaller ones: the
                # beam is as wide as its origins plus its directions' spread times
                # how far it has come.
                b = bounds[level]
                width = b.extent.take(ids) + b.spread.take(ids) * np.maximum(enter, 0)
                wide = width > node_size.take(node) * SPLIT_FACTOR
                keep = ~wide
                ratio = packet_sizes[level] // packet_sizes[level + 1]
                sub = (ids[wide][:, None] * ratio + np.arange(ratio)).ravel()
                sub_child = np.repeat(first_child[wide], ratio)
                real = sub < bounds[level + 1].count  # the last packet may be short
                sub, sub_child = sub[real], sub_child[real]
                next_fronts[level + 1].append(np.repeat(sub, 2))
                next_nodes[level + 1].append((sub_child[:, None] + [0, 1]).ravel())
            next_fronts[level].append(np.repeat(ids[keep], 2))
            next_nodes[level].append((first_child[keep][:, None] + [0, 1]).ravel())
        fronts = [_cat(parts) for parts in next_fronts]
        nodes = [_cat(parts) for parts in next_nodes]

    out = []
    for level, ids, node, enter in found:
        size = packet_sizes[level]
        if size == 1:
            out.append((ids, node, enter))
            continue
        # Packets that reached a leaf: one pair per ray, each slab-tested on its own.
        start = ids * size
        lengths = np.minimum(size, n - start)
        ray = _ranges(start, lengths)
        node = np.repeat(node, lengths)
        enter, hit = rays.slab(bvh, ray, node)
        out.append((ray[hit], node[hit], enter[hit]))
    if not out:
        empty = np.zeros(0, dtype=np.intp)
        return Pairs(empty, empty, np.zeros(0, dtype=inverse.dtype))
    ray, leaf, enter = (np.concatenate(parts) for parts in zip(*out, strict=True))
    return Pairs(ray, leaf, enter)


def _cat(parts: list) -> NDArray:
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.intp)


def _ranges(starts: NDArray, lengths: NDArray) -> NDArray:
    """The concatenation of ``arange(s, s + l)`` for each start and length.

    Examples
    --------
    >>> _ranges(np.array([0, 10]), np.array([2, 3])).tolist()
    [0, 1, 10, 11, 12]
    """
    return np.repeat(starts - (np.cumsum(lengths) - lengths), lengths) + np.arange(lengths.sum())


class _RayBounds:
    """Single rays as the smallest packets: exact slab tests, one ray per pair."""

    def __init__(self, origins, inverse, t_min, t_max) -> None:
        self.shared = origins.shape[1] == 1
        self.origins = origins
        self.inverse = inverse
        self.t_min = np.broadcast_to(t_min, inverse.shape[1:])
        self.t_max = np.broadcast_to(t_max, inverse.shape[1:])
        self.count = inverse.shape[1]
        # Which rays run parallel to which slabs (None: none does, the common
        # case, which then costs nothing extra).
        parallel = _parallel(inverse)
        self.parallel = parallel if parallel.any() else None

    def slab(self, bvh: BVH, ray: NDArray, node: NDArray) -> tuple[NDArray, NDArray]:
        """Slab test of rays against node boxes: (entry, hit), one per pair.

        All three axes at once, as ``(3, P)`` arrays: a third of the NumPy calls
        of an axis-by-axis loop, which is what the cost is at the tree's deep,
        narrow levels.
        """
        lo, hi = bvh.lo_t.take(node, axis=1), bvh.hi_t.take(node, axis=1)
        o = self.origins if self.shared else self.origins.take(ray, axis=1)
        inverse = self.inverse.take(ray, axis=1)
        t0 = (lo - o) * inverse
        t1 = (hi - o) * inverse
        near, far = np.minimum(t0, t1), np.maximum(t0, t1, out=t1)
        if self.parallel is not None:
            # Parallel to the slabs: inside for every t, or never.
            parallel = self.parallel.take(ray, axis=1)
            inside = (lo <= o) & (o <= hi)
            near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
            far = np.where(parallel, np.where(inside, np.inf, -np.inf), far)
        enter = np.maximum(near.max(axis=0), self.t_min.take(ray))
        leave = np.minimum(far.min(axis=0), self.t_max.take(ray))
        return enter, enter <= leave * far_growth(leave.dtype)


class _PacketBounds:
    """Packets of ``size`` consecutive rays, bounded for interval slab tests.

    Per packet and axis: the origin bound that gives the earliest entry and the
    one that gives the latest exit, the interval of ``1 / d``, and the sign of
    ``d`` (0 where it is not the same for every ray of the packet: that axis
    then constrains nothing). All component-major, ``(3, Q)``.
    """

    @classmethod
    def of(cls, rays: _RayBounds, size: int) -> _PacketBounds:
        self = cls()
        n = rays.count
        starts = np.arange(0, n, size)
        origins = np.broadcast_to(rays.origins, rays.inverse.shape)
        o_lo = np.minimum.reduceat(origins, starts, axis=1)
        o_hi = np.maximum.reduceat(origins, starts, axis=1)
        self.i_lo = np.minimum.reduceat(rays.inverse, starts, axis=1)
        self.i_hi = np.maximum.reduceat(rays.inverse, starts, axis=1)
        self.t_lo = np.minimum.reduceat(rays.t_min, starts)
        self.t_hi = np.maximum.reduceat(rays.t_max, starts)
        self.positive = self.i_lo > 0
        self.free = ~self.positive & ~(self.i_hi < 0)
        # An axis some ray of the packet runs parallel to constrains nothing.
        if rays.parallel is not None:
            self.free |= np.logical_or.reduceat(rays.parallel, starts, axis=1)
        # For d > 0 a slab is entered at (lo - o) / d, earliest for the largest o,
        # and left at (hi - o) / d, latest for the smallest o; mirrored for d < 0.
        self.near_o = np.where(self.positive, o_hi, o_lo)
        self.far_o = np.where(self.positive, o_lo, o_hi)
        # The largest spread of a direction component (d = 1 / inverse), and of
        # the origins.
        d_lo, d_hi = 1.0 / self.i_hi, 1.0 / self.i_lo
        self.spread = np.where(self.free, np.inf, np.abs(d_hi - d_lo)).max(axis=0)
        self.extent = (o_hi - o_lo).max(axis=0)
        self.count = len(starts)
        return self

    def slab(self, bvh: BVH, packet: NDArray, node: NDArray) -> tuple[NDArray, NDArray]:
        """Interval slab test of packets against node boxes: (entry bound, may hit)."""
        lo, hi = bvh.lo_t.take(node, axis=1), bvh.hi_t.take(node, axis=1)
        positive = self.positive.take(packet, axis=1)
        near_num = np.where(positive, lo, hi) - self.near_o.take(packet, axis=1)
        far_num = np.where(positive, hi, lo) - self.far_o.take(packet, axis=1)
        i_lo, i_hi = self.i_lo.take(packet, axis=1), self.i_hi.take(packet, axis=1)
        # Over the interval of 1 / d, the extreme products are at its ends.
        near = np.minimum(near_num * i_lo, near_num * i_hi)
        far = np.maximum(far_num * i_lo, far_num * i_hi)
        free = self.free.take(packet, axis=1)
        near[free] = -np.inf
        far[free] = np.inf
        enter = np.maximum(near.max(axis=0), self.t_lo.take(packet))
        leave = np.minimum(far.min(axis=0), self.t_hi.take(packet))
        return enter, enter <= leave * far_growth(leave.dtype)


def far_growth(dtype: np.dtype) -> float:
    """Pbrt's ``1 + 2 gamma_3``: the factor on ``t_far`` that makes box tests conservative."""
    u = float(np.finfo(dtype).eps) / 2
    return 1 + 2 * (3 * u) / (1 - 3 * u)

"""A bounding volume hierarchy, built and traversed with whole-array operations.

Brute force costs rays x primitives. The BVH here replaces most primitive tests
by box tests, all vectorised, so that Python only loops over tree levels:

1. **Traversal** (:func:`traverse`) goes breadth first, one tree level per step,
   over ``(packet, node)`` and ``(ray, node)`` pairs, each step testing both
   children of a pair's node. Consecutive rays of a batch
   are spatially coherent (camera rays come in pixel blocks, and compaction
   keeps their order), so runs of ``PACKET_SIZES[0]`` rays whose directions agree
   travel together as a packet, bounded by the box of their origins and the
   interval of their inverse directions and slab-tested with interval arithmetic
   (Boulos et al., "Interval arithmetic for ray packets"); other rays go alone.
   At a leaf a packet is split into its rays, each slab-tested on its own. The
   result is every ``(ray, leaf)`` pair whose box the ray's segment meets.
2. **Leaves** are then tested as flat ``(ray, primitive)`` lists by the caller
   (:mod:`raytracer.accel.tree`), nearest-entered leaves first.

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

from raytracer.core import vecmath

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
    box : (6, 1, K) float
        The node boxes again, component-major (``lo`` xyz, then ``hi`` xyz), so
        that a gather of many nodes' boxes is one ``take``.
    child_box : (6, 2, K) float
        For an inner node, the boxes of its two children side by side (zeros for
        a leaf): a traversal step tests both children of a node with one gather.
    leaf_prims : (K, W) intp
        A leaf's primitive ids, padded with -1 (all -1 for inner nodes); W is
        the most primitives any leaf holds.
    """

    lo: NDArray
    hi: NDArray
    child: NDArray
    start: NDArray
    count: NDArray
    order: NDArray
    box: NDArray
    child_box: NDArray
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
    operations, so Python loops over levels, not nodes.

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
    leaves = np.flatnonzero(child < 0)
    # As wide as the fullest leaf: padding costs every (ray, leaf) expansion.
    leaf_prims = np.full((len(child), count[leaves].max(initial=1)), -1, dtype=np.intp)
    slot = vecmath.ranges(np.zeros(len(leaves), dtype=np.intp), count[leaves])
    leaf_prims[np.repeat(leaves, count[leaves]), slot] = order[
        vecmath.ranges(start[leaves], count[leaves])
    ]
    box = np.concatenate([tree_lo.T, tree_hi.T])[:, None, :]
    child_box = np.zeros((6, 2, len(child)), dtype=box.dtype)
    inner = np.flatnonzero(child >= 0)
    for side in (0, 1):
        child_box[:, side, inner] = box[:, 0, child[inner] + side]
    return BVH(
        lo=tree_lo,
        hi=tree_hi,
        child=child,
        start=start,
        count=count,
        order=order,
        box=np.ascontiguousarray(box),
        child_box=child_box,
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


def big_primitives(lo: NDArray, hi: NDArray, most: int) -> NDArray:
    """Primitives so large that most rays would test them anyway, at most ``most``.

    Those whose box ``(lo, hi)`` (each ``(P, 3)``) has more than 1/16 of the
    surface area of the box of all of them: the course's radius-1e5 wall
    spheres, or a huge floor sphere. In a tree they sit near the root, every ray
    visits them, and their boxes tell nothing; tested densely beside the tree they
    cost no box tests, and their hits bound the traversal of everything else.

    Returns
    -------
    (B,) intp
        Their indices; none if there are more than ``most``.
    """
    area = box_area(lo, hi)
    total = box_area(lo.min(axis=0), hi.max(axis=0))
    big = np.flatnonzero(area > total / 16)
    return big if len(big) <= most else np.zeros(0, dtype=np.intp)


def _grow(lo: NDArray, hi: NDArray) -> tuple[NDArray, NDArray]:
    """Grow boxes by 4 ulps of their largest coordinate, so rounding never shrinks them."""
    pad = 4 * np.spacing(np.maximum(np.abs(lo), np.abs(hi)).max(axis=1, keepdims=True))
    return lo - pad, hi + pad


# --------------------------------------------------------------------------------------
# Traversal


def safe_inverse(directions: NDArray) -> NDArray:
    """``1 / d`` per component, with zeros replaced by a tiny number of the same sign.

    Slab tests divide by direction components; a zero one would give
    ``0 * inf = NaN`` for an origin on a slab plane (docs/robustness.md HC11). The floor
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
# cost more in bookkeeping than it saved. Since a traversal step tests both
# children from one gather, a spread of 0.4 beat 0.2: wider packets split
# further down are still cheap.
PACKET_SIZES = (32, 1)
COHERENT_SPREAD = 0.4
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
    size, 1, being single rays), one level of the tree per step. A step tests
    both children of each pair's node at once: one gather of the packets' data
    and one of the two children's boxes serve two box tests. A packet that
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
    box, child_box = bvh.box, bvh.child_box
    rays = _RayBounds(origins, inverse, t_min, t_max)
    if bvh.child[0] < 0:  # the whole tree is one leaf
        every = np.arange(n)
        enter, hit = rays.slab(box.take(np.zeros(n, dtype=np.intp), axis=2), every)
        return Pairs(every[hit[0]], np.zeros(int(hit.sum()), dtype=np.intp), enter[0][hit[0]])
    bounds = [_PacketBounds.of(rays, size) for size in packet_sizes[:-1]] + [rays]
    # Incoherent top-level packets start as single rays.
    top = bounds[0]
    loose = np.flatnonzero(top.spread > coherent_spread)
    starts = loose * packet_sizes[0]
    single = vecmath.ranges(starts, np.minimum(packet_sizes[0], n - starts))
    fronts = [np.flatnonzero(top.spread <= coherent_spread)]
    fronts += [np.zeros(0, dtype=np.intp)] * (len(packet_sizes) - 2) + [single]
    # Each front pairs packets with the inner node whose children they test next.
    nodes = [np.zeros(len(ids), dtype=np.intp) for ids in fronts]
    node_size = (bvh.hi - bvh.lo).max(axis=1)
    found = []  # (packet size index, ids, leaf, enter)
    while any(len(ids) for ids in fronts):
        next_fronts = [[] for _ in packet_sizes]
        next_nodes = [[] for _ in packet_sizes]
        for level, ids, node in _steps(fronts, nodes):
            enter, hit = bounds[level].slab(child_box.take(node, axis=2), ids)
            # Both children at once, (2, P): left ones, then right ones.
            child = bvh.child.take(node) + _SIDES
            ids = np.broadcast_to(ids, hit.shape)[hit]
            child, enter = child[hit], enter[hit]
            leaf = bvh.child.take(child) < 0
            found.append((level, ids[leaf], child[leaf], enter[leaf]))
            inner = ~leaf
            ids, child, enter = ids[inner], child[inner], enter[inner]
            if level + 1 < len(packet_sizes):
                # Packets wider than the node they are in go on as smaller ones: the
                # beam is as wide as its origins plus its directions' spread times
                # how far it has come.
                b = bounds[level]
                width = b.extent.take(ids) + b.spread.take(ids) * np.maximum(enter, 0)
                wide = width > node_size.take(child) * SPLIT_FACTOR
                ratio = packet_sizes[level] // packet_sizes[level + 1]
                sub = (ids[wide][:, None] * ratio + np.arange(ratio)).ravel()
                sub_node = np.repeat(child[wide], ratio)
                real = sub < bounds[level + 1].count  # the last packet may be short
                next_fronts[level + 1].append(sub[real])
                next_nodes[level + 1].append(sub_node[real])
                ids, child = ids[~wide], child[~wide]
            next_fronts[level].append(ids)
            next_nodes[level].append(child)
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
        ray = vecmath.ranges(start, lengths)
        node = np.repeat(node, lengths)
        enter, hit = rays.slab(box.take(node, axis=2), ray)
        out.append((ray[hit[0]], node[hit[0]], enter[0][hit[0]]))
    if not out:
        empty = np.zeros(0, dtype=np.intp)
        return Pairs(empty, empty, np.zeros(0, dtype=inverse.dtype))
    ray, leaf, enter = (np.concatenate(parts) for parts in zip(*out, strict=True))
    return Pairs(ray, leaf, enter)


def direction_order(directions: NDArray) -> NDArray:
    """An order of rays that puts neighbouring directions next to each other.

    Directions are binned on a cube map of ``6 x 64 x 64`` cells
    (:func:`raytracer.core.vecmath.cube_cell`), row by row. Rays
    from one point in this order come in runs of a narrow cone, which travel the
    tree as packets.

    Parameters
    ----------
    directions : (3, N) float
        Unit directions (any non-zero ones work).

    Returns
    -------
    (N,) intp
        A stable permutation (rays in one cell keep their order).

    Examples
    --------
    >>> d = np.array([[1.0, 0.0, 0.99], [0.0, 1.0, 0.1], [0.0, 0.0, 0.0]])
    >>> direction_order(d).tolist()
    [0, 2, 1]
    """
    # 16-bit cell ids, which NumPy sorts by radix, in linear time.
    return np.argsort(vecmath.cube_cell(directions, 64), kind="stable")


# Offsets of a node's two children from its first child, for (2, P) steps.
_SIDES = np.array([[0], [1]], dtype=np.intp)


# A step's pairs are taken this many at a time, so that its (3, 2, P)
# temporaries stay in the L2 cache: 4k-8k pairs ran faster than whole fronts
# of 50k and more.
STEP_PAIRS = 8192


def _steps(fronts: list, nodes: list):
    """``(level, ids, node)`` pieces of at most STEP_PAIRS pairs, of every front."""
    for level, (ids, node) in enumerate(zip(fronts, nodes, strict=True)):
        for start in range(0, len(ids), STEP_PAIRS):
            yield level, ids[start : start + STEP_PAIRS], node[start : start + STEP_PAIRS]


def _cat(parts: list) -> NDArray:
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.intp)


class _RayBounds:
    """Single rays as the smallest packets: exact slab tests, one ray per pair.

    The rays' inverse directions, segment ends and (unless shared) origins are
    packed into one ``(8, N)`` array, rows ``inverse, t_min, t_max, origins``, so
    that gathering them for a step is one ``take`` rather than six (six
    separate gathers had cost more than the box arithmetic).
    """

    def __init__(self, origins, inverse, t_min, t_max) -> None:
        self.shared = origins.shape[1] == 1
        self.origins = origins
        self.inverse = inverse
        self.t_min = np.broadcast_to(t_min, inverse.shape[1:])
        self.t_max = np.broadcast_to(t_max, inverse.shape[1:])
        self.count = inverse.shape[1]
        rows = [inverse, self.t_min[None], self.t_max[None]]
        self.data = np.concatenate(rows if self.shared else [*rows, origins])
        # Which rays run parallel to which slabs (None: none does, the common
        # case, which then costs nothing extra).
        parallel = _parallel(inverse)
        self.parallel = parallel if parallel.any() else None

    def slab(self, boxes: NDArray, ray: NDArray) -> tuple[NDArray, NDArray]:
        """Slab tests of rays against W boxes each: (entry, hit), both ``(W, P)``.

        Parameters
        ----------
        boxes : (6, W, P) float
            Per pair, W boxes (``lo`` xyz, then ``hi`` xyz).
        ray : (P,) intp
            The ray of each pair.

        All axes and boxes at once, as ``(3, W, P)`` arrays: few NumPy calls for
        many tests, which is what the cost is at the tree's deep, narrow levels.
        """
        data = self.data.take(ray, axis=1)
        inverse = data[0:3, None]
        lo, hi = boxes[0:3], boxes[3:6]
        o = self.origins[:, :, None] if self.shared else data[5:8, None]
        t0 = (lo - o) * inverse
        t1 = (hi - o) * inverse
        near, far = np.minimum(t0, t1), np.maximum(t0, t1, out=t1)
        if self.parallel is not None:
            # Parallel to the slabs: inside for every t, or never.
            parallel = self.parallel.take(ray, axis=1)[:, None]
            inside = (lo <= o) & (o <= hi)
            near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
            far = np.where(parallel, np.where(inside, np.inf, -np.inf), far)
        enter = np.maximum(near.max(axis=0), data[3])
        leave = np.minimum(far.min(axis=0), data[4])
        return enter, enter <= leave * far_growth(leave.dtype)


class _PacketBounds:
    """Packets of ``size`` consecutive rays, bounded for interval slab tests.

    Per packet and axis: the origin bound that gives the earliest entry and the
    one that gives the latest exit, the interval of ``1 / d``, and the sign of
    ``d`` (0 where it is not the same for every ray of the packet: that axis
    then constrains nothing). Packed component-major for one-gather steps:
    ``data`` ``(14, Q)`` holds rows ``near_o, far_o, i_lo, i_hi, t_lo, t_hi``
    and ``flags`` ``(6, Q)`` rows ``positive, free``.
    """

    @classmethod
    def of(cls, rays: _RayBounds, size: int) -> _PacketBounds:
        self = cls()
        n = rays.count
        starts = np.arange(0, n, size)
        origins = np.broadcast_to(rays.origins, rays.inverse.shape)
        o_lo = np.minimum.reduceat(origins, starts, axis=1)
        o_hi = np.maximum.reduceat(origins, starts, axis=1)
        i_lo = np.minimum.reduceat(rays.inverse, starts, axis=1)
        i_hi = np.maximum.reduceat(rays.inverse, starts, axis=1)
        t_lo = np.minimum.reduceat(rays.t_min, starts)
        t_hi = np.maximum.reduceat(rays.t_max, starts)
        positive = i_lo > 0
        free = ~positive & ~(i_hi < 0)
        # An axis some ray of the packet runs parallel to constrains nothing.
        if rays.parallel is not None:
            free |= np.logical_or.reduceat(rays.parallel, starts, axis=1)
        # For d > 0 a slab is entered at (lo - o) / d, earliest for the largest o,
        # and left at (hi - o) / d, latest for the smallest o; mirrored for d < 0.
        near_o = np.where(positive, o_hi, o_lo)
        far_o = np.where(positive, o_lo, o_hi)
        self.data = np.concatenate([near_o, far_o, i_lo, i_hi, t_lo[None], t_hi[None]])
        self.flags = np.concatenate([positive, free])
        # The largest spread of a direction component (d = 1 / inverse), and of
        # the origins.
        d_lo, d_hi = 1.0 / i_hi, 1.0 / i_lo
        self.spread = np.where(free, np.inf, np.abs(d_hi - d_lo)).max(axis=0)
        self.extent = (o_hi - o_lo).max(axis=0)
        self.count = len(starts)
        return self

    def slab(self, boxes: NDArray, packet: NDArray) -> tuple[NDArray, NDArray]:
        """Interval slab tests of packets against W boxes each: (entry bound, may hit).

        Parameters
        ----------
        boxes : (6, W, P) float
        packet : (P,) intp

        Returns
        -------
        enter, hit : (W, P)
        """
        data = self.data.take(packet, axis=1)[:, None]
        flags = self.flags.take(packet, axis=1)[:, None]
        lo, hi = boxes[0:3], boxes[3:6]
        positive, free = flags[0:3], flags[3:6]
        near_num = np.where(positive, lo, hi) - data[0:3]
        far_num = np.where(positive, hi, lo) - data[3:6]
        i_lo, i_hi = data[6:9], data[9:12]
        # Over the interval of 1 / d, the extreme products are at its ends.
        near = np.where(free, -np.inf, np.minimum(near_num * i_lo, near_num * i_hi))
        far = np.where(free, np.inf, np.maximum(far_num * i_lo, far_num * i_hi))
        enter = np.maximum(near.max(axis=0), data[12])
        leave = np.minimum(far.min(axis=0), data[13])
        return enter, enter <= leave * far_growth(leave.dtype)


def far_growth(dtype: np.dtype) -> float:
    """Pbrt's ``1 + 2 gamma_3``: the factor on ``t_far`` that makes box tests conservative."""
    u = float(np.finfo(dtype).eps) / 2
    return 1 + 2 * (3 * u) / (1 - 3 * u)

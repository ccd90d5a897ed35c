"""A bounding volume hierarchy, built and traversed with whole-array operations.

Brute force costs rays x primitives. The BVH here cuts that in two steps, both
vectorised, so that Python only ever loops over tree levels and over leaves:

1. **Packets against nodes.** Consecutive rays of a batch are spatially coherent
   (camera rays come in pixel blocks, and compaction keeps their order), so they
   are grouped into packets of ``packet_size``. Each packet is bounded by the box
   of its origins and the interval of its inverse directions, and the packets
   descend the tree breadth first as ``(packet, node)`` pairs with an interval
   slab test (Boulos et al., "Interval arithmetic for ray packets"). What reaches
   a leaf becomes a ``(leaf, packet)`` candidate.
2. **Rays against a leaf.** For each leaf, the rays of its candidate packets are
   slab-tested one by one against the leaf's box (dropping those whose nearest
   hit so far is closer than the box) and the survivors are tested against the
   leaf's primitives as one dense ``(L, N)`` array pass.

The build splits primitives at the median of their centroids along the longest
axis (an object median), with leaves of at most ``leaf_size``.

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
PACKET_SIZE = 64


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
    """

    lo: NDArray
    hi: NDArray
    child: NDArray
    start: NDArray
    count: NDArray
    order: NDArray

    @property
    def leaves(self) -> NDArray:
        """Node ids of the leaves."""
        return np.flatnonzero(self.child < 0)


def build(lo: NDArray, hi: NDArray, *, leaf_size: int = LEAF_SIZE) -> BVH:
    """Build a BVH over primitive boxes by object-median splits.

    Parameters
    ----------
    lo, hi : (P, 3) float
        Primitive bounding boxes.
    leaf_size : int
        The most primitives a leaf may hold.

    Returns
    -------
    BVH

    Examples
    --------
    >>> lo = np.arange(20.0)[:, None] * [1, 0, 0]
    >>> tree = build(lo, lo + 0.5, leaf_size=4)
    >>> int(tree.count[tree.leaves].sum()), bool(np.all(tree.count[tree.leaves] <= 4))
    (20, True)
    """
    centroid = 0.5 * (lo + hi)
    order = np.arange(len(lo))
    # Nodes as growing lists; each entry of the work stack is (node, begin, end).
    n_lo, n_hi, child, start, count = [], [], [], [], []

    def new_node(begin: int, end: int) -> int:
        ids = order[begin:end]
        n_lo.append(lo[ids].min(axis=0))
        n_hi.append(hi[ids].max(axis=0))
        child.append(-1)
        start.append(begin)
        count.append(end - begin)
        return len(child) - 1

    stack = [(new_node(0, len(order)), 0, len(order))]
    while stack:
        node, begin, end = stack.pop()
        if end - begin <= leaf_size:
            # Ids ascending within a leaf: ties between equal hit distances then go
            # to the lowest id, as they do in brute force.
            order[begin:end] = np.sort(order[begin:end])
            continue
        ids = order[begin:end]
        c = centroid[ids]
        axis = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        mid = (end - begin) // 2
        # A stable partition around the median keeps builds deterministic.
        part = np.argsort(c[:, axis], kind="stable")
        order[begin:end] = ids[part]
        left = new_node(begin, begin + mid)
        new_node(begin + mid, end)
        child[node] = left
        stack.append((left + 1, begin + mid, end))
        stack.append((left, begin, begin + mid))

    tree_lo, tree_hi = _grow(np.array(n_lo), np.array(n_hi))
    return BVH(
        lo=tree_lo,
        hi=tree_hi,
        child=np.array(child, dtype=np.intp),
        start=np.array(start, dtype=np.intp),
        count=np.array(count, dtype=np.intp),
        order=order,
    )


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
    ``2^(2 maxexp / 3)`` (1e205 in float64), and a ray that runs inside a box face
    still counts as inside.
    """
    finfo = np.finfo(directions.dtype)
    floor = directions.dtype.type(2.0 ** -(finfo.maxexp // 3))
    return 1.0 / np.copysign(np.maximum(np.abs(directions), floor), directions)


@dataclass(frozen=True)
class Candidates:
    """Which rays may hit which leaves, leaf by leaf (rays as a CSR list).

    ``rays[offsets[i]:offsets[i + 1]]`` are the rays to test against
    ``leaves[i]``; leaves come roughly nearest first.
    """

    leaves: NDArray
    offsets: NDArray
    rays: NDArray


def candidates(
    bvh: BVH,
    origins: NDArray,
    inverse: NDArray,
    t_min: NDArray,
    t_max: NDArray,
    *,
    packet_size: int = PACKET_SIZE,
) -> Candidates:
    """Traverse the tree with packets of consecutive rays.

    Parameters
    ----------
    bvh : BVH
    origins : (3, N) or (3, 1) float
    inverse : (3, N) float
        :func:`safe_inverse` of the directions.
    t_min, t_max : (N,) float
        The ray segments.
    packet_size : int
        Rays per packet.

    Returns
    -------
    Candidates
    """
    n = inverse.shape[1]
    starts = np.arange(0, n, packet_size)
    sizes = np.minimum(packet_size, n - starts)
    packets = _packet_bounds(origins, inverse, t_min, t_max, starts)

    # Breadth first over (packet, node) pairs, from (every packet, root).
    pair_packet = np.arange(len(starts))
    pair_node = np.zeros(len(starts), dtype=np.intp)
    found_packet, found_leaf, found_enter = [], [], []
    while pair_packet.size:
        enter, hit = _packet_slab(bvh, packets, pair_packet, pair_node)
        pair_packet, pair_node, enter = pair_packet[hit], pair_node[hit], enter[hit]
        first_child = bvh.child[pair_node]
        leaf = first_child < 0
        found_packet.append(pair_packet[leaf])
        found_leaf.append(pair_node[leaf])
        found_enter.append(enter[leaf])
        inner = ~leaf
        pair_packet = np.repeat(pair_packet[inner], 2)
        pair_node = (first_child[inner][:, None] + np.arange(2)).ravel()

    packet = np.concatenate(found_packet)
    leaf = np.concatenate(found_leaf)
    enter = np.concatenate(found_enter)
    if not packet.size:
        empty = np.zeros(0, dtype=np.intp)
        return Candidates(empty, np.zeros(1, dtype=np.intp), empty)

    # Leaves nearest first (by the earliest entry of any of their packets), so that
    # closest-hit queries have found near hits before they reach far leaves.
    leaf_ids, inverse_leaf = np.unique(leaf, return_inverse=True)
    nearest = np.full(len(leaf_ids), np.inf)
    np.minimum.at(nearest, inverse_leaf, enter)
    rank = np.empty(len(leaf_ids), dtype=np.intp)
    rank[np.argsort(nearest, kind="stable")] = np.arange(len(leaf_ids))
    by_leaf = np.lexsort((packet, rank[inverse_leaf]))
    packet, leaf_rank = packet[by_leaf], rank[inverse_leaf][by_leaf]

    # Expand packets into their rays: each pair contributes sizes[packet] rays.
    lengths = sizes[packet]
    total = int(lengths.sum())
    base = np.repeat(starts[packet] - (np.cumsum(lengths) - lengths), lengths)
    rays = base + np.arange(total)
    per_leaf = np.bincount(leaf_rank, weights=lengths, minlength=len(leaf_ids)).astype(np.intp)
    offsets = np.concatenate([[0], np.cumsum(per_leaf)])
    ordered_leaves = leaf_ids[np.argsort(nearest, kind="stable")]
    return Candidates(ordered_leaves, offsets, rays)


@dataclass(frozen=True)
class _Packets:
    """Per packet: origin box, inverse-direction interval, and segment range."""

    o_lo: NDArray  # (3, Q)
    o_hi: NDArray
    i_lo: NDArray  # (3, Q); meaningful only where `same_sign`
    i_hi: NDArray
    same_sign: NDArray  # (3, Q) bool: every ray of the packet has this sign of d_k
    t_lo: NDArray  # (Q,) smallest t_min
    t_hi: NDArray  # (Q,) largest t_max


def _packet_bounds(origins, inverse, t_min, t_max, starts) -> _Packets:
    if origins.shape[1] == 1:
        o_lo = o_hi = np.repeat(origins, len(starts), axis=1)
    else:
        o_lo = np.minimum.reduceat(origins, starts, axis=1)
        o_hi = np.maximum.reduceat(origins, starts, axis=1)
    i_lo = np.minimum.reduceat(inverse, starts, axis=1)
    i_hi = np.maximum.reduceat(inverse, starts, axis=1)
    same_sign = (i_lo > 0) | (i_hi < 0)
    return _Packets(
        o_lo=o_lo,
        o_hi=o_hi,
        i_lo=i_lo,
        i_hi=i_hi,
        same_sign=same_sign,
        t_lo=np.minimum.reduceat(np.broadcast_to(t_min, inverse.shape[1:]), starts),
        t_hi=np.maximum.reduceat(np.broadcast_to(t_max, inverse.shape[1:]), starts),
    )


def _packet_slab(bvh: BVH, pk: _Packets, packet: NDArray, node: NDArray):
    """Interval slab test of packets against nodes; returns (entry bound, may hit)."""
    enter = pk.t_lo[packet].copy()
    leave = pk.t_hi[packet].copy()
    growth = far_growth(enter.dtype)
    for k in range(3):
        box_lo, box_hi = bvh.lo[node, k], bvh.hi[node, k]
        o_lo, o_hi = pk.o_lo[k, packet], pk.o_hi[k, packet]
        i_lo, i_hi = pk.i_lo[k, packet], pk.i_hi[k, packet]
        positive = i_lo > 0
        # For d_k > 0 the slab is entered at (lo - o) / d_k and left at (hi - o) / d_k;
        # over the packet the entry is earliest for the largest o and, where the
        # numerator is negative, the largest 1 / d_k (and the mirror for d_k < 0).
        near_num = np.where(positive, box_lo - o_hi, box_hi - o_lo)
        far_num = np.where(positive, box_hi - o_lo, box_lo - o_hi)
        near = np.minimum(near_num * i_lo, near_num * i_hi)
        far = np.maximum(far_num * i_lo, far_num * i_hi)
        constrained = pk.same_sign[k, packet]
        np.maximum(enter, near, out=enter, where=constrained)
        np.minimum(leave, far * growth, out=leave, where=constrained)
    return enter, enter <= leave


def far_growth(dtype: np.dtype) -> float:
    """Pbrt's ``1 + 2 gamma_3``: the factor on ``t_far`` that makes box tests conservative."""
    u = float(np.finfo(dtype).eps) / 2
    return 1 + 2 * (3 * u) / (1 - 3 * u)


def ray_slab(
    lo: NDArray, hi: NDArray, origins: NDArray, inverse: NDArray, t_min, t_max
) -> tuple[NDArray, NDArray]:
    """Per-ray slab test against one box.

    Parameters
    ----------
    lo, hi : (3,) float
        The box.
    origins : (3, N) or (3, 1) float
    inverse : (3, N) float
        :func:`safe_inverse` of the directions.
    t_min, t_max : (N,) float or float

    Returns
    -------
    enter : (N,) float
        Where each ray enters the box (clamped to ``t_min``).
    hit : (N,) bool
        Whether the segment ``(t_min, t_max)`` meets the box.
    """
    t0 = (lo[:, None] - origins) * inverse
    t1 = (hi[:, None] - origins) * inverse
    near = np.minimum(t0, t1)
    far = np.maximum(t0, t1)
    enter = np.maximum(np.maximum(near[0], near[1]), np.maximum(near[2], t_min))
    leave = np.minimum(np.minimum(far[0], far[1]), far[2]) * far_growth(inverse.dtype)
    return enter, (enter <= leave) & (enter <= t_max)

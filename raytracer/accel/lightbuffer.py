"""Shadow rays without a tree: light buffers, for point and directional lights.

Haines and Greenberg's light buffer ("The light buffer: a shadow-testing
accelerator", IEEE CG&A, 1986): a cube of ``6 x CELLS x CELLS`` cells of
directions around the light, each listing the primitives that a ray leaving the
light through it may meet, with the distance at which each one begins. The
tracer casts point-light shadow rays *from* the light (integrator.py), so a ray
looks up its cell and tests only the listed primitives that begin before its
segment ends: no traversal, no sort. In a room whose light hangs inside a helix
of spheres, that is under one test per ray, against about three box tests of a
BVH traversal.

A primitive is listed in every cell its bounding sphere's cone of directions,
seen from the light, may overlap. The cone is bounded per direction component
(an interval for each), then per face by interval division, to a rectangle of
cells, grown by one cell each way against rounding in the lookup.

A directional light's shadow rays share a direction instead of an origin, and
:class:`ParallelBuffer` does the same in a plane across that direction: a grid
of cells, each listing the primitives whose bounding sphere, seen along the
direction, may cover it, with the depths along it where each begins and ends.

Everything is conservative, so the same primitive tests decide every shadow as
with the BVH; a cell with many entries (a crowd of primitives) lists none, and
its rays go to the tree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from raytracer.core.vecmath import CUBE_UV, cube_cell, ranges

if TYPE_CHECKING:
    from collections import OrderedDict

    from raytracer.core.rays import ShadowBatch
    from raytracer.shapes.base import Shape

CELLS = 32
# Cells along a side of a parallel buffer's grid.
PLANE_CELLS = 128
# A ray whose cell lists more primitives than this is left to the BVH: a pair
# test costs about what a traversal's two box tests cost, and a traversal of
# these trees takes about three to five. The spheres of a dense
# cloud fill a few cells with a hundred each, and their rays go to the tree;
# the rest of the cube stays cheap.
LONG_LIST = 4
# Above this many listed primitives per cell on average (a mesh seen from
# nearby), building the lists is not worth it: no buffer is built. Nor is it
# when most entries fall in long cells: shadow rays go where the primitives
# are, so most would go to the tree anyway (in a cloud of spheres, 84-99% of
# the entries; in a room lit from inside a helix of spheres, 11%).
MAX_MEAN_LIST = 8.0
# Light buffers kept per shape: the least recently used goes beyond this many
# (a render asks for one per light, so only scenes with more lights rebuild).
MAX_BUFFERS = 32
MAX_LONG_SHARE = 0.5
# Margins: the bounding spheres grow by this fraction of the scene's size, and
# the cones by this angle (radians); both far above any rounding here.
GROW = 1e-9
ANGLE_MARGIN = 1e-6


@dataclass(frozen=True)
class LightBuffer:
    """For each cube-map cell around a light, the primitives a ray through it may meet.

    Attributes
    ----------
    position : (3,) float
        The light.
    start : (C + 1,) intp
        Cell ``c`` lists ``prim[start[c]:start[c + 1]]``; ``C = 6 * size**2``.
        A cell with more than ``LONG_LIST`` lists none here: it is *long*.
    prim : (M,) intp
        Local primitive indices, cell after cell.
    near : (M,) float
        For each listed primitive, a distance from the light before which a ray
        cannot meet it (``-inf`` for one that holds the light).
    long : (C,) bool
        The long cells, whose rays the caller traces otherwise.
    size : int
        Cells along a face's side.
    """

    position: NDArray
    start: NDArray
    prim: NDArray
    near: NDArray
    long: NDArray
    size: int

    @classmethod
    def build(
        cls, position: NDArray, center: NDArray, radius: NDArray, *, size: int = CELLS
    ) -> LightBuffer | None:
        """The light buffer of primitives inside bounding spheres, or None if too full.

        Parameters
        ----------
        position : (3,) float
            The light.
        center : (3, P) float
            Bounding-sphere centres of the primitives.
        radius : (P,) float
            Their radii.
        size : int
            Cells along a face's side (at most 64).

        Returns
        -------
        LightBuffer or None
            None when the lists would hold more than ``MAX_MEAN_LIST`` primitives
            per cell on average, or more than ``MAX_LONG_SHARE`` of their
            entries would be in long cells.
        """
        dtype = center.dtype
        position = np.asarray(position, dtype=dtype).reshape(3)
        offset = center - position[:, None]
        distance = np.sqrt(np.sum(offset * offset, axis=0))
        scale = max(float(np.abs(center).max(initial=0.0) + radius.max(initial=0.0)), 1.0)
        reach = radius * (1 + GROW) + GROW * scale
        holds = distance <= reach
        # The cone of directions that meet the grown sphere: its axis and half-angle.
        axis = offset / np.where(holds, 1.0, distance)
        half = np.arcsin(np.minimum(1.0, reach / np.where(holds, 1.0, distance)))
        half = np.where(holds, np.pi, np.minimum(half + ANGLE_MARGIN, np.pi))
        # Each direction component within the cone lies between these.
        angle = np.arccos(np.clip(axis, -1.0, 1.0))
        d_lo = np.cos(np.minimum(angle + half, np.pi)) - ANGLE_MARGIN
        d_hi = np.cos(np.maximum(angle - half, 0.0)) + ANGLE_MARGIN

        rectangles = [
            _face_rectangles(d_lo, d_hi, face, negative, size)
            for face in range(3)
            for negative in (False, True)
        ]
        areas = sum(int(r[1].sum()) for r in rectangles)
        if areas > MAX_MEAN_LIST * 6 * size * size:
            return None
        cells, prims = [], []
        for number, (which, area, col0, width, row0) in enumerate(rectangles):
            k = np.repeat(np.arange(len(which)), area)
            q = ranges(np.zeros_like(area), area)  # the index within each rectangle
            cells.append((number * size + row0[k] + q // width[k]) * size + col0[k] + q % width[k])
            prims.append(which[k])
        cell, prim = np.concatenate(cells), np.concatenate(prims)
        lists = _cell_lists(cell, prim, 6 * size * size)
        if lists is None:
            return None
        start, prim, long = lists
        near = np.where(holds, -np.inf, (distance - reach) * (1 - GROW))
        return cls(position=position, start=start, prim=prim, near=near[prim], long=long, size=size)

    def candidates(
        self, origins: NDArray, directions: NDArray, t_min: NDArray, t_max: NDArray
    ) -> tuple[NDArray, NDArray, NDArray]:
        """The (ray, primitive) pairs to test for rays leaving the light.

        Parameters
        ----------
        origins : (3, 1) float
            The light's position (the rays' shared origin; not read).
        directions : (3, N) float
            Unit directions of rays from ``position``.
        t_min, t_max : (N,) float
            Each ray's segment (only where it ends matters here).

        Returns
        -------
        ray, prim : (M,) intp
            Every pair whose primitive is listed in the ray's cell and begins
            before its segment ends.
        rest : (R,) intp
            The rays in long cells, for which no pairs are given.
        """
        cell = cube_cell(directions, self.size).astype(np.intp)
        first = self.start.take(cell)
        count = self.start.take(cell + 1) - first
        ray, entry = _lookup(first, cell, count)
        keep = self.near.take(entry) < t_max.take(ray)
        return ray[keep], self.prim.take(entry[keep]), np.flatnonzero(self.long.take(cell))


def _cell_lists(cell: NDArray, prim: NDArray, cells: int):
    """(cell, primitive) entries to per-cell lists, long cells left empty.

    Returns
    -------
    start : (cells + 1,) intp
    prim : (M,) intp
        The primitives, cell after cell, of the cells that are not long.
    long : (cells,) bool
        Cells with more than ``LONG_LIST`` entries.

    None when more than ``MAX_LONG_SHARE`` of the entries are in long cells.
    """
    order = np.argsort(cell, kind="stable")
    cell, prim = cell[order], prim[order]
    count = np.bincount(cell, minlength=cells)
    long = count > LONG_LIST
    kept = ~long[cell]
    if kept.size and not kept.mean() >= 1 - MAX_LONG_SHARE:
        return None
    start = np.concatenate([[0], np.cumsum(np.where(long, 0, count))])
    return start, prim[kept], long


def _lookup(start: NDArray, cell: NDArray, count: NDArray) -> tuple[NDArray, NDArray]:
    """``(ray, entry)`` for every entry of every ray's cell: ``count`` entries from ``start``."""
    return np.repeat(np.arange(len(cell)), count), ranges(start, count)


def _face_rectangles(d_lo, d_hi, face, negative, size):
    """The rectangle of cells of one cube face that each primitive's cone may cover.

    On face ``face`` (its sign: ``negative``) the major component ``m = |d_face|``
    is at least ``1/sqrt(3)`` and at least the other two's sizes; ``u, v`` are
    those others divided by ``m``, bounded here by interval division.

    Returns
    -------
    which, area, col0, width, row0 : (R,) intp
        The primitives whose cone reaches the face, their rectangles' areas,
        first columns, widths, and first rows.
    """
    if negative:
        m_lo, m_hi = -d_hi[face], -d_lo[face]
    else:
        m_lo, m_hi = d_lo[face], d_hi[face]
    floor = 1 / np.sqrt(3.0) - ANGLE_MARGIN
    which = np.flatnonzero(m_hi >= floor)
    m_lo, m_hi = np.maximum(m_lo[which], floor), m_hi[which]
    bounds = []
    for component in CUBE_UV[face]:
        lo, hi = d_lo[component, which], d_hi[component, which]
        c_lo = np.clip(np.minimum(lo / m_lo, lo / m_hi), -1.0, 1.0)
        c_hi = np.clip(np.maximum(hi / m_lo, hi / m_hi), -1.0, 1.0)
        first = np.clip(np.floor((c_lo + 1) * (size / 2)).astype(np.intp) - 1, 0, size - 1)
        last = np.clip(np.floor((c_hi + 1) * (size / 2)).astype(np.intp) + 1, 0, size - 1)
        bounds.append((first, last - first + 1))
    (col0, width), (row0, height) = bounds
    return which, width * height, col0, width, row0


@dataclass(frozen=True)
class ParallelBuffer:
    """For rays that share one direction, the primitives each may meet: a grid across it.

    A directional light's shadow rays all travel along one direction ``w``: the
    light buffer's idea then works in a plane. Seen along ``w``, each bounding
    sphere is a disc; a grid of ``size x size`` cells over the plane lists, per
    cell, the primitives whose disc may cover it, each with the depth (along
    ``w``) at which it begins and ends. A ray tests only the primitives of its
    origin's cell whose depths overlap its segment's. The discs' rectangles are
    grown by a cell each way, the spheres and depths by a margin.

    Attributes
    ----------
    direction : (3,) float
        The shared unit direction ``w``.
    axes : (2, 3) float
        Unit vectors across it, ``u`` and ``v``.
    corner : (2,) float
        The grid's lowest ``(u, v)``; cells are ``1 / per_unit`` wide.
    per_unit : float
    start, prim, long, size
        As in :class:`LightBuffer`, for the grid's ``size * size`` cells.
    near, far : (M,) float
        Depth along ``w`` where each listed primitive begins and ends.
    """

    direction: NDArray
    axes: NDArray
    corner: NDArray
    per_unit: float
    start: NDArray
    prim: NDArray
    near: NDArray
    far: NDArray
    long: NDArray
    size: int

    @classmethod
    def build(
        cls, direction: NDArray, center: NDArray, radius: NDArray, *, size: int = PLANE_CELLS
    ) -> ParallelBuffer | None:
        """The buffer of primitives inside bounding spheres, or None where it does not pay.

        Parameters
        ----------
        direction : (3,) float
            The rays' shared unit direction.
        center : (3, P) float
        radius : (P,) float
        size : int
            Cells along a side of the grid.

        Returns
        -------
        ParallelBuffer or None
            None on the same rules as :meth:`LightBuffer.build`.
        """
        dtype = center.dtype
        w = np.asarray(direction, dtype=np.float64).reshape(3)
        w = w / np.linalg.norm(w)
        # Any unit u across w (from the axis w is least along), and v = w x u.
        u = np.cross(w, np.eye(3)[np.argmin(np.abs(w))])
        u /= np.linalg.norm(u)
        axes = np.stack([u, np.cross(w, u)]).astype(dtype)
        scale = max(float(np.abs(center).max(initial=0.0) + radius.max(initial=0.0)), 1.0)
        reach = radius * (1 + GROW) + GROW * scale
        across = axes @ center  # (2, P)
        depth = w.astype(dtype) @ center
        corner = (across - reach).min(axis=1)
        extent = max(float((across + reach).max(axis=1).max() - corner.min()), GROW * scale)
        # A cell of margin round the grid; the discs' own margin is in ``reach``
        # (rounding moves a ray's position across by a few ulps, not by a cell).
        per_unit = (size - 2) / extent
        corner = corner - 1 / per_unit
        first = np.floor((across - reach - corner[:, None]) * per_unit).astype(np.intp)
        last = np.floor((across + reach - corner[:, None]) * per_unit).astype(np.intp)
        first, last = np.clip(first, 0, size - 1), np.clip(last, 0, size - 1)
        width, height = last[0] - first[0] + 1, last[1] - first[1] + 1
        area = width * height
        if int(area.sum()) > MAX_MEAN_LIST * size * size:
            return None
        k = np.repeat(np.arange(len(radius)), area)
        q = ranges(np.zeros_like(area), area)  # the index within each rectangle
        cell = (first[1][k] + q // width[k]) * size + first[0][k] + q % width[k]
        lists = _cell_lists(cell, k, size * size)
        if lists is None:
            return None
        start, prim, long = lists
        slack = GROW * scale
        return cls(
            direction=w.astype(dtype),
            axes=axes,
            corner=corner,
            per_unit=per_unit,
            start=start,
            prim=prim,
            near=(depth - reach - slack)[prim],
            far=(depth + reach + slack)[prim],
            long=long,
            size=size,
        )

    def candidates(
        self, origins: NDArray, directions: NDArray, t_min: NDArray, t_max: NDArray
    ) -> tuple[NDArray, NDArray, NDArray]:
        """The (ray, primitive) pairs to test for rays along ``direction``.

        Parameters
        ----------
        origins : (3, N) float
        directions : (3, N) float
            ``direction`` for every ray (not read).
        t_min, t_max : (N,) float
            Each ray's segment.

        Returns
        -------
        ray, prim : (M,) intp
            Every pair whose primitive is listed in the cell of the ray's origin
            and whose depths overlap the segment's.
        rest : (R,) intp
            The rays in long cells, for which no pairs are given.
        """
        across = (self.axes @ origins - self.corner[:, None]) * self.per_unit
        column, row = np.floor(across).astype(np.intp)
        # Outside the grid (which has a cell of margin round every disc): nothing.
        inside = (column >= 0) & (column < self.size) & (row >= 0) & (row < self.size)
        cell = np.where(inside, row * self.size + column, 0)
        first = self.start.take(cell)
        count = np.where(inside, self.start.take(cell + 1) - first, 0)
        rest = np.flatnonzero(inside & self.long.take(cell))
        ray, entry = _lookup(first, cell, count)
        depth = (self.direction @ origins).take(ray)
        keep = (self.far.take(entry) > depth + t_min.take(ray)) & (
            self.near.take(entry) < depth + t_max.take(ray)
        )
        return ray[keep], self.prim.take(entry[keep]), rest


def cached_buffer(cache: OrderedDict, shape: Shape, rays: ShadowBatch, most: int):
    """The light buffer of ``shape`` for a batch's light, from ``cache`` (at most ``most``).

    Point lights' rays share their origin, the light; an area light's rays start
    anywhere within ``light_radius`` of its centre, and a buffer at the centre
    whose spheres are grown by that radius lists, in the cell of a direction,
    whatever a ray along it from any of those points can meet. A directional
    light's parallel buffer finds cells from each ray's own origin.
    """
    if rays.light_position is not None and (rays.shared_origin or rays.light_radius > 0):
        key = (True, rays.light_position.tobytes(), rays.light_radius)
    elif rays.light_direction is not None and not rays.shared_origin:
        key = (False, rays.light_direction.tobytes())
    else:
        return None
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    center, radius = shape.bounding_spheres()
    spheres = (center, radius + rays.light_radius if rays.light_radius else radius)
    if key[0]:
        buffer = LightBuffer.build(rays.light_position[:, 0], *spheres)
    else:
        buffer = ParallelBuffer.build(rays.light_direction, *spheres)
    cache[key] = buffer
    if len(cache) > most:
        cache.popitem(last=False)
    return buffer

"""Where a ray can first meet a wall sphere: a cheap lower bound from a tangent plane.

The course builds its rooms from spheres of radius 1e5 (``scene4``, ``scene5``,
the refraction and area-light scenes), and every ray of such a room is tested
against each of them. A sphere lies wholly on one side of each of its tangent
planes, so a ray cannot meet it before it crosses that plane: with the plane
facing the eye, the crossing is one dot product per (ray, wall), a matrix
product for all of them, against about forty array passes for the sphere test
itself. For a wall that bound is tight (the sphere departs from the plane by
``d^2 / 2r`` at a distance ``d`` from the tangent point: 0.05 at the far end of
``scene5``'s room), so a ray is tested against the one wall it reaches first
and, but near corners, no other; and a shadow ray, whose segment ends at the
room's surfaces, is tested against almost none.

The bound is conservative by a margin far wider than the sphere test's rounding
error, so a wall it rules out is one the test would have missed anyway: the
image stays the same as testing every wall (``tests/test_cull.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# The margin, in units of the scene's coordinate size times machine epsilon:
# 4096 ulps, where the sphere test decides a grazing ray to within a few.
MARGIN_ULPS = 4096.0


@dataclass(frozen=True)
class TangentPlanes:
    """For K spheres, a plane each with the sphere wholly on its far side.

    Attributes
    ----------
    normal : (K, 3) float
        Unit normals, pointing away from the sphere (towards the eye).
    offset : (K,) float
        The sphere lies in ``normal . x <= offset``.
    scale : float
        The largest coordinate size of the spheres' points, for the margin.
    """

    normal: NDArray
    offset: NDArray
    scale: float

    @classmethod
    def facing(cls, center: NDArray, radius: NDArray, eye: NDArray) -> TangentPlanes:
        """The tangent planes of spheres that face a point (the eye).

        Parameters
        ----------
        center : (3, K) float
        radius : (K,) float
        eye : (3,) float
            Rays start near here; a sphere's plane is the one at its point
            nearest the eye (any unit normal, for an eye at its centre).

        Returns
        -------
        TangentPlanes
        """
        dtype = center.dtype
        toward = eye.astype(dtype)[:, None] - center
        length = np.sqrt(np.sum(toward * toward, axis=0))
        normal = np.where(length > 0, toward / np.where(length > 0, length, 1), [[0], [0], [1]])
        normal = np.ascontiguousarray(normal.T.astype(dtype))
        eps = np.finfo(dtype).eps
        # |normal| is 1 to a few ulps: the far side holds the sphere with r (1 + 4 eps).
        offset = np.einsum("ki,ik->k", normal, center) + radius * (1 + 4 * eps)
        scale = float(np.max(np.abs(center).max(axis=0) + radius, initial=0.0))
        return cls(normal=normal, offset=offset.astype(dtype), scale=scale)

    def entry(self, origins: NDArray, directions: NDArray) -> NDArray:
        """A lower bound on the distance at which each ray can first meet each sphere.

        Parameters
        ----------
        origins : (3, N) or (3, 1) float
        directions : (3, N) float
            Unit directions.

        Returns
        -------
        (K, N) float
            ``-inf`` where a ray starts on the sphere's side of its plane (or within
            the margin of it): no bound. ``inf`` where it starts outside and never
            comes nearer the plane: it cannot meet the sphere at all.

        Notes
        -----
        The plane is moved out by a margin ``m`` of ``MARGIN_ULPS`` ulps of the
        largest coordinate in play. A ray at ``s = n.o - offset - m > 0`` from the
        moved plane, approaching it at ``a = -n.d``, crosses it at ``s / a``.
        ``a`` is rounded up by its own error bound (a few ulps, as ``|n| = |d| = 1``),
        so that a nearly parallel ray is never given a later crossing than its
        exact one, and the quotient is rounded down.
        """
        dtype = directions.dtype
        eps = np.finfo(dtype).eps
        reach = max(self.scale, float(np.abs(origins).max(initial=0.0)))
        margin = dtype.type(MARGIN_ULPS * eps * reach)
        s = self.normal @ origins - (self.offset + margin)[:, None]
        a = self.normal @ directions
        np.negative(a, out=a)
        a += 8 * eps
        s = np.broadcast_to(s, a.shape)
        outside = s > 0
        enter = np.full(a.shape, np.inf, dtype=dtype)
        np.divide(s, a, out=enter, where=outside & (a > 0))
        enter *= 1 - 4 * eps
        enter[~outside] = -np.inf
        return enter

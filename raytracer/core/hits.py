"""Hit records: what a nearest-hit query finds, and what shading needs to know of it.

* :class:`Hits`: the answer of :meth:`raytracer.accel.aggregate.Aggregate.intersect_closest`,
  a distance and a global primitive id per ray.
* :class:`SurfaceHits`: the hit record every later stage works on (shading,
  shadow rays, bounces, the public :func:`raytracer.cast_rays`): points, normals
  turned to face the incoming ray, error bands, materials. Its :meth:`spawn`
  is where every ray that leaves a surface gets its origin.

Arrays are component-major: points and vectors ``(3, N)``, scalars ``(N,)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.core.rays import pick

NO_HIT = -1


@dataclass(frozen=True)
class Hits:
    """Nearest hits of a batch of rays.

    Attributes
    ----------
    t : (N,) float
        Distance along each ray; ``inf`` where nothing was hit.
    prim : (N,) intp
        Global primitive id; ``NO_HIT`` (-1) where nothing was hit.
    """

    t: NDArray
    prim: NDArray

    def take(self, keep: NDArray) -> Hits:
        """The hits of the rays at increasing indices ``keep``."""
        return Hits(pick(self.t, keep), pick(self.prim, keep))


@dataclass(frozen=True)
class SurfaceHits:
    """Where rays hit surfaces, seen from the side each ray came from.

    Attributes
    ----------
    t : (N,) float
        Distance along the ray.
    prim : (N,) intp
        Global primitive id.
    material : (N,) intp
        Material id of the primitive.
    point : (3, N) float
        World-space hit point.
    normal : (3, N) float
        Unit shading normal, turned to face the incoming ray (docs/contract.md: flipped
        when the ray arrives from inside).
    geometric : (3, N) float
        Unit geometric normal on the same side as ``normal``.
    outward : (N,) float
        +1 where ``normal`` is the surface's outward normal (the ray arrived from
        outside, or grazing), -1 where it was flipped (from inside).
    band : (N,) float
        The point's error band along the geometric normal (see
        :class:`raytracer.shapes.base.Surface`).
    view : (3, N) float
        Unit direction of the incoming ray.
    convex : (N,) bool or None
        Whether each hit primitive is convex (:class:`raytracer.shapes.base.Shape`);
        None when every primitive of the world is.
    """

    t: NDArray
    prim: NDArray
    material: NDArray
    point: NDArray
    normal: NDArray
    geometric: NDArray
    outward: NDArray
    band: NDArray
    view: NDArray
    convex: NDArray | None = None

    @property
    def size(self) -> int:
        """Number of hits."""
        return self.t.size

    def alone(self) -> NDArray:
        """Whether a segment leaving each hit outwards meets its primitive nowhere else.

        True on the outside of a convex primitive: shadow rays may then leave the
        primitive out. From inside, or on a primitive that is not convex (a torus),
        the segment may cross the primitive again, and that crossing counts.

        Returns
        -------
        (N,) bool
        """
        outside = self.outward > 0
        return outside if self.convex is None else outside & self.convex

    def spawn(
        self, direction: NDArray, idx: NDArray | None = None, *, same_side: bool = False
    ) -> NDArray:
        """Origins for rays leaving hits ``idx`` (all: None) along ``direction``.

        Parameters
        ----------
        direction : (3, M) float
            Where each new ray goes (need not be unit).
        idx : (M,) intp or None
            Which hits the rays leave from, increasing; None for all of them.
        same_side : bool
            The rays are known to go back to the side the incoming ray came from
            (mirror rays, shadow rays towards a light above the horizon): skip
            the per-ray test.

        Returns
        -------
        (3, M) float
            ``point + s * band * geometric``, with ``s = +1`` where the ray goes to
            the side the incoming ray came from and ``-1`` where it crosses the
            surface (transmitted rays): :func:`offset_origin`.

        Notes
        -----
        For a flat surface the two ways agree: a mirror ray, or a shadow ray with
        ``n . l > 0``, has ``geometric . direction > 0``. On a smooth-shaded mesh
        the shading normal decides which rays are reflected or lit, and those
        stay on the lit side even where they dip below the geometric plane.
        """
        if idx is None:
            point, geometric, band = self.point, self.geometric, self.band
        else:
            point, geometric, band = (pick(a, idx) for a in (self.point, self.geometric, self.band))
        if same_side:
            return point + band * geometric
        return offset_origin(point, geometric, band, direction)


def offset_origin(point: NDArray, normal: NDArray, band: NDArray, direction: NDArray) -> NDArray:
    """Move surface points off their surface, to the side rays along ``direction`` leave to.

    Parameters
    ----------
    point : (3, N) float
        Surface points.
    normal : (3, N) float
        Unit geometric normals.
    band : (N,) float
        Each point's error band (:class:`raytracer.shapes.base.Surface`).
    direction : (3, N) float
        Where the new rays go.

    Returns
    -------
    (3, N) float
        ``point + band * normal`` where ``normal . direction >= 0``, else
        ``point - band * normal``.

    Notes
    -----
    pbrt-v4's ``OffsetRayOrigin`` also rounds each coordinate one float further
    out, so that the addition's own rounding (at most ``u |p_i|`` per component)
    cannot land the origin back inside the error box. Here every primitive's band
    is twice its error bound, and each bound already holds at least
    ``gamma_3 sum_i |n_i| |p_i|``, so the spare half covers that rounding.

    Examples
    --------
    >>> p, n, band = np.zeros((3, 2)), np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]), np.ones(2)
    >>> offset_origin(p, n, band, np.array([[0.0, 0.0], [0.0, 0.0], [1.0, -1.0]]))[2].tolist()
    [1.0, -1.0]
    """
    side = np.where(vecmath.dot(normal, direction) >= 0, band, -band)
    return point + side * normal

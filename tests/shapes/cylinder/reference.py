"""The ``Cylinder`` of SPEC.md section 9 for the reference tracer, one ray at a time.

An independent reading of the contract, by another method than the renderer's
kernel (:mod:`raytracer.shapes.cylinder`, which folds the definition into a unit
cylinder and clips intervals): here the ray is taken into the definition's own
frame (the inverse of the instance matrix, nothing folded), where the cylinder is
the set of points at distance r from the segment ``bottom``-``top``, and every
candidate is tried on its own, in float64:

* the side: the real roots (``numpy.roots``) of ``|w_perp + t u_perp|^2 = r^2``
  (``w`` the origin relative to ``bottom``, ``perp`` the part across the axis),
  kept where the point's axial position ``s`` is in ``[0, h]``;
* each end disc (unless ``(open 1)``): the crossing of its plane ``s = 0`` or
  ``s = h``, kept where the point is within r of the axis.

The nearest candidate in ``(tmin, tmax)`` wins. Normals are the implicit
function's gradient in the definition's frame (``w_perp`` on the side, ``-+a`` on
the end discs), carried to the world by the inverse transpose. Rays within 1e-12
of parallel to the axis (or to an end's plane) skip the side (or that disc):
their roots would be rounding noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raytracer.shapes.cylinder import Cylinder

_FLAT = 1e-12
SIDE, BOTTOM, TOP = 0, 1, 2


@dataclass
class ReferenceCylinder:
    """A placed cylinder: the definition's frame and the instance's inverse map."""

    inverse: np.ndarray  # (4, 4), world -> definition frame
    bottom: np.ndarray
    axis: np.ndarray  # unit, bottom -> top
    height: float
    radius: float
    closed: bool
    material: object

    def _local(self, origin, u):
        w = self.inverse[:3, :3] @ origin + self.inverse[:3, 3] - self.bottom
        return w, self.inverse[:3, :3] @ u

    def _across(self, v):
        return v - (v @ self.axis) * self.axis

    def nearest(self, origin, u, tmin, tmax):
        """The first hit ``(t, part)`` with ``tmin < t < tmax``, or None."""
        w, v = self._local(origin, u)
        hits = []
        w_perp, v_perp = self._across(w), self._across(v)
        if v_perp @ v_perp > _FLAT * (v @ v):
            coeffs = [v_perp @ v_perp, 2.0 * (w_perp @ v_perp), w_perp @ w_perp - self.radius**2]
            for t in np.roots(coeffs):
                if abs(t.imag) == 0.0 and 0.0 <= (w + t.real * v) @ self.axis <= self.height:
                    hits.append((float(t.real), SIDE))
        along = v @ self.axis
        if self.closed and abs(along) > _FLAT * np.linalg.norm(v):
            for part, s in ((BOTTOM, 0.0), (TOP, self.height)):
                t = (s - w @ self.axis) / along
                q = self._across(w + t * v)
                if q @ q <= self.radius**2:
                    hits.append((float(t), part))
        inside = [h for h in hits if tmin < h[0] < tmax]
        return min(inside) if inside else None

    def normal(self, p, part):
        """The outward unit normal at the world point ``p`` on ``part``."""
        if part == SIDE:
            w = self.inverse[:3, :3] @ p + self.inverse[:3, 3] - self.bottom
            g = self._across(w)
        else:
            g = self.axis if part == TOP else -self.axis
        n = self.inverse[:3, :3].T @ g
        return n / np.linalg.norm(n)


def place_cylinder(definition: Cylinder, m: np.ndarray, material) -> ReferenceCylinder:
    """Place a cylinder definition with the world matrix ``m``."""
    bottom, top = np.array(definition.bottom, float), np.array(definition.top, float)
    height = float(np.linalg.norm(top - bottom))
    return ReferenceCylinder(
        inverse=np.linalg.inv(m),
        bottom=bottom,
        axis=(top - bottom) / height,
        height=height,
        radius=float(definition.radius),
        closed=not definition.open,
        material=material,
    )


SURFACES = {Cylinder: place_cylinder}

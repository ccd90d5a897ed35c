"""The ``Cone`` of SPEC.md section 9 for the reference tracer, one ray at a time.

An independent reading of the contract, by another method than the renderer's
kernel (:mod:`raytracer.shapes.cone`, which folds the definition into a unit cone
and clips intervals of the double cone): here the ray is taken into the
definition's own frame (the inverse of the instance matrix), where at axial
position s from ``bottom`` (``0 <= s <= h``) the cone's radius is ``r (1 - s/h)``,
and every candidate is tried on its own, in float64:

* the side: the real roots (``numpy.roots``) of
  ``|w_perp + t u_perp|^2 = (r/h)^2 (h - s(t))^2``, kept where ``s`` is in ``[0, h]``
  (which leaves out the mirror nappe above the apex);
* the base disc (unless ``(open 1)``): the crossing of the plane ``s = 0``, kept
  where the point is within r of the axis.

The nearest candidate in ``(tmin, tmax)`` wins. Normals are the gradient of
``|q_perp|^2 - (r/h)^2 (h - s)^2`` in the definition's frame, ``-a`` on the base;
at the apex, where the gradient vanishes, the axis ``a`` (the renderer's choice,
documented in :mod:`raytracer.shapes.cone`); carried to the world by the inverse
transpose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raytracer.shapes.cone import Cone

_FLAT = 1e-12
SIDE, BASE = 0, 1


@dataclass
class ReferenceCone:
    """A placed cone: the definition's frame and the instance's inverse map."""

    inverse: np.ndarray  # (4, 4), world -> definition frame
    bottom: np.ndarray
    axis: np.ndarray  # unit, bottom -> apex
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
        k2 = (self.radius / self.height) ** 2
        s0, s1 = w @ self.axis, v @ self.axis
        w_perp, v_perp = self._across(w), self._across(v)
        left = self.height - s0  # h - s(t) = left - t s1
        coeffs = [
            v_perp @ v_perp - k2 * s1 * s1,
            2.0 * (w_perp @ v_perp) + 2.0 * k2 * left * s1,
            w_perp @ w_perp - k2 * left * left,
        ]
        hits = []
        if max(abs(c) for c in coeffs) > 0.0:
            for t in np.roots(coeffs):
                if abs(t.imag) == 0.0 and 0.0 <= s0 + t.real * s1 <= self.height:
                    hits.append((float(t.real), SIDE))
        if self.closed and abs(s1) > _FLAT * np.linalg.norm(v):
            t = -s0 / s1
            q = self._across(w + t * v)
            if q @ q <= self.radius**2:
                hits.append((float(t), BASE))
        inside = [h for h in hits if tmin < h[0] < tmax]
        return min(inside) if inside else None

    def normal(self, p, part):
        """The outward unit normal at the world point ``p`` on ``part``."""
        if part == BASE:
            g = -self.axis
        else:
            w = self.inverse[:3, :3] @ p + self.inverse[:3, 3] - self.bottom
            k2 = (self.radius / self.height) ** 2
            g = self._across(w) + k2 * (self.height - w @ self.axis) * self.axis
            if not np.linalg.norm(g) > 0.0:
                g = self.axis  # the apex
        n = self.inverse[:3, :3].T @ g
        return n / np.linalg.norm(n)


def place_cone(definition: Cone, m: np.ndarray, material) -> ReferenceCone:
    """Place a cone definition with the world matrix ``m``."""
    bottom, top = np.array(definition.bottom, float), np.array(definition.top, float)
    height = float(np.linalg.norm(top - bottom))
    return ReferenceCone(
        inverse=np.linalg.inv(m),
        bottom=bottom,
        axis=(top - bottom) / height,
        height=height,
        radius=float(definition.radius),
        closed=not definition.open,
        material=material,
    )


SURFACES = {Cone: place_cone}

"""The ``Lens`` of SPEC.md section 9 for the reference tracer, one ray at a time.

Re-derived from the contract alone, by another method than the renderer's kernel
(which intersects the ray's spans inside the two balls): a point of the lens's surface
is a point of one ball's sphere that lies in the other ball. So every real root of
each sphere's quadratic (``numpy.roots``, in the lens's own frame, radius r unscaled)
is a candidate, kept if its point is within the other ball (to a relative 1e-9, so a
ray exactly through the rim counts), and the nearest kept root in range is the hit.
Its face is the sphere it came from, and the normal that sphere's outward normal
carried by the inverse transpose. Grazing rays within ~1e-9 r of a face or the rim
may disagree with the renderer; the renders that use this avoid them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raytracer.shapes.lens import Lens

_INSIDE = 1e-9  # relative slack of "inside the other ball"
_REAL = 1e-9  # a root whose imaginary part is below this (relative) is real


@dataclass
class ReferenceLens:
    """A placed lens: balls of radius ``r`` at ``(0, 0, +-h)`` in the frame ``inverse`` maps to."""

    inverse: np.ndarray  # (4, 4) object_from_world
    r: float
    h: float
    material: object

    def centre(self, face: int) -> np.ndarray:
        return np.array([0.0, 0.0, self.h if face == 0 else -self.h])

    def nearest(self, origin, u, tmin, tmax):
        o = self.inverse[:3, :3] @ origin + self.inverse[:3, 3]
        d = self.inverse[:3, :3] @ u
        best = None
        for face in (0, 1):
            f = o - self.centre(face)
            roots = np.roots([d @ d, 2.0 * (f @ d), f @ f - self.r * self.r])
            for root in roots:
                if abs(root.imag) > _REAL * max(1.0, abs(root.real)):
                    continue
                t = float(root.real)
                if not tmin < t < tmax or (best is not None and t >= best[0]):
                    continue
                p = o + t * d
                other = self.centre(1 - face)
                if np.linalg.norm(p - other) <= self.r * (1 + _INSIDE):
                    best = (t, face)
        return best

    def normal(self, p, face):
        p_obj = self.inverse[:3, :3] @ p + self.inverse[:3, 3]
        n = self.inverse[:3, :3].T @ (p_obj - self.centre(face))
        return n / np.linalg.norm(n)


def place_lens(definition: Lens, m: np.ndarray, material) -> ReferenceLens:
    """The lens ``definition`` placed by the world matrix ``m`` (4x4)."""
    r, w = definition.radius, definition.width
    return ReferenceLens(np.linalg.inv(m), r, r - w / 2, material)


SURFACES = {Lens: place_lens}

__all__ = ["SURFACES", "ReferenceLens", "place_lens"]

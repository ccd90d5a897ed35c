"""The torus of SPEC.md section 9, re-derived for the reference tracer, one ray at a time.

An independent second reading of the contract, by another method than the renderer's
kernel (which solves a depressed quartic in closed form from the ray's foot point and
polishes it on the product form of the surface, in a frame of outer radius 1):

* the torus stays in its own frame with the radii of the file (``R``, ``r``); the ray
  is carried there by the inverse of the instance matrix;
* the ray's origin moves to where it enters the bounding sphere of radius ``R + r``
  (no hit if it never does), and the quartic in the distance from there is expanded
  by polynomial arithmetic (``numpy.polynomial``), from
  ``(|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + z^2)`` exactly as SPEC.md writes it;
* its roots are the eigenvalues of the companion matrix (``numpy.roots``); roots
  with an imaginary part below ``1e-7`` of the outer radius count as real (a ray
  that grazes the tube, SPEC.md: either way), and each real root is polished by
  three Newton steps on the expanded polynomial;
* the normal is the gradient of the same expression,
  ``4 (|p|^2 + R^2 - r^2) p - 8 R^2 (x, 0, z)``, carried to world space by the
  inverse transpose.

Measured against mpmath: distances to ~1e-12 relative for tubes down to 1e-4 of
the ring and rays from 1e4 radii away (the expanded quartic loses ~``eps / r^2``
near a thin tube); rays within ~1e-7 of tangency are ties, as SPEC.md allows. The
robustness tests compare the kernel with mpmath directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from raytracer.shapes.torus import Torus

# Imaginary parts below this share of the outer radius count as rounding.
_IMAGINARY = 1e-7


@dataclass
class ReferenceTorus:
    """A placed torus: radii in its own frame and the world-to-object map."""

    inverse: np.ndarray  # (4, 4) object_from_world
    major: float
    minor: float
    material: object

    def quartic(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Coefficients (lowest first) of the torus function along ``o + s d``."""
        big, small = self.major, self.minor
        # |p|^2 + R^2 - r^2 and x^2 + z^2 as quadratics in s.
        g = np.array([o @ o + big * big - small * small, 2 * (o @ d), d @ d])
        h = np.array(
            [o[0] ** 2 + o[2] ** 2, 2 * (o[0] * d[0] + o[2] * d[2]), d[0] ** 2 + d[2] ** 2]
        )
        return P.polysub(P.polymul(g, g), 4 * big * big * h)

    def nearest(self, origin, u, tmin, tmax):
        """The first hit ``(t, 0)`` of a unit-direction ray with ``tmin < t < tmax``."""
        o = self.inverse[:3, :3] @ origin + self.inverse[:3, 3]
        d = self.inverse[:3, :3] @ u  # not unit: t stays the world distance
        outer = self.major + self.minor
        # Enter the bounding sphere: a, b, c of |o + t d|^2 = outer^2.
        a, b, c = d @ d, o @ d, o @ o - outer * outer
        disc = b * b - a * c
        if disc < 0.0:
            return None
        t0 = max((-b - math.sqrt(disc)) / a, 0.0)
        start = o + t0 * d
        coefficients = self.quartic(start, d)
        roots = np.roots(coefficients[::-1])
        scale = outer / math.sqrt(a)  # the outer radius, in units of t
        best = None
        for root in roots:
            if abs(root.imag) > _IMAGINARY * scale:
                continue
            s = root.real
            for _ in range(3):  # Newton on the expanded quartic
                slope = P.polyval(s, P.polyder(coefficients))
                if slope == 0.0:
                    break
                step = P.polyval(s, coefficients) / slope
                if abs(step) > 1e-3 * scale:  # near a double root: Newton would wander
                    break
                s -= step
            t = t0 + s
            if tmin < t < tmax and (best is None or t < best):
                best = t
        return None if best is None else (float(best), 0)

    def normal(self, p, index):
        """The outward unit normal at the world point ``p``: the quartic's gradient."""
        q = self.inverse[:3, :3] @ p + self.inverse[:3, 3]
        big, small = self.major, self.minor
        grad = 4 * (q @ q + big * big - small * small) * q
        grad[0] -= 8 * big * big * q[0]
        grad[2] -= 8 * big * big * q[2]
        n = self.inverse[:3, :3].T @ grad
        length = np.linalg.norm(n)
        return n / length if length > 0 else np.array([0.0, 1.0, 0.0])


def place_torus(definition: Torus, m: np.ndarray, material) -> ReferenceTorus:
    """The torus of ``definition`` placed by the world matrix ``m (4, 4)``."""
    return ReferenceTorus(np.linalg.inv(m), definition.major, definition.minor, material)


SURFACES = {Torus: place_torus}

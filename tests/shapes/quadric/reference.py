"""The ``Quadric`` of SPEC.md section 9 for the reference tracer, one ray at a time.

Re-derived from the contract alone, by another method than the renderer's kernel (which
expands the quadric symbolically about a shifted point and takes Press et al.'s roots):
here the implicit function itself, Q(x) = A x^2 + ... + J written out term by term, is
sampled along the ray and the restriction ``f(t) = Q(o + t d)``, a polynomial of degree
at most 2, is recovered by interpolation through three samples centred on the point of
the ray nearest the box's centre; ``numpy.roots`` gives its real roots (a vanishing
leading coefficient, within 1e-12 of the others, drops to the linear case). A root
counts if its point lies in the box and its t in range; the nearest such root is the
hit. The normal is the gradient of Q, written out by hand, carried by the inverse
transpose. Grazing rays (double roots) may disagree with the renderer, as the contract
allows; the renders that use this avoid them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raytracer.shapes.quadric import Quadric

_REAL = 1e-9  # a root whose imaginary part is below this (relative) is real
_LINEAR = 1e-12  # a leading coefficient this much smaller than the rest is zero


def implicit(c, x, y, z) -> float:
    """Q(x, y, z) = A x^2 + B y^2 + C z^2 + D xy + E xz + F yz + G x + H y + I z + J."""
    a, b, cc, d, e, f, g, h, i, j = c
    return (
        a * x * x
        + b * y * y
        + cc * z * z
        + d * x * y
        + e * x * z
        + f * y * z
        + g * x
        + h * y
        + i * z
        + j
    )


def gradient(c, x, y, z) -> np.ndarray:
    """(dQ/dx, dQ/dy, dQ/dz)."""
    a, b, cc, d, e, f, g, h, i, _ = c
    return np.array(
        [
            2 * a * x + d * y + e * z + g,
            2 * b * y + d * x + f * z + h,
            2 * cc * z + e * x + f * y + i,
        ]
    )


@dataclass
class ReferenceQuadric:
    """A placed quadric: its coefficients, its box, and ``inverse`` (object_from_world)."""

    inverse: np.ndarray  # (4, 4)
    coeffs: tuple
    lo: np.ndarray
    hi: np.ndarray
    material: object

    def nearest(self, origin, u, tmin, tmax):
        o = self.inverse[:3, :3] @ origin + self.inverse[:3, 3]
        d = self.inverse[:3, :3] @ u
        # Sample about the point of the ray nearest the box's centre, a box's size apart.
        centre, size = (self.lo + self.hi) / 2, float(np.linalg.norm(self.hi - self.lo))
        t0 = float((centre - o) @ d / (d @ d))
        step = size / float(np.linalg.norm(d))
        f = [implicit(self.coeffs, *(o + (t0 + k * step) * d)) for k in (-1, 0, 1)]
        # f(t0 + s step) = alpha s^2 + beta s + gamma through s = -1, 0, 1.
        alpha, beta, gamma = (f[0] + f[2]) / 2 - f[1], (f[2] - f[0]) / 2, f[1]
        scale = max(abs(alpha), abs(beta), abs(gamma))
        if scale == 0.0:
            return None  # the ray lies in the surface
        poly = [alpha, beta, gamma] if abs(alpha) > _LINEAR * scale else [beta, gamma]
        best = None
        for root in np.roots(poly) if len(poly) > 1 and poly[0] != 0 else []:
            if abs(root.imag) > _REAL * max(1.0, abs(root.real)):
                continue
            t = t0 + float(root.real) * step
            p = o + t * d
            if tmin < t < tmax and np.all(p >= self.lo) and np.all(p <= self.hi):
                if best is None or t < best[0]:
                    best = (t, 0)
        return best

    def normal(self, p, index):
        p_obj = self.inverse[:3, :3] @ p + self.inverse[:3, 3]
        n = self.inverse[:3, :3].T @ gradient(self.coeffs, *p_obj)
        return n / np.linalg.norm(n)


def place_quadric(definition: Quadric, m: np.ndarray, material) -> ReferenceQuadric:
    """The quadric ``definition`` placed by the world matrix ``m`` (4x4)."""
    b = np.array(definition.bounds, dtype=float)
    return ReferenceQuadric(np.linalg.inv(m), tuple(definition.coeffs), b[:3], b[3:], material)


SURFACES = {Quadric: place_quadric}

__all__ = ["SURFACES", "ReferenceQuadric", "gradient", "implicit", "place_quadric"]

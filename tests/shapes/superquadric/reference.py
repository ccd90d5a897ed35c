"""The ``Superquadric`` of SPEC.md section 9 for the reference tracer, one ray at a time.

An independent second reading of the contract, sharing nothing with
:mod:`raytracer.shapes.superquadric_kernel` but the scene model's definition type: the
surface is the implicit function exactly as SPEC.md writes it,

    F(x, y, z) = (|x|^(2/e) + |y|^(2/e))^(e/n) + |z|^(2/n) - 1,

in plain float64 powers (no logs, no gauge), and the first root along a ray is found by
a dense scan and bisection rather than by certificates:

* the ray is carried into the object's frame by the inverse of the instance matrix
  (the local direction is not unit, so ``t`` stays the world distance) and clipped to
  the box ``[-1, 1]^3`` (which holds the solid: each term of F is at most F + 1), grown
  by 1e-9 so that a rounded entry point is outside;
* F is sampled at ``SCAN`` evenly spaced points of the clipped span, at the ray's
  crossings of the planes ``x = 0``, ``y = 0``, ``z = 0``, and at points approaching
  each crossing geometrically (``span 2^-k``, k up to 45, from both sides): the thin
  parts of the solid (the creases of exponents above 2, the spikes along the axes)
  sit on those planes, where a plain scan would step over them;
* the first sample pair with a sign change (inside is ``F < 0``) is bisected 80 times
  (to the float64 resolution of t).

A thin part of the solid narrower than the scan's spacing away from every plane would
be missed; the renderer's kernel certifies its search instead. Normals are the
gradient of F through the inverse transpose; where a power of zero with a negative
exponent makes it infinite (a crease or a spike's tip), the radial direction is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raytracer.shapes.superquadric import SuperquadricDefinition

SCAN = 400  # evenly spaced samples of the span
APPROACH = 45  # samples approaching each plane crossing from each side
BISECTIONS = 80
BOX = 1.0 + 1e-9


def implicit(p: np.ndarray, e: float, n: float) -> np.ndarray:
    """``F`` at object-space points ``p (3, ...)`` (SPEC.md section 9, minus 1)."""
    x, y, z = np.abs(p)
    with np.errstate(over="ignore", under="ignore"):
        return (x ** (2.0 / e) + y ** (2.0 / e)) ** (e / n) + z ** (2.0 / n) - 1.0


def box_span(o: np.ndarray, d: np.ndarray, tmin: float, tmax: float) -> tuple[float, float]:
    """The part of ``(tmin, tmax)`` where ``o + t d`` is in the (slightly grown) box."""
    lo, hi = tmin, tmax
    for oi, di in zip(o, d, strict=True):
        if di == 0.0:
            if abs(oi) > BOX:
                return 1.0, 0.0
            continue
        t1, t2 = (-BOX - oi) / di, (BOX - oi) / di
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    return lo, hi


def samples(o: np.ndarray, d: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The scan's sample distances in ``[lo, hi]``, sorted."""
    span = hi - lo
    ts = [np.linspace(lo, hi, SCAN)]
    steps = span * 2.0 ** -np.arange(1, APPROACH + 1)
    for oi, di in zip(o, d, strict=True):
        if di != 0.0:
            tc = -oi / di
            if lo < tc < hi:
                ts.append(np.array([tc]))
                ts.append(np.clip(tc - steps, lo, hi))
                ts.append(np.clip(tc + steps, lo, hi))
    return np.unique(np.concatenate(ts))


def first_root(o, d, e, n, tmin, tmax) -> float | None:
    """The first t in ``(tmin, tmax)`` where ``o + t d`` crosses ``F = 0``, or None."""
    lo, hi = box_span(o, d, tmin, tmax)
    if not lo < hi:
        return None
    ts = samples(o, d, lo, hi)
    inside = implicit(o[:, None] + ts * d[:, None], e, n) < 0.0
    change = np.flatnonzero(inside[1:] != inside[:-1])
    if not change.size:
        return None
    k = int(change[0])
    a, b, inside_a = float(ts[k]), float(ts[k + 1]), bool(inside[k])
    for _ in range(BISECTIONS):
        mid = 0.5 * (a + b)
        if mid in (a, b):
            break
        if (implicit(o + mid * d, e, n) < 0.0) == inside_a:
            a = mid
        else:
            b = mid
    t = 0.5 * (a + b)
    return t if tmin < t < tmax else None


def gradient(p: np.ndarray, e: float, n: float) -> np.ndarray:
    """The gradient of F at an object-space point (the radial direction where infinite)."""
    x, y, z = np.abs(p)
    sx, sy, sz = np.sign(p)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = x ** (2.0 / e) + y ** (2.0 / e)
        outer = (2.0 / n) * s ** (e / n - 1.0)
        g = np.array(
            [
                outer * x ** (2.0 / e - 1.0) * sx,
                outer * y ** (2.0 / e - 1.0) * sy,
                (2.0 / n) * z ** (2.0 / n - 1.0) * sz,
            ]
        )
    if not np.all(np.isfinite(g)) or not np.any(g):
        return p / np.linalg.norm(p)
    return g


@dataclass
class ReferenceSuperquadric:
    """A placed superquadric: the unit solid under the affine map ``linear x + offset``."""

    inverse: np.ndarray  # inverse of the 3x3 linear part
    offset: np.ndarray
    e: float
    n: float
    material: object

    def nearest(self, origin, u, tmin, tmax):
        """The first hit ``(t, 0)`` of a unit-direction ray with ``tmin < t < tmax``."""
        o = self.inverse @ (origin - self.offset)
        d = self.inverse @ u
        t = first_root(o, d, self.e, self.n, tmin, tmax)
        return None if t is None else (t, 0)

    def normal(self, p, index):
        """The outward unit normal at ``p``: the gradient through the inverse transpose."""
        g = gradient(self.inverse @ (p - self.offset), self.e, self.n)
        w = self.inverse.T @ g
        return w / np.linalg.norm(w)


def place(definition: SuperquadricDefinition, m: np.ndarray, material) -> ReferenceSuperquadric:
    """The superquadric of ``definition`` placed by the 4x4 world matrix ``m``."""
    inverse = np.linalg.inv(m[:3, :3])
    return ReferenceSuperquadric(inverse, m[:3, 3].copy(), definition.e, definition.n, material)


SURFACES = {SuperquadricDefinition: place}

__all__ = ["SURFACES", "first_root", "gradient", "implicit", "place"]

"""The kernel the ``Cylinder`` and ``Cone`` kinds share: rays against canonical solids.

Each kind (:mod:`.axial`) keeps its primitives as a canonical solid under an
affine map: the cylinder ``x^2 + y^2 <= 1``, ``0 <= z <= 1`` (:mod:`.cylinder`),
the cone ``x^2 + y^2 <= (1 - z)^2``, ``0 <= z <= 1``, apex at ``z = 1``
(:mod:`.cone`); each the intersection of an infinite solid of revolution (its
*profile*: :class:`Profile`) with the slab ``0 <= z <= 1``, whose planes carry
the caps.

The method (:func:`intersect`): a world ray ``o + t d`` maps to ``o' + t d'`` with
the same ``t``. The profile gives the interval of ``t`` on which the line is
inside its infinite solid (two roots of a quadratic in the stable form of
:mod:`.ellipsoids`: a cancellation-free discriminant, Press et al.'s roots),
the slab gives ``[s0, s1]`` from the two plane crossings ``-o'_z / d'_z`` and
``(1 - o'_z) / d'_z``. Then

* a closed solid is convex: the line is inside it on ``[max(lo, s0), min(hi, s1)]``,
  and the hit is that interval's first end in range. One comparison decides hit
  or miss, so a ray through the rim of a cap cannot slip between the cap and the
  side (the test is watertight), and the caps are exact: their crossing's sign
  is that of ``o'_z``, rounded once;
* an open solid (``(open 1)``) has no caps: its hits are the ends ``lo`` and
  ``hi`` that lie in the slab.

Empty intervals are NaN, so they fail every comparison and need no mask.
Every broadcast form runs the same arithmetic on each element, so the BVH's
pair tests and brute force agree to the bit.

Error bound (:func:`surface`): the hit point is re-projected onto the part it is
nearest to (the side or a cap), which puts it on the canonical surface to a few
ulps whatever the error of ``t``; its band is pbrt-v4's transform error of that
point, plus the rounding of a spawned origin mapped back to object space, the
mismatch of the two independently rounded maps (:func:`inverse_mismatch`) and
the profile's own test there, converted to world distance along the normal and
doubled (as for ellipsoids). All arrays are component-major ``(3, N)``, in the
world's dtype (float64 or float32).
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma

__all__ = ["Profile", "end_disc_bounds", "intersect", "inverse_mismatch", "press_roots", "surface"]

# The side of a closed solid a hit is on, as :func:`surface` classifies it.
SIDE, BOTTOM, TOP = 0, 1, 2


class Profile(Protocol):
    """The lateral surface of a kind: an infinite solid of revolution about the z axis.

    Attributes
    ----------
    top_radius : float
        The solid's radius at ``z = 1`` (cylinder 1, cone 0): whether there is a
        top cap, and how far the solid reaches there (for bounds).
    """

    top_radius: ClassVar[float]

    def inside(self, o: list[NDArray], d: list[NDArray]) -> tuple[NDArray, NDArray]:
        """The interval ``[lo, hi]`` of ``t`` on which ``o + t d`` is inside the solid.

        ``o`` and ``d`` are the object-space ray's three component arrays; the
        ends may be infinite, and NaN where the line is never inside.
        """
        ...

    def side_distance(self, p: NDArray) -> NDArray:
        """An estimate of the object-space distance of points ``p (3, N)`` from the side."""
        ...

    def project_side(self, p: NDArray) -> tuple[NDArray, NDArray]:
        """Points ``p (3, N)`` moved onto the side, and the unit object-space normals there."""
        ...


def press_roots(a: NDArray, b: NDArray, c: NDArray, disc: NDArray) -> tuple[NDArray, NDArray]:
    """Both roots of ``a t^2 + 2 b t + c``, smaller first, by Press et al.'s formula.

    Parameters
    ----------
    a, b, c : arrays
        The half-b quadratic's coefficients (``a`` may be zero or negative).
    disc : array
        ``b^2 - a c``, computed in a cancellation-free form by the caller.

    Returns
    -------
    lo, hi : arrays
        The roots ``q / a`` and ``c / q`` with ``q = -(b + sign(b) sqrt(disc))``,
        ordered; NaN where ``disc < 0``. ``a = 0`` gives the linear root and an
        infinite one; ``q = 0`` (a double root where ``b = 0``) gives ``0 / a`` twice.
        A root beyond the dtype's range (a direction so short that ``|c / q|`` or
        ``|q / a|`` exceeds it) is ``+-inf``, its correct rounding: never in range.

    Examples
    --------
    >>> lo, hi = press_roots(np.array([1.0]), np.array([-3.0]), np.array([8.0]), np.array([1.0]))
    >>> lo.tolist(), hi.tolist()
    ([2.0], [4.0])
    """
    # Overflow is not an error here: a quotient past the largest float is a root that
    # far away, rounded to +-inf as IEEE does, like the infinite root of a = 0.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        q = np.sqrt(disc)  # NaN where the line misses: NaN marks an empty interval
        np.copysign(q, b, out=q)
        q += b
        np.negative(q, out=q)
        first = q / a
        second = c / q
    double = q == 0
    if double.any():
        second = np.where(double, first, second)
    return np.fmin(first, second), np.fmax(first, second, out=second)


def intersect(
    profile: Profile,
    closed: bool,
    object_from_world: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on canonical solids, for every broadcast combination.

    Parameters
    ----------
    profile : Profile
        The kind's lateral surface.
    closed : bool
        With caps (a solid) or without (``(open 1)``).
    object_from_world : (..., 3, 4) float
        Maps from world space to each primitive's canonical frame; give
        ``(P, 1, 3, 4)`` with ``origins (3, N)`` for every primitive against every
        ray, or ``(M, 3, 4)`` with ``(3, M)`` for M (primitive, ray) pairs.
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Ray directions, any non-zero length.
    t_min, t_max : (...) float or float
        Only hits with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The nearest hit in range; ``inf`` where none.
    """
    o = vecmath.affine_rows(object_from_world, origins, translate=True)
    d = vecmath.affine_rows(object_from_world, directions, translate=False)
    lo, hi = profile.inside(o, d)
    s0, s1 = _slab(o[2], d[2])
    with np.errstate(invalid="ignore"):
        if closed:
            enter = np.maximum(lo, s0)
            leave = np.minimum(hi, s1)
            t = np.where(enter > t_min, enter, leave)
            hit = enter <= leave
            hit &= t > t_min
        else:
            # The side alone: each end of the interval is a crossing, if it is in the slab.
            first = (lo >= s0) & (lo <= s1) & (lo > t_min)
            t = np.where(first, lo, hi)
            hit = first | ((hi >= s0) & (hi <= s1) & (hi > t_min))
        hit &= t < t_max
    return np.where(hit, t, np.inf)


def _slab(oz: NDArray, dz: NDArray) -> tuple[NDArray, NDArray]:
    """The interval of ``t`` on which ``oz + t dz`` is in ``[0, 1]``.

    ``dz = 0`` gives ``[-inf, inf]`` inside the slab and an infinite (never
    reached) interval outside it; a ray in a cap's plane (``oz`` exactly 0 or 1)
    grazes the solid and gets an unreachable one too (0/0 is dropped by fmin). A
    crossing past the dtype's range (a tiny ``dz``) overflows to its rounding, +-inf.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        bottom = np.divide(-oz, dz)
        top = np.divide(1.0 - oz, dz)
    return np.fmin(bottom, top), np.fmax(bottom, top, out=top)


def surface(
    profile: Profile,
    closed: bool,
    world_from_object: NDArray,
    object_from_world: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
    mismatch: NDArray | None = None,
) -> Surface:
    """Hit points, normals and error bands of rays on the solids they hit.

    Parameters
    ----------
    profile : Profile
    closed : bool
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the primitive each ray hit.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.
    mismatch : (N, 3, 4) float or None
        :func:`inverse_mismatch` of each hit's maps (None: computed here).

    Returns
    -------
    Surface

    Notes
    -----
    The object-space point ``o' + t d'`` is put on the part it is nearest to
    (the side, or a cap where the solid is closed) and moved onto it: a cap point
    gets ``z`` exactly 0 or 1 (and is pulled in to the rim if rounding put it
    outside), a side point the profile's projection. Its error is then at most
    ``gamma_8 (|p_i| + 1)`` per component. Mapping it to world space adds pbrt's
    ``gamma_3 (sum_j |W_ij p_j| + |W_i3|)``; a spawned origin mapped back to
    object space by every test rounds again (``gamma_4`` of the terms of
    ``A x + a``), the two maps are each other's inverse only to rounding (the
    flattener inverts W in floating point: :func:`inverse_mismatch`, about
    ``u cond(W)``), and the side's or slab's test evaluates the canonical surface
    with a few more roundings (``2 gamma_4``). Object-space distances along the
    unit normal ``n`` become world distances divided by ``|L^T n|``, as for
    ellipsoids; the sum is doubled to spare.
    """
    dtype = t.dtype
    o = vecmath.transform_points(object_from_world, origins)
    d = vecmath.transform_vectors(object_from_world, directions)
    p_raw = o + t * d
    p_obj, n_obj = profile.project_side(p_raw)
    if closed:
        p_obj, n_obj = _caps(profile, p_raw, p_obj, n_obj)

    point = vecmath.transform_points(world_from_object, p_obj)
    normal_raw = vecmath.transpose_vectors(object_from_world, n_obj)
    normal, normal_length = vecmath.safe_normalize(normal_raw)

    g3, g8 = gamma(3, dtype), gamma(8, dtype)
    point_error = g8 * (np.abs(p_obj) + 1.0)
    abs_world = np.abs(world_from_object[..., :3])
    world_error = vecmath.transform_vectors(abs_world, g3 * np.abs(p_obj) + (1 + g3) * point_error)
    world_error += g3 * np.abs(np.moveaxis(world_from_object[..., 3], -1, 0))
    along_normal = vecmath.dot(np.abs(normal), world_error)
    back_error = gamma(4, dtype) * vecmath.transform_points(
        np.abs(object_from_world), np.abs(point)
    )
    if mismatch is None:
        mismatch = inverse_mismatch(world_from_object, object_from_world)
    back_error += vecmath.transform_points(mismatch, np.abs(p_obj))
    across = vecmath.dot(np.abs(n_obj), back_error) + 2 * gamma(4, dtype)
    band = 2.0 * (along_normal + across / np.maximum(normal_length, np.finfo(dtype).tiny))
    return Surface(point=point, normal=normal, band=band)


def inverse_mismatch(world_from_object: NDArray, object_from_world: NDArray) -> NDArray:
    """How far ``object_from_world`` is from inverting ``world_from_object``, as a bound.

    Parameters
    ----------
    world_from_object, object_from_world : (..., 3, 4) float
        A primitive's two maps, each rounded on its own.

    Returns
    -------
    (..., 3, 4) float
        ``[E | e]`` with ``|O(W(x)) - x| <= E |x| + e`` componentwise, for the exact
        compositions of the float maps: the computed residuals ``|O_L W_L - I|`` and
        ``|O_L w + o|``, plus ``gamma_3`` of their terms for their own rounding.
        About ``u cond(W)``: what the surface the tests intersect (through O) and
        the one the hit points are put on (through W) differ by.
    """
    dtype = world_from_object.dtype
    g3 = gamma(3, dtype)
    w_lin, w_t = world_from_object[..., :3], world_from_object[..., 3:]
    o_lin, o_t = object_from_world[..., :3], object_from_world[..., 3:]
    linear = np.abs(o_lin @ w_lin - np.eye(3, dtype=dtype)) + g3 * (np.abs(o_lin) @ np.abs(w_lin))
    linear += np.finfo(dtype).eps  # the subtraction of I
    shift = np.abs(o_lin @ w_t + o_t) + g3 * (np.abs(o_lin) @ np.abs(w_t) + np.abs(o_t))
    return np.concatenate([linear, shift], axis=-1)


def _caps(
    profile: Profile, p_raw: NDArray, p_side: NDArray, n_side: NDArray
) -> tuple[NDArray, NDArray]:
    """Where a cap is nearer than the side, the point moved onto that cap and its normal."""
    z = p_raw[2]
    side = profile.side_distance(p_raw)
    to_top = np.abs(z - 1.0) if profile.top_radius > 0 else np.full_like(z, np.inf)
    part = np.where(np.abs(z) < side, BOTTOM, SIDE)
    part = np.where(to_top < np.minimum(side, np.abs(z)), TOP, part)
    on_cap = part != SIDE
    if not on_cap.any():
        return p_side, n_side
    # On a cap: z exact, and pulled in to the rim if rounding left it outside.
    rho = np.hypot(p_raw[0], p_raw[1])
    top = part == TOP
    rim = np.where(top, profile.top_radius, 1.0).astype(z.dtype)
    # Divided only where used: rim / rho overflows for a subnormal rho (well inside).
    outside = rho > rim
    pull = np.divide(rim, rho, out=np.ones_like(rho), where=outside)
    cap_point = np.stack([p_raw[0] * pull, p_raw[1] * pull, top.astype(z.dtype)])
    zeros = np.zeros_like(z)
    cap_normal = np.stack([zeros, zeros, np.where(top, 1.0, -1.0).astype(z.dtype)])
    return np.where(on_cap, cap_point, p_side), np.where(on_cap, cap_normal, n_side)


def end_disc_bounds(world: NDArray, top_radius: float) -> tuple[NDArray, NDArray]:
    """Boxes of canonical solids under ``(P, 3, 4)`` maps: the boxes of their end discs.

    A solid is the convex hull of its end discs (the unit disc at ``z = 0``, and
    the disc of radius ``top_radius`` at ``z = 1``), so its box is the union of
    theirs; a disc's half extent on axis i is ``|(W_i0, W_i1)|`` times its radius.
    The boxes are grown by a few ulps of their size, for the rounding of that sum.
    """
    centre0 = world[:, :, 3]
    centre1 = centre0 + world[:, :, 2]
    half = np.sqrt(world[:, :, 0] ** 2 + world[:, :, 1] ** 2)
    lo = np.minimum(centre0 - half, centre1 - top_radius * half)
    hi = np.maximum(centre0 + half, centre1 + top_radius * half)
    pad = gamma(4, world.dtype) * np.maximum(np.abs(lo), np.abs(hi))
    return lo - pad, hi + pad

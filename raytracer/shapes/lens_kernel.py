"""Ray-lens intersection in object space: the span a ray spends inside two balls.

A lens of radius r and width w (docs/contract.md section 9) is the intersection
of the balls of radius r centred at ``(0, 0, +h)`` and ``(0, 0, -h)``,
``h = r - w/2``. Dividing by r, every lens is the intersection of two *unit*
balls centred at ``(0, 0, +k)`` and ``(0, 0, -k)`` with ``k = 1 - w/(2r)`` in
``[0, 1)``, under the instance's affine map (which absorbs the factor r), so a
world ray ``o + t d`` is carried into that frame as ``o' + t d'`` (the same t)
and solved there, as :mod:`raytracer.shapes.ellipsoids` solves spheres.

Method
------
Each ball gives the ray its span ``[t_in, t_out]``: the two roots of
``|o' + t d' - c|^2 = 1`` in the stable form of the sphere kernels (Hearn and
Baker's discriminant ``a (1 - |l|^2)``, ``l`` the centre's offset from the ray
line; Press et al.'s roots ``q / a`` and ``C / q``). The ray's span in the
lens is the intersection of the two spans, ``[max t_in, min t_out]``: where it
is non-empty, the hit is its entry if that lies after ``t_min``, else its exit
(a ray from inside the lens). Nothing divides two nearly equal numbers, the rim
included: a ray through the rim, where the faces meet at a sharp edge, has
``max t_in`` and ``min t_out`` nearly equal, and is a hit or a miss by their
comparison alone, with no NaN; a lens of width 2r (both balls the same sphere)
and a thin one (``w = 1e-3 r``) run through the same arithmetic.

Faces: the face on the ``z < 0`` side belongs to the ball centred at ``+k``
(its lowest point is ``k - 1 = -w/(2r)``), the ``z > 0`` face to the ball at
``-k``. Each face's normal is its own sphere's outward normal; :func:`surface`
tells the faces apart by the sign of the hit point's z (on the rim, where
z = 0, the two spheres meet and either is right to within rounding).

Error bound
-----------
The same as the ellipsoid kernel's, per face: the object-space hit point is
re-projected onto its face's unit sphere (radial error ``gamma_5``), mapped to
world space (``gamma_3`` of the map's terms); the band adds the rounding the
intersection test will do when a spawned origin is mapped back (``gamma_3`` of
the terms of ``O x``, one more rounding for the offset centre), converted to a
world distance along the normal, and doubles the sum. Distances: t is within
``64 u X / (|d'| cos)`` of the exact crossing, ``X = |O| |o| + |O_3| + t |d'| + 1``
the size of the object-space coordinates added up and cos the angle's cosine
at the face (tests/shapes/lens/test_robustness.py; about ``2 u X / (|d'| cos)``
measured), except for rays within that of grazing a face or of the rim, where
either answer is right.

Arrays are component-major and broadcast as in :mod:`raytracer.shapes.ellipsoids`:
maps ``(L, 1, 3, 4)`` with ``k (L, 1)`` against rays ``(3, N)`` give ``(L, N)``;
``(M, 3, 4)`` with ``(M,)`` against ``(3, M)`` give ``(M,)``. Every element goes
through the same roundings either way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma


def ball_span(
    o: list[NDArray], d: list[NDArray], a: NDArray, centre_z: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """The span of rays inside the unit ball centred at ``(0, 0, centre_z)``.

    Parameters
    ----------
    o, d : list of three (...) float
        Object-space ray origins and directions, component by component.
    a : (...) float
        ``d . d``.
    centre_z : (...) float
        The ball's centre on the z axis.

    Returns
    -------
    t_in, t_out : (...) float
        The two roots, ``t_in <= t_out``; NaN for a tangent ray through its
        closest point (``q = 0``), which fails every comparison.
    meets : (...) bool
        Where the discriminant is non-negative.
    """
    fz = o[2] - centre_z
    b = o[0] * d[0]
    b += o[1] * d[1]
    b += fz * d[2]
    c = o[0] * o[0]
    c += o[1] * o[1]
    c += fz * fz
    c -= 1.0
    # Distance of the ray line from the centre, squared, without cancellation
    # (Hearn and Baker): |f - (b / a) d|^2. A zero direction (a = 0, masked by
    # the caller) divides by 1 instead, so that nothing here is NaN.
    a = np.where(a > 0, a, 1.0)
    beta = b / a
    closest = np.square(o[0] - beta * d[0])
    closest += np.square(o[1] - beta * d[1])
    closest += np.square(fz - beta * d[2])
    disc = np.subtract(1.0, closest, out=closest)
    meets = disc >= 0
    root = np.multiply(a, disc, out=disc)
    np.sqrt(np.maximum(root, 0.0, out=root), out=root)
    q = np.copysign(root, b, out=root)
    q += b
    np.negative(q, out=q)
    # q = 0 (a tangent ray through its closest point, c = 0 too) gives 0/0: the
    # NaN fails every comparison, so the lane is a miss, as a double root is allowed
    # to be. A root beyond the float range (a direction of length ~1e-300) is inf.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        near = c / q
        far = np.divide(q, a, out=q)
    return np.minimum(near, far), np.maximum(near, far, out=far), meets


def intersect(
    object_from_world: NDArray,
    k: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on lenses, for every broadcast combination.

    Parameters
    ----------
    object_from_world : (..., 3, 4) float
        Maps from world space to each lens's frame (unit balls at ``z = +-k``).
    k : (...) float
        Each lens's ball offset, ``1 - w / (2 r)``, in ``[0, 1)``.
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Ray directions, any non-zero length (zero: no hit).
    t_min, t_max : (...) float or float
        Only hits with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The nearest crossing of the lens's surface in range; ``inf`` where none.

    Examples
    --------
    The default lens (r = 1, w = 0.5) seen along its axis: its near face is at z = 0.25.

    >>> unit = np.eye(3, 4)[None, None]
    >>> o, d = np.array([[0.0], [0.0], [5.0]]), np.array([[0.0], [0.0], [-1.0]])
    >>> intersect(unit, np.array([[0.75]]), o, d, 0.0, np.inf).tolist()
    [[4.75]]
    """
    o = vecmath.affine_rows(object_from_world, origins, translate=True)
    d = vecmath.affine_rows(object_from_world, directions, translate=False)
    return intersect_object(o, d, k, t_min, t_max)


def intersect_object(
    o: list[NDArray], d: list[NDArray], k: NDArray, t_min: NDArray | float, t_max: NDArray | float
) -> NDArray:
    """:func:`intersect` on rays already in the lenses' frames: three rows each."""
    a = vecmath.dot(d, d)
    in_low, out_low, meets_low = ball_span(o, d, a, k)  # the z < 0 face's ball
    in_high, out_high, meets_high = ball_span(o, d, a, -k)  # the z > 0 face's ball
    entry = np.maximum(in_low, in_high, out=in_low)
    exit_ = np.minimum(out_low, out_high, out=out_low)
    valid = a > 0  # a zero (or underflowed) direction never hits
    valid &= meets_low
    valid &= meets_high
    valid &= entry <= exit_  # the two spans overlap: the ray passes through the lens
    # The entry if it is in front, else the exit (the ray starts inside).
    t = np.where(entry > t_min, entry, exit_)
    valid &= exit_ > t_min
    valid &= t < t_max
    return np.where(valid, t, np.inf)


def surface(
    world_from_object: NDArray,
    object_from_world: NDArray,
    k: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
) -> Surface:
    """Hit points, normals and error bands of rays on the lenses they hit.

    Parameters
    ----------
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the lens each ray hit.
    k : (N,) float
        Its ball offset.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.

    Returns
    -------
    Surface

    Notes
    -----
    The face is the one on the hit point's side of ``z = 0``: its sphere is
    centred at ``c = (0, 0, k)`` for ``z < 0`` and ``(0, 0, -k)`` for ``z >= 0``.
    The point is re-projected onto that sphere, ``c + (p - c) / |p - c|``, and
    its error bounded as in :func:`raytracer.shapes.ellipsoids.surface`, with
    one more rounding for the offset centre in each direction.
    """
    o = vecmath.transform_points(object_from_world, origins)
    d = vecmath.transform_vectors(object_from_world, directions)
    return surface_object(world_from_object, object_from_world, k, o, d, t)


def surface_object(
    world_from_object: NDArray,
    object_from_world: NDArray,
    k: NDArray,
    o: NDArray,
    d: NDArray,
    t: NDArray,
) -> Surface:
    """:func:`surface` given the rays in the lenses' frames, ``o``, ``d (3, N)``."""
    dtype = t.dtype
    p = o + t * d
    centre_z = np.where(p[2] < 0, k, -k)
    f = p
    f[2] -= centre_z
    f /= vecmath.norm(f)  # the unit offset from the face's centre: its outward normal
    p_obj = f.copy()
    p_obj[2] += centre_z

    point = vecmath.transform_points(world_from_object, p_obj)
    # A normal is a covector: through the transpose of object_from_world's linear part.
    normal, normal_length = vecmath.safe_normalize(vecmath.transpose_vectors(object_from_world, f))

    g1, g3, g5 = gamma(1, dtype), gamma(3, dtype), gamma(5, dtype)
    abs_f, abs_c = np.abs(f), np.abs(centre_z)
    # Error of the object point per component: gamma_5 |f| from the projection,
    # and the z addition of the centre.
    point_error = g5 * abs_f
    point_error[2] += g1 * (abs_f[2] + abs_c)
    abs_world = np.abs(world_from_object[..., :3])
    world_error = g3 * vecmath.transform_vectors(abs_world, np.abs(p_obj))
    world_error += g3 * np.abs(np.moveaxis(world_from_object[..., 3], -1, 0))
    world_error += (1 + g3) * vecmath.transform_vectors(abs_world, point_error)
    along_normal = vecmath.dot(np.abs(normal), world_error)
    # Object-space rounding when a spawned origin is mapped back and its offset
    # from the centre taken (o_z - c_z), as the intersection test does.
    back_error = g3 * vecmath.transform_points(np.abs(object_from_world), np.abs(point))
    back_error[2] += g1 * (np.abs(p_obj[2]) + abs_c)
    radial = vecmath.dot(abs_f, back_error) + 4 * g1
    band = 2.0 * (along_normal + radial / np.maximum(normal_length, np.finfo(dtype).tiny))
    return Surface(point=point, normal=normal, band=band)


def support(linear: NDArray, k: NDArray) -> NDArray:
    """Half extents of lenses' boxes: the support function along each world axis.

    Parameters
    ----------
    linear : (P, 3, 3) float
        Linear parts of world_from_object.
    k : (P,) float
        Ball offsets.

    Returns
    -------
    (P, 3) float
        ``max over the lens of x_i``, for the lens centred at the origin.

    Notes
    -----
    Along a unit direction v (a row of the linear part, normalised), the
    farthest point of the lens is the ball at ``-sign(v_z) k``'s own farthest
    point when that lies on the lens's face, which is when ``|v_z| >= k``:
    ``1 - k |v_z|``; otherwise it is on the rim, the circle of radius
    ``sqrt(1 - k^2)`` in the plane z = 0: ``sqrt(1 - k^2) sqrt(v_x^2 + v_y^2)``.
    The two agree where ``|v_z| = k``. Scaled by ``|row|``.

    Examples
    --------
    >>> support(np.eye(3)[None], np.array([0.75])).round(6).tolist()  # rim 0.661438, z 0.25
    [[0.661438, 0.661438, 0.25]]
    """
    length = np.sqrt(np.sum(linear**2, axis=2))  # (P, 3)
    vz = np.abs(linear[:, :, 2])
    vxy = np.sqrt(linear[:, :, 0] ** 2 + linear[:, :, 1] ** 2)
    kk = k[:, None]
    rim = np.sqrt((1 - kk) * (1 + kk))  # 1 - k^2 without cancellation near k = 1
    return np.where(vz >= kk * length, length - kk * vz, rim * vxy)

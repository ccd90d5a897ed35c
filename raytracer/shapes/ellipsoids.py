"""Ray-ellipsoid intersection in object space, robust to scale, distance and tangency.

An ellipsoid is the unit sphere under an affine map (a sphere instance whose
transform is not a rotation times a uniform scale), so a world ray
``o + t d`` is carried into the sphere's frame as ``o' + t d'`` (the same ``t``:
affine maps keep the parameter) and solved against ``|x| = 1`` there. The object
space direction ``d'`` is not unit length; nothing below assumes it is.

Numerics (docs/robustness.md sections 1.1-1.3, 3.7):

* the discriminant in Hearn and Baker's form, ``a (1 - |l|^2)`` with ``l`` the
  vector from the centre to the ray line's closest point, so a small or far
  sphere is not lost to cancellation in ``b^2 - a c``;
* the roots by Press et al.'s formula, ``q = -(b + sign(b) sqrt(disc))``, roots
  ``q / a`` and ``c / q``, so neither root is a difference of near-equal numbers;
* the hit point re-projected onto the unit sphere before it is mapped to world
  space, with a bound on its rounding error (pbrt-v4's ``pError``) that the
  spawned rays use to leave the surface (:func:`surface`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma, nearest_root


def intersect(
    object_from_world: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on ellipsoids, for every broadcast combination.

    The matrices' leading axes broadcast against the rays' trailing ones: give
    ``(L, 1, 3, 4)`` with ``origins (3, N)`` for every ellipsoid against every
    ray, or ``(M, 3, 4)`` with ``(3, M)`` for M (ellipsoid, ray) pairs.

    Parameters
    ----------
    object_from_world : (..., 3, 4) float
        Maps from world space to each ellipsoid's unit-sphere frame.
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Ray directions, any non-zero length.
    t_min, t_max : (...) float or float
        Only roots with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The smallest root in range; ``inf`` where none.

    Notes
    -----
    With ``a = d'.d'``, ``b = o'.d'``, ``c = o'.o' - 1``, the roots of
    ``a t^2 + 2 b t + c = 0`` are ``(-b -+ sqrt(b^2 - a c)) / a``. Writing
    ``l = o' - (b / a) d'`` gives ``b^2 - a c = a (1 - l.l)`` exactly, and ``l.l``
    is the squared distance of the ray line from the centre, which nothing large
    is subtracted from (Hearn and Baker; Ray Tracing Gems ch. 7).

    Examples
    --------
    >>> unit = np.eye(3, 4)[None, None]  # the unit sphere at the origin
    >>> o = np.array([[0.0], [0.0], [5.0]])
    >>> d = np.array([[0.0], [0.0], [-1.0]])
    >>> intersect(unit, o, d, 0.0, np.inf).tolist()
    [[4.0]]
    """
    m = object_from_world
    # The ray in the ellipsoid's frame, component by component (a shared origin
    # maps to one point per ellipsoid, and costs nothing per ray).
    o = vecmath.affine_rows(m, origins, translate=True)
    d = vecmath.affine_rows(m, directions, translate=False)
    return intersect_object(o, d, t_min, t_max)


def intersect_object(
    o: list[NDArray], d: list[NDArray], t_min: NDArray | float, t_max: NDArray | float
) -> NDArray:
    """:func:`intersect` on rays already in the unit sphere's frame: three rows each."""
    a = vecmath.dot(d, d)
    b = vecmath.dot(o, d)
    c = vecmath.dot(o, o)
    c -= 1.0
    valid = a > 0  # a zero (or underflowed) direction never hits

    # Distance of the ray line from the centre, squared, without cancellation.
    with np.errstate(divide="ignore", invalid="ignore"):  # a = 0 lanes: masked
        beta = b / a
    closest = np.zeros_like(a)
    tmp = np.empty_like(a)
    for oi, di in zip(o, d, strict=True):
        np.multiply(beta, di, out=tmp)
        np.subtract(oi, tmp, out=tmp)
        tmp *= tmp
        closest += tmp
    disc = np.subtract(1.0, closest, out=closest)
    valid &= disc >= 0

    root = np.multiply(a, disc, out=disc)
    np.sqrt(np.maximum(root, 0.0, out=root), out=root)
    q = np.copysign(root, b, out=root)
    q += b
    np.negative(q, out=q)
    return nearest_root(q, c, a, valid, t_min, t_max)


def surface(
    world_from_object: NDArray,
    object_from_world: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
) -> Surface:
    """Hit points, normals and error bands of rays on the spheres they hit.

    Parameters
    ----------
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the sphere each ray hit.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.

    Returns
    -------
    Surface

    Notes
    -----
    The object-space point ``o' + t d'`` is divided by its length, which puts it
    on the unit sphere to within ``gamma_5`` per component (pbrt-v4,
    ``Sphere::Intersect``) whatever the rounding of ``t``. Mapping it to world
    space adds pbrt's transform error, ``gamma_3 (sum_j |W_ij p_j| + |W_i3|)``.
    A spawned ray's origin is then mapped back into object space by every sphere
    test, which rounds again (``gamma_3`` of the terms of ``A x + a``); the band
    covers that too, converted to world distance along the normal, so that the
    spawned origin is outside the sphere in the arithmetic the test will do.
    """
    o = vecmath.transform_points(object_from_world, origins)
    d = vecmath.transform_vectors(object_from_world, directions)
    return surface_object(world_from_object, object_from_world, o, d, t)


def surface_object(
    world_from_object: NDArray, object_from_world: NDArray, o: NDArray, d: NDArray, t: NDArray
) -> Surface:
    """:func:`surface` given the rays in the spheres' frames, ``o``, ``d (3, N)``."""
    dtype = t.dtype
    p_obj = o + t * d
    p_obj /= vecmath.norm(p_obj)  # re-project onto the unit sphere

    point = vecmath.transform_points(world_from_object, p_obj)
    # A normal is a covector: n_world ~ L^T n_obj with L the linear part of
    # object_from_world, and on the unit sphere n_obj = p_obj.
    normal_raw = vecmath.transpose_vectors(object_from_world, p_obj)
    normal, normal_length = vecmath.safe_normalize(normal_raw)

    g3, g5 = gamma(3, dtype), gamma(5, dtype)
    abs_p_obj = np.abs(p_obj)
    # World-space error of the point, per component: sum_j |W_ij| |p_j| with the
    # point's own gamma_5, plus gamma_3 of the whole affine map's terms.
    abs_world = np.abs(world_from_object[..., :3])
    world_error = (g3 + (1 + g3) * g5) * vecmath.transform_vectors(abs_world, abs_p_obj)
    # gamma_3 |W_i3|: the translation's own terms.
    world_error += g3 * np.abs(np.moveaxis(world_from_object[..., 3], -1, 0))
    along_normal = vecmath.dot(np.abs(normal), world_error)
    # Object-space rounding when the spawned origin is mapped back, radially.
    back_error = g3 * vecmath.transform_points(np.abs(object_from_world), np.abs(point))
    radial = vecmath.dot(abs_p_obj, back_error) + 4 * gamma(1, dtype)
    band = 2.0 * (along_normal + radial / np.maximum(normal_length, np.finfo(dtype).tiny))
    return Surface(point=point, normal=normal, band=band)

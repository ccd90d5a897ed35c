"""Ray-torus intersection in object space: a quartic in closed form, polished on the surface.

The torus of :mod:`raytracer.shapes.torus` is kept in a frame where it is centred at
the origin around the y axis, scaled so that its outer radius ``R + r`` is 1 (so
``major + minor = 1``); an instance's map ``object_from_world`` carries a world ray
``o + t d`` there as ``o' + t d'`` (the same ``t``; ``d'`` is not unit length). Its
surface is the zero set of

    f(p) = (|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + z^2)
         = A(p) B(p),   A = (rho - R)^2 + y^2 - r^2,   B = A + 4 R rho,

with ``rho = sqrt(x^2 + z^2)``: ``A`` is the squared distance from the core circle
(radius R in the x-z plane) minus ``r^2``, ``B`` the same from the diametrically
opposite point of the circle. For ``R >= r`` only ``A`` vanishes (the tube);
for ``R < r`` (a spindle torus) ``B`` vanishes too, on the inner "lemon".

Method (:func:`intersect`), vectorised over every (torus, ray) element:

1. **Cull and shift.** The ray's origin moves to ``w``, the foot of the perpendicular
   from the torus's centre to the ray's line, and the parameter becomes the object
   space distance ``y`` from there. A ray that misses the bounding sphere
   (``|w| > 1``) or whose span in the slab ``|y| <= r`` and in ``(t_min, t_max)``
   is empty is dropped here; the rest are compacted. The shift is what keeps the
   quartic well scaled for a ray from far away (its coefficients are O(1) for
   any ray that reaches the torus), and measuring from the foot rather than from
   the ray's entry into the bounding box removes the cubic term (``w . u = 0``),
   which is exactly what Ferrari's depression ``x = y - c3 / 4`` would do, but in
   position space, without that step's rounding.
2. **Quartic in closed form.** ``f(w + y u) = y^4 + p y^2 + q y + r0`` with
   ``p = 2 (|w|^2 + R^2 - r^2) - 4 R^2 (u_x^2 + u_z^2)``,
   ``q = -8 R^2 (w_x u_x + w_z u_z)`` and ``r0 = f(w)`` (in the product form), solved
   by :func:`raytracer.shapes.quartic.depressed_quartic_roots` (Descartes through
   the resolvent cubic, written against cancellation).
3. **Newton polish.** Each real root is refined by a Newton step on ``f(w + y u)``,
   with ``f`` evaluated as the product ``A B`` and the polynomial's derivative
   ``4 y^3 + 2 p y + q``. Near the surface the expanded quartic is only known to
   about ``eps`` absolute, a position error of ``eps / r`` (object units); the
   product form's error is about ``eps`` in position, whatever ``r``, which is what
   keeps thin tubes exact. The closed form's simple roots are already good to
   ~1e-11, so one step (quadratic convergence) reaches rounding level. A root whose
   step is longer than ``1e-4 r`` did not converge (a complex pair that came out
   as a double root: a ray just missing the tube) and is dropped.
4. **Nearest root.** ``t = t_foot + y / |d'|``: the smallest inside ``(t_min, t_max)``
   by more than ``64 u (|t| + |t_foot|)``, a bound on its own rounding (pbrt takes
   a triangle hit only beyond its error bound the same way). That margin is also
   what keeps a shadow ray cast from a far point light from stopping on the very
   surface it was sent to (a torus is not convex, so it is not left out of its own
   points' shadow rays).

The arithmetic is float64 whatever the world's dtype (a float32 world's numbers
convert exactly; float32 is too short for a closed-form quartic, a known source of
lost and phantom torus hits, and Mitsuba 3 intersects in double on its CPU
variants for the same reason); distances are returned in the rays' dtype.

Error bound (object units, outer radius 1; ``u = 2^-53``; measured against mpmath in
``tests/shapes/torus/test_robustness.py``, 0 failures in ~10^4 rays of every kind):

* a reported hit point ``o' + t d'`` lies within ``16 u (1 + |o'|)`` of the surface;
* ``t`` is within ``1e-12 (1 + |o'| + |t d'|) + 1e-14 / s`` of the nearest exact root,
  ``s`` the distance to the next root (a simple root far from any other: ~1e-12);
* two roots closer than ``1e-6`` (a ray within about ``1e-13 / r`` of tangency to
  the tube) are a double root in all but name: such a ray may be reported as a hit
  or a miss (SPEC.md section 9: grazing rays may count as either), its hit anywhere
  along the pair's span (still on the surface, to the first bound). The two roots
  across a tube thinner than ``1e-5 R`` are that close: such tori lose hits
  (:mod:`raytracer.shapes.torus` warns when it reads one).

:func:`surface` re-projects the hit point onto the tube (exact up to a few ulps of
the outer radius) and reports a band that covers that, the map to world space, the
map back, and the kernel's own rounding of a spawned ray, so that a spawned ray
never meets the surface at its own point (it may meet the torus again elsewhere,
never nearer than ``2 rho sin(alpha)``, ``rho = min(r, R - r)`` the torus's reach and
``alpha`` the ray's angle with the tangent plane, except within ``1e-6 / rho`` rad of
that plane, where the two roots around the origin are a tie).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma
from raytracer.shapes.quartic import depressed_quartic_roots

# Newton steps after the closed form: its simple roots are good to ~1e-11 (object
# units), so one step (quadratic convergence) reaches rounding level; a second
# gains nothing measurable (tests/shapes/torus/test_robustness.py) and costs a fifth more.
NEWTON_STEPS = 1
# Slack of the bounding-sphere and slab culls, in object units: they only save
# work, so they may keep a little more than the torus.
CULL_SLACK = 1e-6
# A root counts only if Newton's last step moved it less than this share of the
# tube radius: the closed form's simple roots move ~1e-11, grazing pairs ~1e-8
# (object units); a phantom (a complex pair taken for a double root) jumps far.
CONVERGED = 1e-4
# A root counts only if it is inside (t_min, t_max) by more than this many units of
# rounding of |t| + |t_foot| (pbrt accepts a triangle hit only beyond its own error
# bound the same way).
RANGE_ULPS = 64


def _gather(x: NDArray, shape: tuple, flat: NDArray, coords: tuple) -> NDArray:
    """The elements at flat indices ``flat`` of ``x`` broadcast to ``shape``."""
    x = np.asarray(x)
    if x.shape == shape:
        return x.reshape(-1).take(flat)
    return np.broadcast_to(x, shape)[coords]


def implicit(px, py, pz, major, minor) -> NDArray:
    """The torus function ``f = A B`` at points ``(px, py, pz)``, in the product form.

    Parameters
    ----------
    px, py, pz : (...) float
        Object-space coordinates.
    major, minor : (...) float
        ``R`` and ``r`` of each torus.

    Returns
    -------
    (...) float
        ``((rho - R)^2 + y^2 - r^2) ((rho + R)^2 + y^2 - r^2)``: negative inside the
        solid, zero on the surface, equal to
        ``(|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + z^2)`` in exact arithmetic.

    Examples
    --------
    >>> float(implicit(1.25, 0.0, 0.0, 1.0, 0.25)), float(implicit(1.0, 0.0, 0.0, 1.0, 0.25)) < 0
    (0.0, True)
    """
    rho = np.sqrt(px * px + pz * pz)
    a = rho - major
    a *= a
    a += py * py
    a -= minor * minor
    return a * (a + 4 * major * rho)


def intersect(
    object_from_world: NDArray,
    major: NDArray,
    minor: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on tori, for every broadcast combination.

    The maps' leading axes broadcast against the rays' trailing ones, as in
    :func:`raytracer.shapes.ellipsoids.intersect`: ``(P, 1, 3, 4)`` maps with
    ``(P, 1)`` radii and ``origins (3, N)`` for every torus against every ray, or
    ``(M, 3, 4)`` with ``(M,)`` and ``(3, M)`` for M (torus, ray) pairs. Every
    element gets the same arithmetic either way.

    Parameters
    ----------
    object_from_world : (..., 3, 4) float
        Maps from world space to each torus's frame (outer radius 1).
    major, minor : (...) float
        ``R`` and ``r`` in that frame (``R + r = 1``).
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Ray directions, any non-zero length.
    t_min, t_max : (...) float or float
        Only roots with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The smallest root in range, in the rays' dtype; ``inf`` where none.

    Examples
    --------
    A ray down the x axis meets the torus ``R = 0.8, r = 0.2`` at ``x = 1``:

    >>> unit = np.eye(3, 4)[None, None]
    >>> o, d = np.array([[5.0], [0.0], [0.0]]), np.array([[-1.0], [0.0], [0.0]])
    >>> intersect(unit, np.full((1, 1), 0.8), np.full((1, 1), 0.2), o, d, 0.0, np.inf).tolist()
    [[4.0]]
    """
    out_dtype = np.result_type(origins, directions)
    m = np.asarray(object_from_world, dtype=np.float64)
    o = vecmath.affine_rows(m, np.asarray(origins, dtype=np.float64), translate=True)
    d = vecmath.affine_rows(m, np.asarray(directions, dtype=np.float64), translate=False)
    return intersect_object(o, d, major, minor, t_min, t_max, out_dtype)


def intersect_object(o, d, major, minor, t_min, t_max, out_dtype) -> NDArray:
    """:func:`intersect` on float64 rays already in the tori's frames: three rows each.

    ``out_dtype`` is the world rays' dtype, that of the distances returned.
    """
    major = np.asarray(major, dtype=np.float64)
    minor = np.asarray(minor, dtype=np.float64)
    t_min = np.asarray(t_min, dtype=np.float64)
    t_max = np.asarray(t_max, dtype=np.float64)

    # Zero, tiny or huge directions and origins give inf and NaN here: culled below.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # Shift the origin to the foot of the perpendicular from the centre.
        dd = vecmath.dot(d, d)
        t_foot = -vecmath.dot(o, d) / dd
        w = [oi + t_foot * di for oi, di in zip(o, d, strict=True)]
        ww = vecmath.dot(w, w)
        length = np.sqrt(dd)

        # Cull: the bounding sphere (the chord |y| <= h), the slab |w_y + y u_y| <= r,
        # and the ray's own range, all in y (object distance from the foot).
        half_chord = np.sqrt(np.maximum(1.0 + CULL_SLACK - ww, 0.0))
        uy = d[1] / length
        slab_a = (-minor - CULL_SLACK - w[1]) / uy
        slab_b = (minor + CULL_SLACK - w[1]) / uy
        flat = uy == 0  # parallel to the slab: inside it or not at all
        inside_slab = np.abs(w[1]) <= minor + CULL_SLACK
        lo = np.maximum(-half_chord, (t_min - t_foot) * length)
        hi = np.minimum(half_chord, (t_max - t_foot) * length)
        lo = np.where(flat, lo, np.maximum(lo, np.minimum(slab_a, slab_b)))
        hi = np.where(flat, hi, np.minimum(hi, np.maximum(slab_a, slab_b)))
        keep = (ww <= 1.0 + CULL_SLACK) & (lo <= hi) & (dd > 0) & np.isfinite(dd)
        keep &= ~flat | inside_slab
    shape = keep.shape
    out = np.full(shape, np.inf, dtype=out_dtype)
    where = np.flatnonzero(keep)
    if where.size == 0:
        return out
    coords = np.unravel_index(where, shape)

    def gather(x):
        return _gather(x, shape, where, coords)

    w = [gather(wi) for wi in w]
    length = gather(length)
    u = [gather(di) / length for di in d]
    t = _nearest_root(
        w,
        u,
        gather(major),
        gather(minor),
        gather(t_foot),
        length,
        gather(half_chord),
        gather(t_min),
        gather(t_max),
    )
    out.reshape(-1)[where] = t
    return out


def _nearest_root(w, u, major, minor, t_foot, length, half_chord, t_min, t_max) -> NDArray:
    """Solve, polish and choose the nearest root of the culled elements, all ``(M,)``."""
    # The depressed quartic in y (module notes, step 2).
    ww = vecmath.dot(w, w)
    r2 = major * major
    p = 2 * (ww + (r2 - minor * minor)) - 4 * r2 * (u[0] * u[0] + u[2] * u[2])
    q = -8 * r2 * (w[0] * u[0] + w[2] * u[2])
    r0 = implicit(w[0], w[1], w[2], major, minor)
    y = depressed_quartic_roots(p, q, r0)  # (4, M), NaN for complex roots

    # Newton on the product form of f along the ray (step 3).
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(NEWTON_STEPS):
            f = implicit(w[0] + y * u[0], w[1] + y * u[1], w[2] + y * u[2], major, minor)
            slope = (4 * y * y + 2 * p) * y + q
            step = np.where(slope != 0, f / slope, 0.0)
            y = y - step
        t = t_foot + y / length

        # The nearest root in range (step 4); NaN (a complex root, or a runaway
        # step) fails every comparison.
        margin = RANGE_ULPS * 2.0**-53 * (np.abs(t) + np.abs(t_foot))
        valid = (t > t_min + margin) & (t < t_max - margin)
        valid &= np.abs(y) <= half_chord + CULL_SLACK
        # A root whose step was still long did not converge: a near-double root
        # that is really a complex pair (a ray just missing the tube), which would
        # otherwise report a phantom hit wherever Newton threw it.
        valid &= np.abs(step) <= CONVERGED * minor
    return np.where(valid, t, np.inf).min(axis=0)


def surface(
    world_from_object: NDArray,
    object_from_world: NDArray,
    major: NDArray,
    minor: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
) -> Surface:
    """Hit points, normals and error bands of rays on the tori they hit.

    Parameters
    ----------
    world_from_object, object_from_world : (N, 3, 4) float
        The maps of the torus each ray hit.
    major, minor : (N,) float
        Its radii in object units (``R + r = 1``).
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect`.

    Returns
    -------
    Surface
        In the rays' dtype.

    Notes
    -----
    The object-space point ``o' + t d'`` is moved to the nearest point of the tube
    (or of the lemon, for a spindle torus, whichever of ``|A|``, ``|B|`` is
    smaller): with ``c`` the core circle's point in the plane through the y axis
    and the point, ``p <- c + r (p - c) / |p - c|``, and the outward normal is
    ``(p - c) / |p - c|`` (into the lemon on the lemon), computed from the offset
    ``rho - R`` (not from ``p - c`` as a difference of near-equal vectors), so
    neither cancels on a thin tube. This is the gradient of ``f`` up to a positive
    factor, taken to world space by the inverse transpose. The re-projected point
    is on the surface to ``gamma_8`` (object units, outer radius 1) per component.
    The band adds, as for ellipsoids, the map to world space, the map back when a
    spawned ray is tested, and the kernel's own rounding of that ray (the foot,
    ``t_foot + y / |d'|`` and ``f``: ``gamma_32`` object units), twice over.
    """
    dtype = np.result_type(origins, directions, t)
    ofw = np.asarray(object_from_world, dtype=np.float64)
    o = vecmath.transform_points(ofw, np.asarray(origins, dtype=np.float64))
    d = vecmath.transform_vectors(ofw, np.asarray(directions, dtype=np.float64))
    return surface_object(world_from_object, ofw, major, minor, o, d, t, dtype)


def surface_object(world_from_object, object_from_world, major, minor, o, d, t, dtype) -> Surface:
    """:func:`surface` given float64 rays in the tori's frames, ``o``, ``d (3, N)``.

    ``dtype`` is the world rays' dtype, that of the surface returned.
    """
    wfo = np.asarray(world_from_object, dtype=np.float64)
    ofw = np.asarray(object_from_world, dtype=np.float64)
    major = np.asarray(major, dtype=np.float64)
    minor = np.asarray(minor, dtype=np.float64)
    p = o + np.asarray(t, dtype=np.float64) * d

    # Re-project onto the tube (or the lemon) around the nearest core point.
    rho = np.sqrt(p[0] * p[0] + p[2] * p[2])
    on_axis = rho == 0  # any plane through the axis will do
    safe_rho = np.where(on_axis, 1.0, rho)
    ex = np.where(on_axis, 1.0, p[0] / safe_rho)
    ez = np.where(on_axis, 0.0, p[2] / safe_rho)
    near = rho - major
    far = rho + major
    r2 = minor * minor
    lemon = np.abs(far * far + p[1] * p[1] - r2) < np.abs(near * near + p[1] * p[1] - r2)
    offset = np.where(lemon, far, near)  # from the core point, along (ex, 0, ez)
    core = np.where(lemon, -major, major)
    dist = np.sqrt(offset * offset + p[1] * p[1])
    degenerate = dist == 0  # on the core circle itself: never a hit, but stay finite
    safe_dist = np.where(degenerate, 1.0, dist)
    radial = np.where(degenerate, 1.0, offset / safe_dist)
    vertical = np.where(degenerate, 0.0, p[1] / safe_dist)
    ring = core + minor * radial
    p_obj = np.stack([ring * ex, minor * vertical, ring * ez])
    side = np.where(lemon, -1.0, 1.0)  # the lemon's outward normal points into it
    n_obj = np.stack([side * radial * ex, side * vertical, side * radial * ez])

    point = vecmath.transform_points(wfo, p_obj)
    normal_raw = vecmath.transpose_vectors(ofw, n_obj)
    normal, normal_length = vecmath.safe_normalize(normal_raw)

    g3, g8, g32 = gamma(3, dtype), gamma(8, dtype), gamma(32, dtype)
    abs_linear = np.abs(wfo[..., :3])
    # World error per component: the map's own rounding of the point, the point's
    # own error (g8 object units per component) carried by |W|, and the translation.
    world_error = g3 * vecmath.transform_vectors(abs_linear, np.abs(p_obj))
    world_error += (1 + g3) * g8 * vecmath.transform_vectors(abs_linear, np.ones_like(p_obj))
    world_error += g3 * np.abs(np.moveaxis(wfo[..., 3], -1, 0))
    along_normal = vecmath.dot(np.abs(normal), world_error)
    # Object-space rounding when the spawned origin is mapped back, along the
    # normal, and the kernel's arithmetic on the shifted ray.
    back_error = g3 * vecmath.transform_points(np.abs(ofw), np.abs(point))
    radial_error = vecmath.dot(np.abs(n_obj), back_error) + g32 * (1 + vecmath.norm(np.abs(p_obj)))
    band = 2.0 * (along_normal + radial_error / np.maximum(normal_length, np.finfo(dtype).tiny))
    return Surface(point=point.astype(dtype), normal=normal.astype(dtype), band=band.astype(dtype))

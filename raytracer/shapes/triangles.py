"""Ray-triangle intersection, watertight, for meshes in world space.

The test is Woop, Benthin and Wald's (JCGT 2(1), 2013), as pbrt-v4 implements
it in ``IntersectTriangle`` (pbr-book.org/4ed, section 6.5.3): every vertex is
moved into a frame where the ray starts at the origin and runs along +z

1. translate by the ray origin, ``p_i - o``;
2. permute the axes so that the largest component of ``|d|`` becomes z
   (cyclically, which keeps handedness), so ``d_z`` is never small;
3. shear, ``x' = x - (d_x / d_z) z``, ``y' = y - (d_y / d_z) z``,
   ``z' = z / d_z``, which maps the ray to the +z axis;

and the ray hits the triangle where the origin of the (x', y') plane lies inside
the projected triangle: where the three 2D edge functions
``e0 = x1 y2 - y1 x2``, ``e1 = x2 y0 - y2 x0``, ``e2 = x0 y1 - y0 x1`` share a
sign (zero counts as inside). Each vertex's projected coordinates depend on that
vertex and the ray only, and an edge's function on its two endpoints only, and
``a b - c d`` is exactly the negative of ``c d - a b`` in IEEE arithmetic. So the
two triangles on either side of an edge see exactly opposite values there: a
ray can never pass between them (watertightness). ``t`` is then
``(e0 z0 + e1 z1 + e2 z2) / (e0 + e1 + e2)`` and the barycentrics ``e_i / det``.

Beyond pbrt:

* An edge function that rounds to exactly 0 (the ray meets an edge or vertex
  in floating point) is re-evaluated exactly: ``fl(ab) = fl(cd)`` then, and
  ``ab - cd`` is the difference of the two products' rounding errors, which
  Dekker's TwoProduct gives exactly (pbrt re-evaluates in double, which is exact
  only for float32 inputs; ``np.longdouble`` is not exact for float64, and is
  plain double on some platforms). A non-zero edge function always has the
  exact sign already, because rounding is monotonic. So every inside/outside
  decision here is exact for the projected coordinates, and a ray that truly
  misses a triangle by less than a rounding error is not reported as a hit.
* Degenerate triangles (zero area, repeated or collinear vertices, to within
  the rounding of their cross product; or non-finite vertices) are never hit:
  :func:`degenerate`. Directions of length zero never hit either.

Rounding bounds (pbrt-v4 section 6.8.4) make the acceptance conservative: a
hit counts only if ``t > delta_t``, a bound on the error of the computed ``t``,
so a ray that truly starts on or in front of a triangle's plane and leaves it
is never reported as hitting it at a tiny ``t``. Ray directions are unit vectors
(the tracer's always are), so ``t`` is a distance.

Floating-point hygiene: nothing divides by zero, and no operation is invalid
(NaN) or overflows for coordinates up to ~1e100, so the kernel runs under
``np.errstate(all="raise")``; the one thing not guarded is gradual underflow in
products of coordinates below ~1e-90 (subnormal results, harmless: no NaN, no
wrong sign), which ``under="raise"`` would report.

Arrays are component-major and broadcast as in :mod:`raytracer.shapes.spheres`:
vertices ``(3, L, 1)`` against rays ``(3, N)`` give ``(L, N)`` (every triangle
against every ray), ``(3, M)`` against ``(3, M)`` give ``(M,)`` (pairs); a
``(3, 1)`` origin is shared by every ray. Either way every element goes through
the very same sequence of roundings, so both forms give identical results. The
full-size work is the projection and the sign test; everything after it (``t``,
its error bound, the exact re-evaluation) runs only on the few elements that
pass the sign test.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.shapes.base import Surface
from raytracer.shapes.common import gamma

# ---------------------------------------------------------------------------------------
# The ray frame: permutation and shear


_NEXT_AXIS = np.array([1, 2, 0], dtype=np.intp)


def axes(directions: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The permutation of the ray frame: ``kz`` the axis of the largest ``|d_i|``.

    Parameters
    ----------
    directions : (3, ...) float

    Returns
    -------
    kx, ky, kz : (...) intp
        ``kz`` is the first axis where ``|d|`` is largest (as ``argmax``, but
        without its slow strided reduction); ``kx = kz + 1`` and
        ``ky = kz + 2`` (mod 3), a cyclic permutation, so the frame keeps its
        handedness.

    Examples
    --------
    >>> [k.tolist() for k in axes(np.array([[0.0, 1.0], [0.6, 0.0], [-0.8, 1.0]]))]
    [[0, 1], [1, 2], [2, 0]]
    """
    ax, ay, az = (np.abs(directions[i]) for i in range(3))
    two = az > ax
    two &= az > ay
    one = ay > ax
    one &= ay >= az
    kz = one.astype(np.intp)
    kz += two
    kz += two
    # A table look-up: ``(kz + 1) % 3`` and masked stores ran much slower.
    kx = _NEXT_AXIS.take(kz)
    ky = _NEXT_AXIS.take(kx)
    return kx, ky, kz


class _Picker:
    """Component ``k_j`` of each vector of ``x (3, ...)``, broadcast against ``k_j``.

    A flat ``take`` (much faster than ``take_along_axis`` or ``choose``): ``x``
    as ``(3 S,)`` and the index ``k_j S + position``. The index arrays depend
    only on the shape of ``x`` and the axis, so they are made once per call and
    shared by the three corners.
    """

    def __init__(self, k: tuple[NDArray, NDArray, NDArray]) -> None:
        self.k = k
        self.index: dict = {}

    def __call__(self, x: NDArray, j: int, out: NDArray | None = None) -> NDArray:
        inner = x.shape[1:]
        index = self.index.get((inner, j))
        if index is None:
            size = int(np.prod(inner, dtype=np.intp))
            index = self.k[j] * size + np.arange(size, dtype=np.intp).reshape(inner)
            self.index[inner, j] = index
        return np.ascontiguousarray(x).reshape(-1).take(index, out=out)


def shear_factors(dx: NDArray, dy: NDArray, dz: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """``s_x = -d_x / d_z``, ``s_y = -d_y / d_z``, ``s_z = 1 / d_z``; all 0 where ``d_z = 0``.

    ``d_z`` is the permuted (largest) component, so it is 0 only for a zero
    direction; zero factors then give ``t = 0``, which the ``t > delta_t`` test
    rejects, so such rays never hit (and nothing divides by zero).
    """
    zero = dz == 0
    if zero.any():
        safe = np.where(zero, 1, dz)
        sx, sy, sz = -dx / safe, -dy / safe, 1 / safe
        sz[zero] = 0  # dx = dy = 0 there already: |d_z| is the largest component
    else:
        sx = np.divide(dx, dz)
        np.negative(sx, out=sx)
        sy = np.divide(dy, dz)
        np.negative(sy, out=sy)
        sz = np.divide(1, dz)
    return sx, sy, sz


@dataclass
class _Frame:
    """Triangle vertices in the ray frame, translated and permuted (not yet sheared).

    ``x[i], y[i], z[i]`` are vertex i's coordinates, each of the broadcast shape
    of all the inputs; ``sx, sy, sz`` are the ray's shear factors (ray-shaped).
    """

    x: list[NDArray]
    y: list[NDArray]
    z: list[NDArray]
    sx: NDArray
    sy: NDArray
    sz: NDArray


def _frame(v: tuple[NDArray, NDArray, NDArray], origins: NDArray, directions: NDArray) -> _Frame:
    """Translate and permute the vertices ``v`` into each ray's frame (steps 1-2)."""
    # Mixed precisions compute in the wider one, in every form alike.
    dtype = np.result_type(*v, origins, directions)
    v = tuple(p.astype(dtype, copy=False) for p in v)
    origins, directions = origins.astype(dtype, copy=False), directions.astype(dtype, copy=False)
    pick = _Picker(axes(directions))
    d = [pick(directions, j) for j in range(3)]
    shared = all(s == 1 for s in origins.shape[1:])
    shape = np.broadcast_shapes(*(p.shape[1:] for p in v), origins.shape[1:], d[0].shape)
    # One block for the nine coordinates, block[j, i] = axis j of corner i: fewer,
    # larger allocations.
    block = np.empty((3, 3, *shape), dtype=dtype)
    o = None if shared else [pick(origins, j) for j in range(3)]
    for i, p in enumerate(v):
        if shared:
            # A shared origin: translate the few corners first, then spread them
            # over the rays (the same subtractions as picking first).
            moved = np.stack([p[c] - origins[c] for c in range(3)])
            for j in range(3):
                pick(moved, j, out=block[j, i])
        else:
            for j in range(3):
                pick(p, j, out=block[j, i])
                block[j, i] -= o[j]
    return _Frame(list(block[0]), list(block[1]), list(block[2]), *shear_factors(*d))


def _shear(f: _Frame) -> None:
    """Step 3 on x and y, in place: ``x += s_x z``, ``y += s_y z``."""
    tmp = np.empty_like(f.x[0])
    for i in range(3):
        f.x[i] += np.multiply(f.sx, f.z[i], out=tmp)
        f.y[i] += np.multiply(f.sy, f.z[i], out=tmp)


# The edge functions e_i belong to the edges opposite vertex i, directed
# (1 -> 2), (2 -> 0), (0 -> 1): e = x_p y_q - y_p x_q for the edge p -> q.
_EDGES = ((1, 2), (2, 0), (0, 1))


def _edge_functions(x: list[NDArray], y: list[NDArray]) -> NDArray:
    """``e_i = x_p y_q - y_p x_q`` for the edges of :data:`_EDGES`, as one ``(3, ...)`` array."""
    e = np.empty((3, *x[0].shape), dtype=x[0].dtype)
    tmp = np.empty_like(x[0])
    for i, (p, q) in enumerate(_EDGES):
        np.multiply(x[p], y[q], out=e[i])
        e[i] -= np.multiply(y[p], x[q], out=tmp)
    return e


def _inside(e0: NDArray, e1: NDArray, e2: NDArray) -> NDArray:
    """Whether the three edge functions share a sign (0 counts as either).

    Boolean temporaries (1 byte each) are faster than ``min`` and ``max`` of the
    floats. NaN counts as inside; the ``det`` test rejects it.
    """
    negative = e0 < 0
    negative |= e1 < 0
    negative |= e2 < 0
    positive = e0 > 0
    positive |= e1 > 0
    positive |= e2 > 0
    negative &= positive
    return ~negative


# ---------------------------------------------------------------------------------------
# Exact edge functions where they round to zero


def _product_error(a: NDArray, b: NDArray) -> NDArray:
    """``a b - fl(a b)`` exactly: Dekker's TwoProduct with Veltkamp's split.

    Exact barring overflow (``|a|, |b|`` beyond ~1e300 in float64) and underflow
    (products below ~1e-290); no fused multiply-add is needed (NumPy has none).
    T. J. Dekker, "A floating-point technique for extending the available
    precision", Numer. Math. 18 (1971).
    """
    dtype = np.result_type(a, b)
    bits = np.finfo(dtype).nmant + 1
    factor = dtype.type(2 ** ((bits + 1) // 2) + 1)

    def split(v):
        c = factor * v
        high = c - (c - v)
        return high, v - high

    ah, al = split(a)
    bh, bl = split(b)
    return ((ah * bh - a * b) + ah * bl + al * bh) + al * bl


def _exact_zeros(e: list[NDArray], x: list[NDArray], y: list[NDArray]) -> None:
    """Replace edge functions that rounded to 0 by their exact value's rounding, in place.

    ``fl(fl(ab) - fl(cd)) = 0`` means ``fl(ab) = fl(cd)``, so the exact
    ``ab - cd`` is ``err(ab) - err(cd)``, and its rounding has the exact sign.
    The two triangles of an edge compute it from the same two products (the
    error is symmetric in its factors), so they still see exact opposites.
    """
    for i, (p, q) in enumerate(_EDGES):
        zero = np.nonzero(e[i] == 0)
        if zero[0].size:
            xp, yq, yp, xq = x[p][zero], y[q][zero], y[p][zero], x[q][zero]
            e[i][zero] = _product_error(xp, yq) - _product_error(yp, xq)


# ---------------------------------------------------------------------------------------
# The kernel


def degenerate(v0: NDArray, v1: NDArray, v2: NDArray) -> NDArray:
    """Which triangles have no area, to within the rounding of their cross product.

    Parameters
    ----------
    v0, v1, v2 : (3, ...) float
        The corners.

    Returns
    -------
    (...) bool
        True where the three corners are collinear or repeated, i.e. where every
        component of ``(v1 - v0) x (v2 - v0)`` is no larger than its own rounding
        error bound ``gamma_5 (|a_j b_k| + |a_k b_j|)``; and where a corner is
        not finite. Such a triangle has no interior to hit, and its normal and
        barycentrics would be noise.

    Examples
    --------
    >>> z = np.zeros((3, 1))
    >>> x, y = np.array([[1.0], [0], [0]]), np.array([[0.0], [1], [0]])
    >>> degenerate(z, x, y).tolist(), degenerate(z, x, 2 * x).tolist()
    ([False], [True])
    """
    finite = np.isfinite(v0).all(axis=0) & np.isfinite(v1).all(axis=0)
    finite &= np.isfinite(v2).all(axis=0)
    g = gamma(5, np.result_type(v0, v1, v2))
    flat = np.ones(finite.shape, dtype=bool)
    # Non-finite corners (flagged anyway) and products beyond the float range give
    # inf and NaN here, compared as "not flat"; they must not raise or warn.
    with np.errstate(over="ignore", invalid="ignore"):
        a = [v1[i] - v0[i] for i in range(3)]
        b = [v2[i] - v0[i] for i in range(3)]
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            p, q = a[j] * b[k], a[k] * b[j]
            flat &= np.abs(p - q) <= g * (np.abs(p) + np.abs(q))
    return flat | ~finite


def _solve(
    f: _Frame,
    t_min: NDArray | float,
    t_max: NDArray | float,
    is_degenerate: Callable[[_Gather], NDArray],
) -> NDArray:
    """Hit distances from vertices in the ray frame (shears ``f`` in place).

    ``is_degenerate`` tells, for the elements a :class:`_Gather` selects, whether
    their triangle is degenerate.
    """
    shape = f.x[0].shape
    if np.broadcast_shapes(shape, np.shape(t_min), np.shape(t_max)) != shape:
        raise ValueError(f"t_min and t_max must broadcast to the rays' shape {shape}")
    _shear(f)
    e = _edge_functions(f.x, f.y)
    # Only elements past the sign test go on: usually a small fraction.
    flat = np.flatnonzero(_inside(*e))
    out = np.full(shape, np.inf, dtype=f.x[0].dtype)
    if not flat.size:
        return out
    at = _Gather(flat, shape)
    x, y, z = [at(a) for a in f.x], [at(a) for a in f.y], [at(a) for a in f.z]
    e = [at(a) for a in e]
    _exact_zeros(e, x, y)
    keep = _inside(*e)
    keep &= ~is_degenerate(at)
    det = e[0] + e[1] + e[2]
    # A ray in the triangle's plane to within ~1e-308 has no meaningful hit there, and
    # 1 / det would overflow.
    keep &= np.abs(det) >= np.finfo(det.dtype).tiny

    # Scaled hit distance, t = sum(e_i z_i) / det (pbrt-v4 section 6.5.3).
    sz = at(f.sz)
    z = [zi * sz for zi in z]
    t_scaled = e[0] * z[0] + e[1] * z[1] + e[2] * z[2]
    inv_det = np.divide(1, det, out=np.zeros_like(det), where=keep)
    t = t_scaled * inv_det
    keep &= t > _t_error(x, y, z, e, inv_det)
    keep &= t > at(t_min)
    keep &= t < at(t_max)
    out.reshape(-1)[flat[keep]] = t[keep]
    return out


class _Gather:
    """The elements at flat indices ``flat`` of arrays that broadcast to ``shape``."""

    def __init__(self, flat: NDArray, shape: tuple[int, ...]) -> None:
        self.flat, self.shape = flat, shape
        self._unravelled: tuple[NDArray, ...] | None = None

    def __call__(self, a) -> NDArray:
        a = np.asarray(a)
        if a.shape == self.shape:
            return a.reshape(-1).take(self.flat)
        if a.ndim == 0:
            return a
        if self._unravelled is None:
            self._unravelled = np.unravel_index(self.flat, self.shape)
        # Per axis of ``a`` (aligned right): the element's index there, or 0 where
        # ``a`` is broadcast along it.
        where = self._unravelled[len(self.shape) - a.ndim :]
        return a[tuple(i if n > 1 else 0 for i, n in zip(where, a.shape, strict=True))]


def _t_error(x, y, z, e, inv_det) -> NDArray:
    """Pbrt-v4's conservative bound ``delta_t`` on the rounding error of ``t``.

    From the bounds on the sheared coordinates (``delta_x, delta_y = gamma_5
    (max|x'| + max|z'|)``, ``delta_z = gamma_3 max|z'|``), on the edge functions
    (``delta_e``), and on ``t = sum(e_i z_i) / det`` (pbr-book.org/4ed, section
    6.8.4, "Robust Triangle Intersections").
    """
    dtype = inv_det.dtype
    g2, g3, g5 = gamma(2, dtype), gamma(3, dtype), gamma(5, dtype)

    def largest(v):
        return np.maximum(np.maximum(np.abs(v[0]), np.abs(v[1])), np.abs(v[2]))

    max_x, max_y, max_z, max_e = largest(x), largest(y), largest(z), largest(e)
    delta_x = g5 * (max_x + max_z)
    delta_y = g5 * (max_y + max_z)
    delta_z = g3 * max_z
    delta_e = 2 * (g2 * max_x * max_y + delta_y * max_x + delta_x * max_y)
    return 3 * (g3 * max_e * max_z + delta_e * max_z + delta_z * max_e) * np.abs(inv_det)


def intersect(
    v0: NDArray,
    v1: NDArray,
    v2: NDArray,
    origins: NDArray,
    directions: NDArray,
    t_min: NDArray | float,
    t_max: NDArray | float,
) -> NDArray:
    """Nearest hit distance of rays on triangles, for every broadcast combination.

    Parameters
    ----------
    v0, v1, v2 : (3, ...) float
        Triangle corners: ``(3, L, 1)`` for L triangles against every ray, or
        ``(3, M)`` for M (triangle, ray) pairs.
    origins : (3, ...) float
        Ray origins (a ``(3, 1)`` origin is shared by every ray).
    directions : (3, ...) float
        Unit ray directions.
    t_min, t_max : (...) float or float
        Only hits with ``t_min < t < t_max`` count.

    Returns
    -------
    t : (...) float
        The hit distance where the ray meets the triangle in range; ``inf``
        elsewhere, and always for degenerate triangles and zero directions.

    Notes
    -----
    See the module notes: Woop, Benthin and Wald, "Watertight ray/triangle
    intersection", JCGT 2(1), 2013; pbrt-v4 section 6.5.3 (the test) and
    6.8.4 (the bound ``delta_t``).

    Examples
    --------
    >>> v0, v1, v2 = (np.array(c, dtype=float).reshape(3, 1, 1) for c in
    ...               ([-1, -1, 0], [1, -1, 0], [0, 1, 0]))
    >>> o = np.array([[0.0], [0.0], [5.0]])
    >>> d = np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    >>> intersect(v0, v1, v2, o, d, 0.0, np.inf).tolist()
    [[5.0, inf]]
    """
    frame = _frame((v0, v1, v2), origins, directions)

    def is_degenerate(at):
        return degenerate(*(np.stack([at(c[i]) for i in range(3)]) for c in (v0, v1, v2)))

    return _solve(frame, t_min, t_max, is_degenerate)


def barycentrics(
    v0: NDArray, v1: NDArray, v2: NDArray, origins: NDArray, directions: NDArray
) -> tuple[NDArray, NDArray]:
    """Where rays meet the planes of triangles, as barycentric coordinates.

    The same projection and edge functions as :func:`intersect`, so a hit found
    there gets the very coordinates that decided it.

    Parameters
    ----------
    v0, v1, v2 : (3, N) float
    origins : (3, N) or (3, 1) float
    directions : (3, N) float

    Returns
    -------
    b : (3, N) float
        ``e_i / (e0 + e1 + e2)``: in [0, 1] and summing to 1 (to rounding)
        where the ray passes through the triangle; ``1/3`` each where it does not
        or the triangle is degenerate (the centroid: finite, never NaN).
    inside : (N,) bool
        Where the ray passes through the triangle (its edge functions share a
        sign and their sum is not 0).
    """
    f = _frame((v0, v1, v2), origins, directions)
    _shear(f)
    e = list(_edge_functions(f.x, f.y))
    _exact_zeros(e, f.x, f.y)
    det = e[0] + e[1] + e[2]
    inside = _inside(*e) & (np.abs(det) >= np.finfo(det.dtype).tiny) & ~degenerate(v0, v1, v2)
    b = np.full((3, *det.shape), 1 / 3, dtype=det.dtype)
    for i in range(3):
        np.divide(e[i], det, out=b[i], where=inside)
    return b, inside


def point_barycentrics(v0: NDArray, v1: NDArray, v2: NDArray, points: NDArray) -> NDArray:
    """Barycentric coordinates of points in the planes of triangles.

    For texture coordinates at hit points, which :func:`surface` made as
    ``b0 v0 + b1 v1 + b2 v2``: this gives those ``b`` back, to rounding.

    Parameters
    ----------
    v0, v1, v2 : (3, N) float
        The corners.
    points : (3, N) float
        Points in (or near) the triangles' planes.

    Returns
    -------
    (3, N) float
        ``(b0, b1, b2)``, summing to 1, of the point's projection on the plane;
        ``1/3`` each for a triangle of no area (never NaN).

    Notes
    -----
    The normal equations of ``p - v0 = b1 e1 + b2 e2`` with ``e1 = v1 - v0``,
    ``e2 = v2 - v0``: with ``d_ij = e_i . e_j`` and ``d_pj = (p - v0) . e_j``,
    ``b1 = (d22 d_p1 - d12 d_p2) / D``, ``b2 = (d11 d_p2 - d12 d_p1) / D``,
    ``D = d11 d22 - d12^2`` (Ericson, *Real-Time Collision Detection*, 3.4).

    Examples
    --------
    >>> v0, v1, v2 = (np.array(c, dtype=float).reshape(3, 1) for c in
    ...               ([0, 0, 0], [1, 0, 0], [0, 1, 0]))
    >>> point_barycentrics(v0, v1, v2, np.array([[0.25], [0.5], [0.0]])).ravel().tolist()
    [0.25, 0.25, 0.5]
    """
    e1, e2, ep = v1 - v0, v2 - v0, points - v0
    d11, d12, d22 = vecmath.dot(e1, e1), vecmath.dot(e1, e2), vecmath.dot(e2, e2)
    dp1, dp2 = vecmath.dot(ep, e1), vecmath.dot(ep, e2)
    det = d11 * d22 - d12 * d12
    ok = (det > 0) & ~degenerate(v0, v1, v2)
    b = np.full((3, *det.shape), 1 / 3, dtype=det.dtype)
    np.divide(d22 * dp1 - d12 * dp2, det, out=b[1], where=ok)
    np.divide(d11 * dp2 - d12 * dp1, det, out=b[2], where=ok)
    b[0] = np.where(ok, 1 - b[1] - b[2], b[0])
    return b


def surface(
    v0: NDArray,
    v1: NDArray,
    v2: NDArray,
    origins: NDArray,
    directions: NDArray,
    t: NDArray,
    vertex_normals: NDArray | None = None,
) -> Surface:
    """Hit points, normals and error bands of rays on the triangles they hit.

    Parameters
    ----------
    v0, v1, v2 : (3, N) float
        Corners of the triangle each ray hit.
    origins : (3, N) or (3, 1) float
    directions : (3, N) float
    t : (N,) float
        Hit distances from :func:`intersect` (not needed: the point comes from
        the barycentrics; kept for the primitive-kind protocol).
    vertex_normals : (3, 3, N) float or None
        Corner normals, ``vertex_normals[k]`` those of corner k as ``(3, N)``,
        for smooth shading; None for flat.

    Returns
    -------
    Surface
        ``normal`` is the unit geometric normal ``(v1 - v0) x (v2 - v0)``
        (outward for counter-clockwise winding), or with ``vertex_normals`` the
        normalised barycentric interpolation of the corner normals (the
        geometric normal where that is zero), and then ``geometric`` is the
        geometric normal turned to the shading normal's side. A degenerate
        triangle gets a zero normal and its centroid, never NaN.

    Notes
    -----
    The point is ``p = b0 v0 + b1 v1 + b2 v2`` with the intersection's own
    barycentrics (not ``o + t d``, whose error grows with ``t``). Pbrt-v4
    bounds its error per component by ``gamma_7 sum_i |b_i v_i|`` (section
    6.8.4). Along the unit normal n that is at most ``e_p = |n| . (gamma_7
    sum_i |b_i v_i|)``.

    A ray spawned from ``o' = p + band n`` re-runs the test against the same
    triangle. Its translation ``v_i - o'`` rounds by ``u |v_i - o'|`` per
    component and its shear (factors at most 1 in magnitude) by
    ``gamma_3 (|x| + |z|)``; the inverse shear has entries of at most 1, so the
    re-run is exact for corners moved by at most ``gamma_7 |v_i - o'|_1`` per
    component, which moves the plane near ``p`` by at most
    ``e_r = gamma_7 |n|_1 max_i |v_i - p|_1``. The band is ``2 (e_p + e_r)``:
    an origin that far out is on the front side of the plane the re-run sees,
    and the re-run's own ``t > delta_t`` test rejects the remaining rounding.
    """
    dtype = np.result_type(v0, directions)
    b, _ = barycentrics(v0, v1, v2, origins, directions)
    v = (v0, v1, v2)
    point = b[0] * v0 + b[1] * v1 + b[2] * v2
    abs_sum = np.abs(b[0] * v0) + np.abs(b[1] * v1) + np.abs(b[2] * v2)

    geometric, _ = vecmath.safe_normalize(_cross(v1 - v0, v2 - v0))
    # A degenerate triangle's cross product is rounding noise: no normal at all.
    geometric = np.where(degenerate(v0, v1, v2), 0, geometric)
    abs_n = np.abs(geometric)
    point_error = gamma(7, dtype) * vecmath.dot(abs_n, abs_sum)
    reach = np.max([np.abs(vi - point).sum(axis=0) for vi in v], axis=0)
    rerun_error = gamma(7, dtype) * abs_n.sum(axis=0) * reach
    band = 2 * (point_error + rerun_error)

    if vertex_normals is None:
        return Surface(point=point, normal=geometric, band=band)
    n = vertex_normals
    shading, length = vecmath.safe_normalize(b[0] * n[0] + b[1] * n[1] + b[2] * n[2])
    shading = np.where(length > 0, shading, geometric)
    # The geometric normal decides which side spawned rays leave from; turned
    # to the shading normal's side, the two agree on which side is "out".
    flip = np.where(vecmath.dot(geometric, shading) < 0, -1.0, 1.0).astype(dtype)
    return Surface(point=point, normal=shading, band=band, geometric=flip * geometric)


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """Cross products of ``(3, ...)`` vectors."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


# ---------------------------------------------------------------------------------------
# The two forms of the test the mesh kind's shape asks for


def intersect_all(vertices, degenerate_flags, origins, directions, t_min, t_max) -> NDArray:
    """Hit distances ``(T, N)`` of N rays on every triangle.

    Parameters
    ----------
    vertices : (3, 3, T) float
        Corner k of every triangle is ``vertices[k]``, component-major (C-contiguous).
    degenerate_flags : (T,) bool
        :func:`degenerate` of each triangle.
    origins, directions, t_min, t_max
        As for :func:`intersect`, for N rays.
    """
    v = vertices[:, :, :, None]
    frame = _frame((v[0], v[1], v[2]), origins, directions)
    flags = degenerate_flags[:, None]
    return _solve(frame, t_min, t_max, lambda at: at(flags))


def intersect_pairs(
    vertices, degenerate_flags, prims, origins, directions, t_min, t_max
) -> NDArray:
    """Hit distances ``(M,)`` of M (triangle, ray) pairs; see :func:`intersect_all`.

    The corners are gathered straight into the ray frame: component ``k`` of
    triangle ``p``'s corner is element ``k T + p`` of that corner's flat ``(3 T,)``
    array, so the permutation costs no more than the gather.
    """
    count = vertices.shape[2]
    dtype = np.result_type(vertices, origins, directions)
    origins, directions = (
        origins.astype(dtype, copy=False),
        directions.astype(dtype, copy=False),
    )
    vertices = vertices.astype(dtype, copy=False)
    k = axes(directions)
    pick = _Picker(k)
    d = [pick(directions, j) for j in range(3)]
    o = [pick(origins, j) for j in range(3)]
    where = [kj * count + prims for kj in k]
    # One block for the nine coordinates: fewer, larger allocations.
    block = np.empty((3, 3, len(prims)), dtype=dtype)
    for c, corner in enumerate(vertices):
        flat = corner.reshape(-1)
        for j in range(3):
            flat.take(where[j], out=block[j, c])
            block[j, c] -= o[j]
    frame = _Frame(list(block[0]), list(block[1]), list(block[2]), *shear_factors(*d))
    return _solve(frame, t_min, t_max, lambda at: degenerate_flags[at(prims)])

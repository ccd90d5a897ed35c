"""Small helpers for component-major vectors: arrays of shape ``(3, ...)``.

The renderer keeps every batch of vectors component-major, ``v[0]`` the x
components of all of them, ``v[1]`` the y and so on: each component is then one
contiguous array, and the arithmetic below is a handful of whole-array ufunc calls
(faster than ``(N, 3)`` with ``einsum``; see docs/performance.md). A ``(3, 1)``
array stands for one vector shared by the whole batch.

Also here, because several passes share them: :func:`ranges` (runs of indices,
for expanding lists of pairs) and :func:`cube_cell` (binning directions on a
cube map, for sorting rays and for light buffers).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def columns(v: NDArray, idx) -> NDArray:
    """Columns ``idx`` (an index array or a slice) of a ``(3, N)`` array.

    ``v.take(idx, axis=1)`` rather than ``v[:, idx]``: for index arrays NumPy's
    ``take`` is several times faster (see docs/performance.md).

    Examples
    --------
    >>> columns(np.arange(6.0).reshape(3, 2), np.array([1])).ravel().tolist()
    [1.0, 3.0, 5.0]
    """
    if isinstance(idx, slice):
        return v[:, idx]
    return v.take(idx, axis=1)


def add_columns(v: NDArray, idx: NDArray, values: NDArray) -> None:
    """``v[:, idx] += values`` for unique ``idx``, row by row (faster than 2-D indexing)."""
    for row, add in zip(v, np.broadcast_to(values, (3, len(idx))), strict=True):
        np.add.at(row, idx, add)


def put_columns(v: NDArray, idx: NDArray, values: NDArray) -> None:
    """``v[:, idx] = values``, row by row (as :func:`add_columns`, for speed)."""
    for row, value in zip(v, values, strict=True):
        row.put(idx, value)


def dot(a: NDArray, b: NDArray) -> NDArray:
    """Dot products of corresponding vectors: ``(3, ...) x (3, ...) -> (...)``.

    Examples
    --------
    >>> dot(np.array([[1.0], [2.0], [3.0]]), np.array([[4.0], [5.0], [6.0]])).tolist()
    [32.0]
    """
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(v: NDArray) -> NDArray:
    """Euclidean lengths: ``(3, ...) -> (...)``."""
    return np.sqrt(dot(v, v))


def safe_normalize(v: NDArray) -> tuple[NDArray, NDArray]:
    """Unit vectors and lengths; a zero vector stays zero instead of becoming NaN.

    Returns
    -------
    unit : (3, ...) array
        ``v / |v|``, and exactly 0 where ``|v| == 0``.
    length : (...) array
        ``|v|``.

    Examples
    --------
    >>> unit, length = safe_normalize(np.array([[3.0, 0.0], [4.0, 0.0], [0.0, 0.0]]))
    >>> unit.tolist(), length.tolist()
    ([[0.6, 0.0], [0.8, 0.0], [0.0, 0.0]], [5.0, 0.0])
    """
    length = norm(v)
    # A zero vector is divided by 1 instead (and stays zero): cheaper than a
    # masked division, which NumPy runs several times slower.
    return v / np.where(length > 0, length, 1.0), length


def reflect(d: NDArray, n: NDArray) -> NDArray:
    """Mirror ``d`` about the plane with unit normal ``n``: ``d - 2 (d.n) n``.

    Examples
    --------
    >>> reflect(np.array([[1.0], [-1.0], [0.0]]), np.array([[0.0], [1.0], [0.0]])).ravel().tolist()
    [1.0, 1.0, 0.0]
    """
    return d - 2.0 * dot(d, n) * n


def refract(u: NDArray, n: NDArray, eta: NDArray) -> tuple[NDArray, NDArray]:
    """Snell's law: the transmitted direction of unit ``u`` through a surface of unit normal ``n``.

    Parameters
    ----------
    u : (3, N) float
        Unit incoming directions.
    n : (3, N) float
        Unit normals facing the incoming rays (``u . n <= 0``).
    eta : (N,) float
        The ratio of the indices of refraction, from the incoming side's over the
        far side's (``1 / mtn`` entering glass from air, ``mtn`` leaving it).

    Returns
    -------
    direction : (3, N) float
        ``eta u + (eta c1 - sqrt(k)) n`` with ``c1 = -u . n`` and
        ``k = 1 - eta^2 (1 - c1^2)``: unit up to rounding. Where ``k < 0`` (total
        internal reflection) the mirror direction ``u - 2 (u . n) n`` instead.
    total : (N,) bool
        Where the reflection was total.

    Examples
    --------
    Straight through at normal incidence, whatever the index; bent towards the
    normal entering a denser medium:

    >>> u, n = np.array([[0.0], [0.0], [-1.0]]), np.array([[0.0], [0.0], [1.0]])
    >>> refract(u, n, np.array([1 / 1.5]))[0].ravel().tolist()
    [0.0, 0.0, -1.0]
    >>> s = np.sqrt(0.5)
    >>> d, total = refract(np.array([[s], [0.0], [-s]]), n, np.array([1 / 1.5]))
    >>> round(float(d[0, 0]), 6), bool(total[0])
    (0.471405, False)
    >>> bool(refract(np.array([[s], [0.0], [-s]]), n, np.array([1.5]))[1][0])
    True
    """
    c1 = np.minimum(-dot(u, n), 1.0)  # rounding may push |u . n| a hair past 1
    k = 1.0 - eta * eta * (1.0 - c1 * c1)
    total = k < 0
    transmitted = eta * u + (eta * c1 - np.sqrt(np.maximum(k, 0.0))) * n
    if total.any():
        transmitted = np.where(total, u + 2.0 * c1 * n, transmitted)
    return transmitted, total


def affine_rows(m: NDArray, v: NDArray, *, translate: bool) -> list[NDArray]:
    """The three components of ``m v`` (plus the translation for points), as a list.

    ``m (..., 3, 4)``'s leading axes broadcast against ``v (3, ...)``'s trailing
    ones, so one matrix ``(3, 4)`` maps a whole batch, ``(N, 3, 4)`` maps vector i
    by matrix i, and ``(L, 1, 3, 4)`` maps every vector by every matrix. The sums
    are written out and accumulated in place (no BLAS), so that every element is
    computed by the same sequence of roundings whichever batch it is in.
    """
    rows = []
    for i in range(3):
        row = m[..., i, 0] * v[0]
        row += m[..., i, 1] * v[1]
        row += m[..., i, 2] * v[2]
        if translate:
            row += m[..., i, 3]
        rows.append(row)
    return rows


def transform_points(m: NDArray, p: NDArray) -> NDArray:
    """Apply affine maps ``m (..., 3, 4)`` to points ``p (3, ...)``; see :func:`affine_rows`."""
    return np.stack(affine_rows(m, p, translate=True))


def transform_vectors(m: NDArray, v: NDArray) -> NDArray:
    """Apply the linear part of affine maps ``m (..., 3, 4)`` to vectors ``v (3, ...)``."""
    return np.stack(affine_rows(m, v, translate=False))


def transpose_vectors(m: NDArray, v: NDArray) -> NDArray:
    """Apply the transpose of the linear part: ``L^T v``, as normals need.

    A normal is a covector: if ``object_from_world`` has linear part ``L``, an
    object-space normal ``n`` maps to the world-space normal ``L^T n`` (up to length).
    """
    return np.stack(
        [m[..., 0, i] * v[0] + m[..., 1, i] * v[1] + m[..., 2, i] * v[2] for i in range(3)]
    )


def ranges(starts: NDArray, lengths: NDArray) -> NDArray:
    """The concatenation of ``arange(s, s + l)`` for each start and length.

    Examples
    --------
    >>> ranges(np.array([0, 10]), np.array([2, 3])).tolist()
    [0, 1, 10, 11, 12]
    """
    return np.repeat(starts - (np.cumsum(lengths) - lengths), lengths) + np.arange(lengths.sum())


# Which two components give a cube-map face's (u, v) coordinates, by the face's
# major axis: x -> (y, z), y -> (x, z), z -> (x, y).
CUBE_UV = ((1, 2), (0, 2), (0, 1))


def cube_cell(directions: NDArray, size: int) -> NDArray:
    """The cell of a cube map of ``6 x size x size`` cells that each direction falls in.

    The face is that of the largest component (the first, on a tie) and its
    sign; on it, ``u`` and ``v`` (:data:`CUBE_UV`) divided by the largest
    component's size, in ``[-1, 1]``, are binned into ``size`` rows and columns.

    Parameters
    ----------
    directions : (3, N) float
        Any directions (a zero one falls in a cell too).
    size : int
        Cells along a face's side; at most 64, so that every cell id fits in
        16 bits.

    Returns
    -------
    (N,) int16
        ``((2 face + negative) size + row) size + column``.

    Examples
    --------
    >>> cube_cell(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, -1.0]]), 2).tolist()
    [3, 23]
    """
    if not 0 < size <= 64:
        raise ValueError(f"cube map size {size} is not in 1..64")
    x, y, z = directions
    size_x, size_y, size_z = np.abs(x), np.abs(y), np.abs(z)
    # The first largest component, by comparisons: argmax along the first axis
    # of a (3, N) array was several times slower.
    on_x = (size_x >= size_y) & (size_x >= size_z)
    on_z = ~on_x & (size_z > size_y)
    face = np.where(on_x, 0, np.where(on_z, 2, 1))
    major = np.where(on_x, x, np.where(on_z, z, y))
    major_size = np.maximum(np.abs(major), np.finfo(directions.dtype).tiny)
    u = np.where(on_x, y, x) / major_size
    v = np.where(on_z, y, z) / major_size
    column = np.clip(((u + 1) * (size / 2)).astype(np.intp), 0, size - 1)
    row = np.clip(((v + 1) * (size / 2)).astype(np.intp), 0, size - 1)
    return (((2 * face + (major < 0)) * size + row) * size + column).astype(np.int16)

"""4x4 matrices for the scene format's instance transforms (docs/contract.md section 1).

Points are column vectors: ``M @ [x, y, z, 1]``. An instance lists its transforms
in the order they act, so ``(S 2 2 2) (T 1 0 0)`` becomes ``T @ S``: scale first,
then translate. Nested groups compose parent x child.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from raytracer.scene.model import Transform

Matrix = NDArray[np.float64]


def translate(x: float, y: float, z: float) -> Matrix:
    """Translation by ``(x, y, z)``.

    Examples
    --------
    >>> (translate(1, 2, 3) @ [0, 0, 0, 1]).tolist()
    [1.0, 2.0, 3.0, 1.0]
    """
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def scale(x: float, y: float, z: float) -> Matrix:
    """Scale by ``x``, ``y`` and ``z`` along the axes."""
    return np.diag([float(x), float(y), float(z), 1.0])


def rotate(degrees: float, axis: Iterable[float]) -> Matrix:
    """Counter-clockwise rotation by ``degrees`` about ``axis`` (right-hand rule).

    Parameters
    ----------
    degrees : float
        The angle; positive turns counter-clockwise when the axis points at you.
    axis : sequence of 3 floats
        Any finite non-zero vector, however large or small its components; it is
        normalised here.

    Raises
    ------
    ValueError
        The axis is zero or not finite.

    Notes
    -----
    Rodrigues' formula, ``R = cos(a) I + sin(a) [k]x + (1 - cos(a)) k k^T``.

    The axis is first scaled by a power of two that brings its largest
    component near 1, so its squared length neither overflows (an axis of 1e200)
    nor underflows to zero (1e-200). Scaling by a power of two is exact, so for
    every axis whose squared length was already representable the unit axis,
    and the matrix, are bit for bit what they were without it.

    Examples
    --------
    >>> np.round(rotate(90, (0, 0, 1)) @ [1, 0, 0, 1], 12).tolist()
    [0.0, 1.0, 0.0, 1.0]
    >>> bool(np.array_equal(rotate(30, (1e-200, 0, 0)), rotate(30, (1, 0, 0))))
    True
    """
    k = np.asarray(axis, dtype=np.float64)
    largest = np.max(np.abs(k))
    if not (largest > 0 and np.isfinite(largest)):
        raise ValueError("rotation axis is zero" if largest == 0 else "rotation axis is not finite")
    k = np.ldexp(k, -np.frexp(largest)[1])  # largest component now in [0.5, 1)
    k = k / np.linalg.norm(k)
    angle = np.deg2rad(degrees)
    c, s = np.cos(angle), np.sin(angle)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    m = np.eye(4)
    m[:3, :3] = c * np.eye(3) + s * cross + (1.0 - c) * np.outer(k, k)
    return m


def matrix(transform: Transform) -> Matrix:
    """The 4x4 matrix of one parsed transform (its values are in full form)."""
    v = transform.values
    if transform.kind == "T":
        return translate(*v)
    if transform.kind == "S":
        return scale(*v)
    if transform.kind == "R":
        return rotate(v[0], v[1:4])
    if transform.kind == "Xform":
        return np.array(v, dtype=np.float64).reshape(4, 4)
    raise ValueError(f"unknown transform kind {transform.kind!r}")


def compose(transforms: Iterable[Transform]) -> Matrix:
    """The matrix of a list of transforms, the first listed acting first.

    Examples
    --------
    >>> from raytracer.core.errors import Location
    >>> at = Location("-", 1, 1)
    >>> m = compose([Transform("S", (2, 2, 2), at), Transform("T", (1, 0, 0), at)])
    >>> (m @ [1, 0, 0, 1]).tolist()
    [3.0, 0.0, 0.0, 1.0]
    """
    m = np.eye(4)
    for t in transforms:
        m = matrix(t) @ m
    return m

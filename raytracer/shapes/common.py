"""What the quadric kernels share: rounding-error bounds and the choice of root."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def gamma(n: int, dtype: np.dtype) -> float:
    """Pbrt's ``gamma_n = n u / (1 - n u)``: the relative error of ``n`` roundings.

    Examples
    --------
    >>> gamma(1, np.float64) > 2.0**-53
    True
    """
    u = float(np.finfo(dtype).eps) / 2
    return n * u / (1 - n * u)


def nearest_root(
    q: NDArray, c: NDArray, a: NDArray | None, valid: NDArray, t_min, t_max
) -> NDArray:
    """Pick the nearest root in range from Press et al.'s pair ``q / a`` and ``c / q``.

    Parameters
    ----------
    q : array
        ``-(b + sign(b) sqrt(disc))`` of the half-b quadratic ``a t^2 + 2 b t + c``
        (overwritten).
    c : array
        Its constant term.
    a : array or None
        Its leading term; None for 1 (unit directions).
    valid : bool array
        Where the discriminant is non-negative (and ``a > 0``); overwritten.
    t_min, t_max : array or float
        The open range of accepted roots.

    Returns
    -------
    array
        The smaller root above ``t_min`` where it is also below ``t_max``, else ``inf``.
        ``q == 0`` (a tangent ray through the closest point) has the double root 0.

    Examples
    --------
    >>> q, c = np.array([4.0]), np.array([8.0])  # t^2 - 6t + 8 (b = -3): roots 2 and 4
    >>> nearest_root(q, c, None, np.array([True]), 0.0, np.inf).tolist()
    [2.0]
    """
    # q = 0 (a tangent ray through the closest point: c = 0 too) gives 0/0 here;
    # the NaN fails every comparison below, so the lane is a miss, as a double
    # root at t = 0 would be anyway. Invalid lanes carry garbage the same way.
    with np.errstate(divide="ignore", invalid="ignore"):
        near = np.divide(c, q)
        far = q if a is None else np.divide(q, a, out=q)
        t_lo = np.minimum(near, far)
        t_hi = np.maximum(near, far, out=far)
        # The smaller root if it is in front, else the larger one.
        t = np.where(t_lo > t_min, t_lo, t_hi)
        valid &= t_hi > t_min
        valid &= t < t_max
    return np.where(valid, t, np.inf)

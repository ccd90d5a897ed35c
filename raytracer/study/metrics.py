"""How good a setting is: its error against the reference, and which settings win.

:func:`compare` measures one image against the reference (PSNR, SSIM, absolute
errors, 8-bit differences). Over the rows of a study, :func:`pareto` finds the
settings no other setting beats in both time and PSNR, and :func:`cheapest` the
fastest setting reaching each quality level.

Examples
--------
>>> rows = [
...     {"seconds": 1.0, "psnr": 30.0, "ssim": 0.95, "frac_8bit": 0.1, "rays": 10},
...     {"seconds": 2.0, "psnr": 41.0, "ssim": 0.995, "frac_8bit": 0.0, "rays": 40},
...     {"seconds": 3.0, "psnr": 35.0, "ssim": 0.99, "frac_8bit": 0.0, "rays": 90},
... ]
>>> [row["seconds"] for row in pareto(rows)]
[1.0, 2.0]
>>> cheapest(rows)["ssim"]["seconds"]
2.0
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.io.images import to_8bit
from raytracer.study.sweep import SETTING_COLUMNS, setting_of

# skimage's SSIM window is 7x7 by default; smaller images need a smaller (odd) one.
SSIM_WINDOW = 7

# The quality levels of :func:`cheapest`, in the order the summary lists them.
QUALITY_LEVELS = ("psnr", "ssim", "frac_8bit", "all")


def compare(image: NDArray, reference: NDArray) -> dict[str, float]:
    """Error of an image against the reference.

    Parameters
    ----------
    image, reference : (H, W, 3) float
        Linear colour, not clipped.

    Returns
    -------
    dict
        ``psnr`` (dB, inf for identical clipped images) and ``ssim``, both of the
        images clipped to [0, 1] with ``data_range=1``; ``max_abs`` and ``mean_abs``
        of the linear difference; ``frac_8bit``, the fraction of pixels whose
        :func:`~raytracer.io.images.to_8bit` value differs in any channel.

    Notes
    -----
    PSNR and SSIM are taken on clipped images because the renderer's output is
    clipped before it is quantised (the rendering contract, ``docs/contract.md``):
    light above 1 that a viewer never sees should not count as error. The absolute
    errors keep it.

    Examples
    --------
    >>> ref = np.full((8, 8, 3), 0.5)
    >>> e = compare(ref + 0.01, ref)
    >>> round(e["psnr"], 3), round(e["max_abs"], 3), e["frac_8bit"]
    (40.0, 0.01, 1.0)
    >>> compare(ref, ref)["psnr"]
    inf
    """
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    image = np.asarray(image, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if image.shape != reference.shape:
        raise ValueError(f"image shape {image.shape} differs from reference {reference.shape}")
    shown, truth = np.clip(image, 0.0, 1.0), np.clip(reference, 0.0, 1.0)
    # Identical images have zero MSE; skimage would divide by it (and warn).
    if np.array_equal(shown, truth):
        psnr = math.inf
    else:
        psnr = float(peak_signal_noise_ratio(truth, shown, data_range=1))
    window = min(SSIM_WINDOW, *image.shape[:2])
    window -= 1 - window % 2  # the window must be odd
    if window >= 3:
        ssim = float(
            structural_similarity(truth, shown, channel_axis=-1, data_range=1, win_size=window)
        )
    else:
        ssim = math.nan
    difference = np.abs(image - reference)
    changed = np.any(to_8bit(image) != to_8bit(reference), axis=-1)
    return {
        "psnr": psnr,
        "ssim": ssim,
        "max_abs": float(difference.max()),
        "mean_abs": float(difference.mean()),
        "frac_8bit": float(changed.mean()),
    }


def distinct_rows(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows with each setting once, as its first occurrence.

    The baseline appears in every knob's sweep; it is one setting. Rows without
    setting columns (made by hand) are all distinct.
    """
    seen, out = set(), []
    for row in rows:
        key = setting_of(row)
        if key == (None,) * len(SETTING_COLUMNS):
            key = id(row)
        if key not in seen:
            seen.add(key)
            out.append(row)
    return out


def pareto(
    rows: Iterable[Mapping[str, Any]], *, tolerance: float = 0.01
) -> list[Mapping[str, Any]]:
    """The rows on the error-versus-time Pareto front, fastest first.

    A row is on the front when no other row is at least as fast and at least as
    accurate (PSNR) and strictly better in one of the two. Rows of the same
    setting (the baseline appears in every knob's sweep) count once, as their
    first occurrence; rows with a NaN time or PSNR are left out.

    Parameters
    ----------
    rows : iterable of dict
        With ``seconds`` and ``psnr`` (and the setting columns, to merge duplicates).
    tolerance : float
        PSNRs closer than this (dB) count as equal, so that a setting that gives the
        same image up to rounding (float32, BVH off) is on the front only if it is
        the fastest of them, not because it is 1e-5 dB better.

    Returns
    -------
    list of dict
        The rows themselves (not copies), by increasing ``seconds``.
    """
    candidates = [
        r for r in distinct_rows(rows) if not (math.isnan(r["seconds"]) or math.isnan(r["psnr"]))
    ]

    def dominates(a, b) -> bool:
        # No cycles even with a tolerance: a cycle would need equal times and
        # PSNRs each more than `tolerance` above the next.
        no_worse = a["seconds"] <= b["seconds"] and a["psnr"] >= b["psnr"] - tolerance
        return no_worse and (a["seconds"] < b["seconds"] or a["psnr"] > b["psnr"] + tolerance)

    front = [r for r in candidates if not any(dominates(o, r) for o in candidates)]
    return sorted(front, key=lambda r: (r["seconds"], -r["psnr"]))


def cheapest(
    rows: Iterable[Mapping[str, Any]], *, psnr: float = 40.0, ssim: float = 0.99
) -> dict[str, Mapping[str, Any] | None]:
    """The fastest setting reaching each quality level.

    Parameters
    ----------
    rows : iterable of dict
        With ``seconds``, ``rays``, ``psnr``, ``ssim`` and ``frac_8bit``.
    psnr : float
        PSNR level in dB (reached when ``row["psnr"] >= psnr``).
    ssim : float
        SSIM level (reached when ``row["ssim"] >= ssim``).

    Returns
    -------
    dict
        ``"psnr"``, ``"ssim"``, ``"frac_8bit"`` (zero 8-bit differences) and
        ``"all"`` (the three at once), each the row with the least ``seconds``
        (ties: fewer rays) that reaches the level, or None if no row does.
    """
    rows = distinct_rows(rows)
    tests = {
        "psnr": lambda r: r["psnr"] >= psnr,
        "ssim": lambda r: r["ssim"] >= ssim,
        "frac_8bit": lambda r: r["frac_8bit"] == 0,
    }
    tests["all"] = lambda r: all(test(r) for name, test in tests.items() if name != "all")
    return {
        name: min(
            (r for r in rows if test(r)),
            key=lambda r: (r["seconds"], r.get("rays", 0)),
            default=None,
        )
        for name, test in tests.items()
    }

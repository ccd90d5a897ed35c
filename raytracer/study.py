"""``python -m raytracer.study SCENE``: what accuracy costs in time (issue 8).

The study renders one scene across the knobs that trade accuracy for time and
measures, for every setting, the wall time, the rays traced and the error against
a converged reference image:

* **knobs**, varied one at a time around a baseline (4 spp, depth 3, float64,
  regular grid, BVH default): samples per pixel (1, 4, 9, 16, 25, 36, 64), bounce
  depth (0 to 5), precision (float32, float64), regular or jittered sampling
  (fixed seed), and the BVH (off, default, forced on), which changes nothing but
  time;
* **time**: the median wall time of ``repeat`` in-process renders of the already
  flattened world (parsing is not timed), taken in rounds over all settings, and
  rays per second; also the median CPU time of the process, which other load on
  the machine disturbs less;
* **error** against the reference (256 spp as a 16x16 regular grid, depth 8,
  float64), rendered once: PSNR and SSIM from :mod:`skimage.metrics` on the
  images *clipped* to [0, 1] with ``data_range=1`` (what a viewer sees), the max
  and mean absolute error of the *linear* (unclipped) images, and the fraction of
  pixels whose 8-bit value (:func:`raytracer.film.to_8bit`) differs in any
  channel.

Outputs (``--out DIR``): ``study.csv`` (one row per knob and value, the baseline
in every knob's sweep), ``summary.txt`` and ``pareto.png`` (PSNR and mean
absolute error against time, the Pareto front highlighted; needs matplotlib,
the ``notebooks`` extra, and is skipped with a note without it).

Timings are measurements, never test conditions: the test suite runs
``--quick`` and checks ray counts and errors only.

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

import argparse
import csv
import math
import os
import re
import statistics
import sys
import textwrap
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.errors import SceneError
from raytracer.film import to_8bit
from raytracer.intersect import BVH_THRESHOLD
from raytracer.render import as_world
from raytracer.scene.model import Scene
from raytracer.world import World

EXIT_OK, EXIT_ERROR, EXIT_INTERRUPTED = 0, 1, 130

# The knobs' values, full study and --quick.
SPP = (1, 4, 9, 16, 25, 36, 64)
DEPTHS = (0, 1, 2, 3, 4, 5)
DTYPES = ("float32", "float64")
JITTER = (False, True)
BVH = ("off", "default", "on")
QUICK_SPP = (1, 4, 16)
QUICK_DEPTHS = (0, 1, 3)
QUICK_BVH = ("off", "default")

# What the BVH column means, as render_full's ``accelerate``.
ACCELERATE = {"default": None, "off": False, "on": True}

# Jittered settings use this seed, so that a study is reproducible.
SEED = 0

DEFAULT_SIZE = (128, 128)
QUICK_SIZE = (32, 32)
DEFAULT_REPEAT = 3

# skimage's SSIM window is 7x7 by default; smaller images need a smaller (odd) one.
SSIM_WINDOW = 7

# The columns of a row, in CSV order.
SETTING_COLUMNS = ("spp", "depth", "dtype", "jitter", "bvh")
COLUMNS = (
    "knob",
    "value",
    *SETTING_COLUMNS,
    "seconds",
    "cpu_seconds",
    "rays",
    "camera_rays",
    "shadow_rays",
    "bounce_rays",
    "rays_per_second",
    "psnr",
    "ssim",
    "max_abs",
    "mean_abs",
    "frac_8bit",
)


@dataclass(frozen=True)
class Setting:
    """One point of the study: the render options that trade accuracy for time.

    Attributes
    ----------
    spp : int
        Samples per pixel (a perfect square).
    depth : int
        Most mirror bounces.
    dtype : {"float32", "float64"}
        Precision of geometry and rays.
    jitter : bool
        Jittered (seeded with ``SEED``) rather than regular grid samples.
    bvh : {"default", "off", "on"}
        ``accelerate`` of :func:`raytracer.render.render_full`: None, False, True.
    """

    spp: int = 4
    depth: int = 3
    dtype: str = "float64"
    jitter: bool = False
    bvh: str = "default"

    def options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`raytracer.render.render_full` for this setting."""
        return {
            "spp": self.spp,
            "depth": self.depth,
            "dtype": np.dtype(self.dtype),
            "jitter": self.jitter,
            "seed": SEED,
            "accelerate": ACCELERATE[self.bvh],
        }

    def describe(self) -> str:
        """The setting in words, e.g. ``'spp 16, depth 3, float64, regular, BVH default'``."""
        return describe(self.__dict__)


BASELINE = Setting()
REFERENCE = Setting(spp=256, depth=8)
QUICK_REFERENCE = Setting(spp=64, depth=6)


def sweep(*, quick: bool = False) -> list[tuple[str, Setting]]:
    """The settings of a study: each knob varied alone around :data:`BASELINE`.

    Parameters
    ----------
    quick : bool
        The few settings of ``--quick`` instead of the full study.

    Returns
    -------
    list of (str, Setting)
        ``(knob, setting)`` pairs, knob by knob; the baseline appears once per knob.

    Examples
    --------
    >>> [(knob, s.spp) for knob, s in sweep(quick=True) if knob == "spp"]
    [('spp', 1), ('spp', 4), ('spp', 16)]
    """
    values = {
        "spp": QUICK_SPP if quick else SPP,
        "depth": QUICK_DEPTHS if quick else DEPTHS,
        "dtype": DTYPES,
        "jitter": JITTER,
        "bvh": QUICK_BVH if quick else BVH,
    }
    return [(knob, replace(BASELINE, **{knob: v})) for knob, vs in values.items() for v in vs]


# --------------------------------------------------------------------------------------
# Measuring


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
        :func:`~raytracer.film.to_8bit` value differs in any channel.

    Notes
    -----
    PSNR and SSIM are taken on clipped images because the renderer's output is
    clipped before it is quantised (SPEC.md section 4): light above 1 that a
    viewer never sees should not count as error. The absolute errors keep it.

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


@dataclass
class Measurement:
    """A setting rendered ``repeat`` times: its image, median times and ray counts.

    ``cpu_seconds`` is the CPU time of this process alone (not of worker
    processes): on a machine shared with other work it varies less than wall time.
    """

    image: NDArray
    seconds: float
    runs: list[float]
    rays: dict[str, int]
    cpu_seconds: float = math.nan
    cpu_runs: list[float] = field(default_factory=list)


def measure(
    world: World,
    setting: Setting,
    *,
    size: tuple[int, int],
    repeat: int = 1,
    workers: int = 1,
) -> Measurement:
    """Render ``setting`` ``repeat`` times in this process.

    Parameters
    ----------
    world : World
        The flattened scene (flattening is not timed).
    setting : Setting
    size : (int, int)
        ``(width, height)``.
    repeat : int
        Renders to take the median wall time of.
    workers : int
        Worker processes per render (1: this process; pool start-up is then timed too).

    Returns
    -------
    Measurement
        ``image (H, W, 3) float64`` of the last render (renders are deterministic),
        the median and every run's seconds, and rays per kind with ``total``.
    """
    from raytracer.render import render_full

    runs, cpu_runs = [], []
    for _ in range(max(1, repeat)):
        start, cpu = time.perf_counter(), time.process_time()
        result = render_full(world, size=size, workers=workers, **setting.options())
        runs.append(time.perf_counter() - start)
        cpu_runs.append(time.process_time() - cpu)
    rays = {kind: int(result.stats.rays.get(kind, 0)) for kind in ("camera", "shadow", "bounce")}
    rays["total"] = int(result.stats.total_rays)
    return Measurement(
        result.image,
        statistics.median(runs),
        runs,
        rays,
        statistics.median(cpu_runs),
        cpu_runs,
    )


@dataclass
class Study:
    """A finished study: the rows and what they were measured against.

    Attributes
    ----------
    rows : list of dict
        One per knob and value, with the keys of :data:`COLUMNS`.
    source : str
        The scene's name (its path when it came from a file).
    size : (int, int)
        ``(width, height)`` of every render.
    repeat, workers : int
    quick : bool
    reference : Setting or None
        The reference's setting (None when an image was given).
    reference_seconds : float
        Time of the one reference render (nan when an image was given).
    reference_rays : int
    primitives : dict
        ``{"spheres": S, "triangles": T}``, to tell whether the default builds a BVH.
    warnings : list of warnings.WarningMessage
        Everything warned while loading and rendering, each distinct one once.
    bvh_difference : dict
        For each BVH value studied, ``(max_abs, frac_8bit)`` of its image against
        the baseline's (BVH default): the BVH must change nothing but time, and
        rounding in the traversal may change the last bits only.
    """

    rows: list[dict]
    source: str
    size: tuple[int, int]
    repeat: int
    workers: int
    quick: bool
    reference: Setting | None
    reference_seconds: float
    reference_rays: int
    primitives: dict[str, int]
    warnings: list[warnings.WarningMessage] = field(default_factory=list)
    bvh_difference: dict[str, tuple[float, float]] = field(default_factory=dict)


def run_study(
    scene: Scene | World | str | Path,
    *,
    size: tuple[int, int] | None = None,
    repeat: int | None = None,
    quick: bool = False,
    workers: int = 1,
    reference: Mapping[str, Any] | NDArray | None = None,
) -> list[dict]:
    """Render a scene across the accuracy knobs; one row of measurements per setting.

    Parameters
    ----------
    scene : Scene, World, str or Path
        The scene, its flattened world, or a ``.scd`` path.
    size : (int, int) or None
        ``(width, height)``; None: 128x128, or 32x32 with ``quick``.
    repeat : int or None
        Renders per setting, of which the median time is kept; None: 3, or 1 with
        ``quick``.
    quick : bool
        Few settings (spp 1/4/16, depth 0/1/3, both precisions, jitter off/on, BVH
        off/default) and a cheaper reference (64 spp, depth 6).
    workers : int
        Worker processes per render; 1 (the default) keeps every setting on one
        core so that times compare like with like.
    reference : mapping, (H, W, 3) array or None
        None: the converged reference (256 spp, depth 8, float64, regular; 64 spp,
        depth 6 with ``quick``). A mapping overrides fields of it, e.g.
        ``{"spp": 1024}``. An array is used as the reference image itself.

    Returns
    -------
    list of dict
        Rows with the keys of :data:`COLUMNS`: ``knob`` and ``value`` (the knob
        varied and its value), the setting (``spp, depth, dtype, jitter, bvh``),
        ``seconds`` (median wall time), ``cpu_seconds`` (median CPU time of this
        process), ``rays`` (total; also ``camera_rays``,
        ``shadow_rays``, ``bounce_rays``), ``rays_per_second``, and the errors of
        :func:`compare` (``psnr`` is inf where the image equals the reference).

    Warns
    -----
    Whatever loading and rendering warn (e.g. SceneWarning, RenderWarning for
    float32 on a large scene), each distinct warning once, after the study.
    :func:`run_study_full` records them instead.
    """
    study = run_study_full(
        scene, size=size, repeat=repeat, quick=quick, workers=workers, reference=reference
    )
    for caught in study.warnings:
        warnings.warn(caught.message, caught.category, stacklevel=2)
    return study.rows


def run_study_full(
    scene: Scene | World | str | Path,
    *,
    size: tuple[int, int] | None = None,
    repeat: int | None = None,
    quick: bool = False,
    workers: int = 1,
    reference: Mapping[str, Any] | NDArray | None = None,
    progress: Callable[[str], None] | None = None,
) -> Study:
    """:func:`run_study`, returning the reference used and the warnings recorded too.

    Extra parameters
    ----------------
    progress : callable or None
        Called with a line of text as each render finishes (e.g. ``print``).
    """
    size = tuple(int(v) for v in (size or (QUICK_SIZE if quick else DEFAULT_SIZE)))
    repeat = int(repeat if repeat is not None else (1 if quick else DEFAULT_REPEAT))
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat}")
    say = progress or (lambda line: None)
    # Record every warning (parsing, flattening, float32 checks): a study renders
    # the same world dozens of times and must neither crash on nor repeat them.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        world = as_world(scene)
        ref_setting, ref_image, ref_seconds, ref_rays = _reference(
            world, reference, quick=quick, size=size, workers=workers
        )
        if ref_setting is not None:
            say(f"reference: {ref_setting.describe()}: {ref_seconds:.2f} s, {ref_rays:,} rays")

        # The baseline is in every knob's sweep: render each distinct setting once.
        settings = list(dict.fromkeys(setting for _, setting in sweep(quick=quick)))
        measured: dict[Setting, Measurement] = {}
        # Repeats go round the whole sweep rather than back to back: a burst of load
        # from other processes then slows one run of several settings, which the
        # median drops, instead of every run of one setting.
        for round_ in range(repeat):
            for setting in settings:
                m = measure(world, setting, size=size, repeat=1, workers=workers)
                if setting in measured:
                    measured[setting].runs += m.runs
                    measured[setting].cpu_runs += m.cpu_runs
                else:
                    measured[setting] = m
                say(
                    f"[{round_ + 1}/{repeat}] {setting.describe()}: {m.seconds:.3f} s, "
                    f"{m.rays['total']:,} rays"
                )
        for m in measured.values():
            m.seconds = statistics.median(m.runs)
            m.cpu_seconds = statistics.median(m.cpu_runs)
        errors = {setting: compare(m.image, ref_image) for setting, m in measured.items()}
        rows = [_row(knob, s, measured[s], errors[s]) for knob, s in sweep(quick=quick)]
    base = measured[BASELINE].image
    bvh_difference = {}
    for setting, m in measured.items():
        if setting == replace(BASELINE, bvh=setting.bvh):
            d = compare(m.image, base)
            bvh_difference[setting.bvh] = (d["max_abs"], d["frac_8bit"])
    return Study(
        rows=rows,
        source=world.source,
        size=size,
        repeat=repeat,
        workers=workers,
        quick=quick,
        reference=ref_setting,
        reference_seconds=ref_seconds,
        reference_rays=ref_rays,
        primitives={"spheres": world.spheres.count, "triangles": world.triangles.count},
        warnings=_distinct(caught),
        bvh_difference=bvh_difference,
    )


def _reference(world, reference, *, quick, size, workers):
    """The reference image: given, or rendered once from a (possibly overridden) setting."""
    if reference is not None and not isinstance(reference, Mapping):
        image = np.asarray(reference, dtype=np.float64)
        if image.shape != (size[1], size[0], 3):
            raise ValueError(
                f"reference image has shape {image.shape}, expected {(size[1], size[0], 3)}"
            )
        return None, image, math.nan, 0
    setting = replace(QUICK_REFERENCE if quick else REFERENCE, **dict(reference or {}))
    m = measure(world, setting, size=size, repeat=1, workers=workers)
    return setting, m.image, m.seconds, m.rays["total"]


def _row(knob: str, setting: Setting, m: Measurement, errors: dict[str, float]) -> dict:
    row = {"knob": knob, "value": getattr(setting, knob), **setting.__dict__}
    row.update(
        seconds=m.seconds,
        cpu_seconds=m.cpu_seconds,
        rays=m.rays["total"],
        camera_rays=m.rays["camera"],
        shadow_rays=m.rays["shadow"],
        bounce_rays=m.rays["bounce"],
        rays_per_second=m.rays["total"] / m.seconds if m.seconds > 0 else math.nan,
    )
    row.update(errors)
    return row


def _distinct(caught: Iterable[warnings.WarningMessage]) -> list[warnings.WarningMessage]:
    seen, out = set(), []
    for w in caught:
        key = (w.category, str(w.message))
        if key not in seen:
            seen.add(key)
            out.append(w)
    return out


# --------------------------------------------------------------------------------------
# Reading the rows


def setting_of(row: Mapping[str, Any]) -> tuple:
    """The setting columns of a row, as a hashable key (rows of one setting share it)."""
    return tuple(row.get(k) for k in SETTING_COLUMNS)


def describe(row: Mapping[str, Any]) -> str:
    """A row's setting in words.

    Examples
    --------
    >>> describe({"spp": 16, "depth": 3, "dtype": "float32", "jitter": True, "bvh": "off"})
    'spp 16, depth 3, float32, jittered, BVH off'
    """
    sampling = "jittered" if row["jitter"] else "regular"
    return f"spp {row['spp']}, depth {row['depth']}, {row['dtype']}, {sampling}, BVH {row['bvh']}"


def short_label(row: Mapping[str, Any]) -> str:
    """What distinguishes a row's setting from the baseline, e.g. ``'spp 16'``.

    Examples
    --------
    >>> short_label({"spp": 4, "depth": 0, "dtype": "float64", "jitter": False, "bvh": "default"})
    'depth 0'
    """
    parts = []
    for key in SETTING_COLUMNS:
        value, base = row.get(key), getattr(BASELINE, key)
        if value == base:
            continue
        if key == "jitter":
            parts.append("jittered" if value else "regular")
        elif key == "dtype":
            parts.append(str(value))
        elif key == "bvh":
            parts.append(f"BVH {value}")
        else:
            parts.append(f"{key} {value}")
    return ", ".join(parts) or "baseline"


def _distinct_rows(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    seen, out = set(), []
    for row in rows:
        key = setting_of(row)
        if key == (None,) * len(SETTING_COLUMNS):
            key = id(row)  # hand-made rows without settings are all distinct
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
        r for r in _distinct_rows(rows) if not (math.isnan(r["seconds"]) or math.isnan(r["psnr"]))
    ]

    def dominates(a, b) -> bool:
        # No cycles even with a tolerance: a cycle would need equal times and
        # PSNRs each more than `tolerance` above the next.
        no_worse = a["seconds"] <= b["seconds"] and a["psnr"] >= b["psnr"] - tolerance
        return no_worse and (a["seconds"] < b["seconds"] or a["psnr"] > b["psnr"] + tolerance)

    front = [r for r in candidates if not any(dominates(o, r) for o in candidates)]
    return sorted(front, key=lambda r: (r["seconds"], -r["psnr"]))


# The quality levels of :func:`cheapest`, in the order the summary lists them.
QUALITY_LEVELS = ("psnr", "ssim", "frac_8bit", "all")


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
    rows = _distinct_rows(rows)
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


# --------------------------------------------------------------------------------------
# Writing the outputs


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if value == math.inf else f"{value:.6g}"
    return str(value)


def write_csv(rows: Iterable[Mapping[str, Any]], path: str | Path) -> Path:
    """Write rows as CSV with the columns of :data:`COLUMNS`.

    Floats keep six significant digits; an infinite PSNR is written ``inf`` and
    booleans ``true``/``false``.
    """
    path = Path(path)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([_cell(row[c]) for c in COLUMNS])
    return path


def _db(value: float) -> str:
    return "inf dB (identical)" if value == math.inf else f"{value:.2f} dB"


def _ratio(a: float, b: float) -> str:
    if not b > 0:
        return "n/a"
    return f"{a / b:.0f}x" if a / b >= 10 else f"{a / b:.2g}x"


def _knob_rows(rows: list[dict], knob: str) -> list[dict]:
    return [r for r in rows if r["knob"] == knob]


# Images of BVH settings closer than this to the baseline's differ by traversal
# rounding only (the same rays hit the same primitives; ~1e-12 measured here).
BVH_TOLERANCE = 1e-9


def _bvh_verdict(difference: Mapping[str, tuple[float, float]]) -> str:
    others = {v: d for v, d in difference.items() if v != BASELINE.bvh}
    if not others:
        return "no BVH setting other than the default was studied"
    if all(d == (0.0, 0.0) for d in others.values()):
        return "the images are bit-identical, so the BVH changes only time"
    wrong = {v: d for v, d in others.items() if d[0] > BVH_TOLERANCE or d[1] > 0}
    if not wrong:
        worst = max(d[0] for d in others.values())
        return (
            f"the images agree to {worst:.1g} (traversal rounding; no 8-bit pixel differs), "
            "so the errors are the same and the BVH changes only time"
        )
    changed = "; ".join(
        f"BVH {v} changes the image against the default (max difference {d[0]:.2g}, "
        f"{d[1]:.1%} of pixels at 8 bits)"
        for v, d in wrong.items()
    )
    return (
        f"{changed}: a few isolated pixels are usually ties between two surfaces at nearly "
        "the same distance, which rounding decides; widespread differences mean a BVH bug"
    )


def knob_sentences(study: Study) -> dict[str, str]:
    """One sentence per knob on what it costs (time, rays) and buys (error)."""
    rows, out = study.rows, {}
    spp = sorted(_knob_rows(rows, "spp"), key=lambda r: r["spp"])
    if len(spp) > 1:
        lo, hi = spp[0], spp[-1]
        out["spp"] = (
            f"Samples per pixel ({lo['spp']} to {hi['spp']}, regular grid): "
            f"{_ratio(hi['camera_rays'], lo['camera_rays'])} the camera rays and "
            f"{_ratio(hi['seconds'], lo['seconds'])} the time ({lo['seconds']:.3g} to "
            f"{hi['seconds']:.3g} s) buy PSNR {_db(lo['psnr'])} to {_db(hi['psnr'])} and mean "
            f"absolute error {lo['mean_abs']:.2g} to {hi['mean_abs']:.2g}; at {hi['spp']} spp "
            f"{hi['frac_8bit']:.1%} of pixels still differ from the reference in 8 bits."
        )
    depth = sorted(_knob_rows(rows, "depth"), key=lambda r: r["depth"])
    if len(depth) > 1:
        lo, hi = depth[0], depth[-1]
        if all(r["bounce_rays"] == 0 for r in depth):
            out["depth"] = (
                f"Bounce depth ({lo['depth']} to {hi['depth']}): the scene has no mirrors, so "
                f"no depth traces a bounce ray and the error is the same at every depth "
                f"(PSNR {_db(lo['psnr'])}); only timing noise differs."
            )
        else:
            # The shallowest depth already within 0.1 dB of the deepest one studied.
            enough = next(r for r in depth if r["psnr"] >= hi["psnr"] - 0.1)
            if enough is hi:
                tail = f"PSNR still improves from depth {depth[-2]['depth']} to {hi['depth']}."
            else:
                tail = f"depth {enough['depth']} is already within 0.1 dB of depth {hi['depth']}."
            out["depth"] = (
                f"Bounce depth ({lo['depth']} to {hi['depth']}): {hi['bounce_rays']:,} bounce "
                f"rays and {_ratio(hi['seconds'], lo['seconds'])} the time ({lo['seconds']:.3g} "
                f"to {hi['seconds']:.3g} s) buy PSNR {_db(lo['psnr'])} to {_db(hi['psnr'])} "
                f"(8-bit differences {lo['frac_8bit']:.1%} to {hi['frac_8bit']:.1%}); {tail}"
            )
    by_dtype = {r["dtype"]: r for r in _knob_rows(rows, "dtype")}
    if {"float32", "float64"} <= by_dtype.keys():
        f32, f64 = by_dtype["float32"], by_dtype["float64"]
        out["dtype"] = (
            f"Precision: float32 takes {_ratio(f32['seconds'], f64['seconds'])} the time of "
            f"float64 ({f32['seconds']:.3g} vs {f64['seconds']:.3g} s) at PSNR {_db(f32['psnr'])} "
            f"vs {_db(f64['psnr'])} (max absolute error {f32['max_abs']:.2g} vs "
            f"{f64['max_abs']:.2g}, 8-bit differences {f32['frac_8bit']:.1%} vs "
            f"{f64['frac_8bit']:.1%})."
        )
    by_jitter = {r["jitter"]: r for r in _knob_rows(rows, "jitter")}
    if {False, True} <= by_jitter.keys():
        reg, jit = by_jitter[False], by_jitter[True]
        out["jitter"] = (
            f"Sampling: jittered (seed {SEED}) instead of regular at {reg['spp']} spp takes "
            f"{_ratio(jit['seconds'], reg['seconds'])} the time ({jit['seconds']:.3g} vs "
            f"{reg['seconds']:.3g} s), traces the same camera rays, and gives PSNR "
            f"{_db(jit['psnr'])} vs {_db(reg['psnr'])} (mean absolute error "
            f"{jit['mean_abs']:.2g} vs {reg['mean_abs']:.2g})."
        )
    bvh = _knob_rows(rows, "bvh")
    if len(bvh) > 1:
        times = ", ".join(f"{r['bvh']} {r['seconds']:.3g} s" for r in bvh)
        built = [f"{n} {kind}" for kind, n in study.primitives.items() if n > BVH_THRESHOLD]
        default = (
            f"the default builds one here ({', '.join(built)} > {BVH_THRESHOLD})"
            if built
            else f"the default builds none here (no kind has more than {BVH_THRESHOLD} "
            f"primitives), so default equals off"
        )
        verdict = _bvh_verdict(study.bvh_difference)
        out["bvh"] = f"BVH: {times}; {verdict}; {default}."
    return out


def _wrap(text: str, indent: str = "") -> list[str]:
    return textwrap.wrap(text, 96, initial_indent=indent, subsequent_indent=indent + "  ")


def summarize(study: Study, *, psnr: float = 40.0, ssim: float = 0.99) -> str:
    """The plain-text summary: reference, cheapest setting per quality level, knobs."""
    w, h = study.size
    quick = " (--quick)" if study.quick else ""
    lines = _wrap(
        f"Accuracy versus time: {Path(study.source).name} at {w}x{h}{quick}, median of "
        f"{study.repeat} in-process render(s) per setting (in rounds over all settings), "
        f"{study.workers} worker(s)."
    )
    if study.reference is None:
        reference = "Reference: an image given by the caller."
    else:
        ref = study.reference
        k = math.isqrt(ref.spp)
        grid = "jittered" if ref.jitter else "regular"
        reference = (
            f"Reference: {ref.spp} spp ({k}x{k} {grid} grid), depth {ref.depth}, {ref.dtype}, "
            f"BVH {ref.bvh}, rendered once: {study.reference_seconds:.2f} s, "
            f"{study.reference_rays:,} rays."
        )
    lines += ["", *_wrap(reference)]
    lines += _wrap(f"Baseline (each knob varies alone around it): {BASELINE.describe()}.")
    lines += _wrap(
        "Errors: PSNR and SSIM (skimage.metrics, data_range=1) of the images clipped to "
        "[0, 1]; max and mean absolute error of the linear (unclipped) images; 8-bit "
        "differences: fraction of pixels whose to_8bit value differs in any channel."
    )
    lines += ["", "Cheapest setting reaching each quality level:"]
    names = {
        "psnr": f"PSNR >= {psnr:g} dB",
        "ssim": f"SSIM >= {ssim:g}",
        "frac_8bit": "zero 8-bit differences",
        "all": "all three",
    }
    for level, row in cheapest(study.rows, psnr=psnr, ssim=ssim).items():
        if row is None:
            found = "none of the settings studied"
        else:
            found = (
                f"{describe(row)} ({row['seconds']:.3g} s, PSNR {_db(row['psnr'])}, "
                f"SSIM {row['ssim']:.4f}, 8-bit differences {row['frac_8bit']:.2%})"
            )
        lines += _wrap(f"{names[level]}: {found}", "  ")
    lines += ["", "What each knob costs and buys:"]
    for sentence in knob_sentences(study).values():
        lines += _wrap(sentence, "  ")
    front = ", ".join(short_label(r) for r in pareto(study.rows))
    lines += ["", *_wrap(f"Pareto front (time vs PSNR), fastest first: {front}.")]
    if study.warnings:
        lines += ["", "Warnings while loading and rendering:"]
        for caught in study.warnings:
            lines += _wrap(f"{caught.category.__name__}: {caught.message}", "  ")
    lines += [
        "",
        *_wrap(
            f"Times are wall-clock measurements on this machine ({os.cpu_count()} cores, "
            "possibly shared with other work) and noisy; the CSV's cpu_seconds (CPU time of "
            "this process) varies less under other load. Ray counts and errors are exact and "
            "reproducible."
        ),
    ]
    return "\n".join(lines) + "\n"


def plot_pareto(study: Study, path: str | Path) -> bool:
    """Plot PSNR and mean absolute error against time, the Pareto front highlighted.

    Needs matplotlib (the ``notebooks`` extra), imported here so that the study
    runs without it.

    Returns
    -------
    bool
        False, with a note on stderr, when matplotlib is not installed.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
    except ImportError:
        print(
            "raytracer.study: matplotlib is not installed, so pareto.png was not written "
            "(pip install 'raytracer[notebooks]')",
            file=sys.stderr,
        )
        return False
    rows = _distinct_rows(study.rows)
    front = pareto(rows)
    on_front = {id(r) for r in front}
    finite = [r["psnr"] for r in rows if math.isfinite(r["psnr"])]
    # An image equal to the reference has infinite PSNR: draw it at the top edge.
    top = max(finite, default=0.0) + 3.0
    positive = [r["mean_abs"] for r in rows if r["mean_abs"] > 0]
    floor = min(positive, default=1.0) / 3.0

    # A Figure without pyplot: no global backend state is touched.
    figure = Figure(figsize=(12, 5), layout="constrained")
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    colours = {
        "spp": "tab:blue",
        "depth": "tab:orange",
        "dtype": "tab:green",
        "jitter": "tab:red",
        "bvh": "tab:purple",
    }
    for axis, value_of, log_y in (
        (left, lambda r: r["psnr"] if math.isfinite(r["psnr"]) else top, False),
        (right, lambda r: max(r["mean_abs"], floor), True),
    ):
        for row in rows:
            baseline = short_label(row) == "baseline"
            axis.scatter(
                row["seconds"],
                value_of(row),
                s=60 if id(row) in on_front else 25,
                color="black" if baseline else colours.get(row["knob"], "grey"),
                zorder=3,
                edgecolors="gold" if id(row) in on_front else "none",
                linewidths=2,
            )
        axis.step(
            [r["seconds"] for r in front],
            [value_of(r) for r in front],
            where="post",
            color="gold",
            linewidth=2,
            zorder=2,
        )
        axis.set_xscale("log")
        if log_y:
            axis.set_yscale("log")
        axis.set_xlabel(f"seconds (median of {study.repeat})")
        axis.grid(True, which="both", alpha=0.3)
        _label_points(axis, rows, value_of)
    left.set_ylabel("PSNR, dB (clipped images; higher is better)")
    right.set_ylabel("mean absolute error (linear images; lower is better)")
    marker = {"marker": "o", "linestyle": "none"}
    handles = [
        Line2D([], [], color="gold", linewidth=2, label="Pareto front (time vs PSNR)"),
        Line2D([], [], color="black", label="baseline", **marker),
        *(Line2D([], [], color=c, label=knob, **marker) for knob, c in colours.items()),
    ]
    # Outside the axes: inside, it would hide points (needs matplotlib >= 3.7).
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    w, h = study.size
    figure.suptitle(f"{Path(study.source).name}, {w}x{h}: error against time, one knob at a time")
    figure.savefig(path, dpi=120)
    return True


def _label_points(axis, rows, value_of) -> None:
    """Label each point by its setting, moving labels down until they do not overlap.

    Settings that differ only in time (BVH, float32, depth on a scene without
    mirrors) sit at one height, so their labels would print over each other.
    """
    axis.autoscale_view()
    placed: list[tuple[float, float]] = []  # display coordinates of labels so far
    for row in sorted(rows, key=lambda r: r["seconds"]):
        x, y = row["seconds"], value_of(row)
        px, py = axis.transData.transform((x, y))
        dy = 4
        # One label is ~8 points high and, at fontsize 7, up to ~60 points wide.
        while any(abs(px - qx) < 60 and abs(py + dy - qy) < 9 for qx, qy in placed):
            dy -= 9
        placed.append((px, py + dy))
        label = short_label(row) + ("" if math.isfinite(row["psnr"]) else " (PSNR inf)")
        axis.annotate(
            label,
            (x, y),
            textcoords="offset points",
            xytext=(4, dy),
            fontsize=7,
            arrowprops={"arrowstyle": "-", "color": "grey", "lw": 0.5} if dy < 0 else None,
        )


def write_outputs(study: Study, out: str | Path) -> dict[str, Path]:
    """Write ``study.csv``, ``summary.txt`` and (with matplotlib) ``pareto.png``.

    Returns
    -------
    dict
        ``{"csv": path, "summary": path}`` and ``"plot": path`` when it was written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = {"csv": write_csv(study.rows, out / "study.csv")}
    summary = out / "summary.txt"
    summary.write_text(summarize(study))
    written["summary"] = summary
    if plot_pareto(study, out / "pareto.png"):
        written["plot"] = out / "pareto.png"
    return written


# --------------------------------------------------------------------------------------
# The command line


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 128x128, got '{text}'")
    return int(match[1]), int(match[2])


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m raytracer.study``."""
    p = argparse.ArgumentParser(
        prog="python -m raytracer.study",
        description="Measure what accuracy costs in time: render a scene across samples per "
        "pixel, bounce depth, precision, jitter and BVH, one knob at a time around a baseline "
        f"({BASELINE.describe()}), and compare every image with a converged reference "
        f"({REFERENCE.spp} spp, depth {REFERENCE.depth}, {REFERENCE.dtype}, regular grid) by "
        "PSNR, SSIM, max/mean absolute error and 8-bit differences.",
        epilog="Writes study.csv, summary.txt and pareto.png (pareto.png needs matplotlib). "
        "Errors in the scene are reported as file:line:col: message, with exit status 1.",
    )
    p.add_argument("scene", type=Path, help="the scene file (.scd)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="folder for the outputs, created if needed (default: study-<scene name>)",
    )
    p.add_argument(
        "--size",
        type=_size,
        default=None,
        metavar="WxH",
        help="image size in pixels (default: 128x128; 32x32 with --quick)",
    )
    p.add_argument(
        "--repeat",
        type=_positive,
        default=None,
        metavar="R",
        help="renders per setting; the median time is reported (default: 3; 1 with --quick)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a fast look: few settings (spp 1/4/16, depth 0/1/3, float32/64, jitter off/on, "
        "BVH off/default), reference 64 spp depth 6, small image, one render each",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        default=1,
        metavar="N",
        help="worker processes per render (default: 1, so that every setting is timed on one core)",
    )
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress lines on stderr (the summary is still printed)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the study from the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    out = args.out if args.out is not None else Path(f"study-{args.scene.stem}")
    try:
        out.mkdir(parents=True, exist_ok=True)  # fail before the work, not after it
        study = run_study_full(
            args.scene,
            size=args.size,
            repeat=args.repeat,
            quick=args.quick,
            workers=args.workers,
            progress=None if args.quiet else lambda line: print(line, file=sys.stderr),
        )
        for caught in study.warnings:
            print(f"warning: {caught.message}", file=sys.stderr)
        written = write_outputs(study, out)
    except SceneError as e:
        print(str(e), file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("raytracer.study: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (OSError, ValueError, MemoryError) as e:
        print(f"raytracer.study: {e}", file=sys.stderr)
        return EXIT_ERROR
    print(summarize(study), end="")
    print("\nWrote " + ", ".join(str(p) for p in written.values()))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

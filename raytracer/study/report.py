"""Writing a study down: the CSV of its rows, the plain-text summary, and the plot.

:func:`write_outputs` writes all three into a folder: ``study.csv``
(:func:`write_csv`), ``summary.txt`` (:func:`summarize`: the reference, the
cheapest setting per quality level, a sentence per knob from
:func:`knob_sentences`, the Pareto front) and, when matplotlib is installed,
``pareto.png`` (:func:`raytracer.study.plot.plot_pareto`).
"""

from __future__ import annotations

import csv
import math
import os
import textwrap
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from raytracer.accel.aggregate import BVH_THRESHOLD
from raytracer.study.metrics import cheapest, pareto
from raytracer.study.plot import plot_pareto
from raytracer.study.run import COLUMNS, Study
from raytracer.study.sweep import (
    BASELINE,
    SEED,
    describe,
    for_scene,
    grid_label,
    setting_of,
    short_label,
)

# Images of BVH settings closer than this to the baseline's differ by traversal
# rounding only (the same rays hit the same primitives, so only the last bits of
# a hit distance can change).
BVH_TOLERANCE = 1e-9


def _cell(value: Any) -> str:
    if value is None:  # light samples of a scene without area lights
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if value == math.inf else f"{value:.6g}"
    return str(value)


def write_csv(rows: Iterable[Mapping[str, Any]], path: str | Path) -> Path:
    """Write rows as CSV with the columns of :data:`~raytracer.study.run.COLUMNS`.

    Floats keep six significant digits; an infinite PSNR is written ``inf``,
    booleans ``true``/``false``, and None (the light samples of a scene without
    area lights) as an empty cell.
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


def _spp_sentence(rows: list[dict]) -> str | None:
    spp = sorted(_knob_rows(rows, "spp"), key=lambda r: r["spp"])
    if len(spp) < 2:
        return None
    lo, hi = spp[0], spp[-1]
    return (
        f"Samples per pixel ({lo['spp']} to {hi['spp']}, regular grid): "
        f"{_ratio(hi['camera_rays'], lo['camera_rays'])} the camera rays and "
        f"{_ratio(hi['seconds'], lo['seconds'])} the time ({lo['seconds']:.3g} to "
        f"{hi['seconds']:.3g} s) buy PSNR {_db(lo['psnr'])} to {_db(hi['psnr'])} and mean "
        f"absolute error {lo['mean_abs']:.2g} to {hi['mean_abs']:.2g}; at {hi['spp']} spp "
        f"{hi['frac_8bit']:.1%} of pixels still differ from the reference in 8 bits."
    )


def _depth_sentence(rows: list[dict]) -> str | None:
    depth = sorted(_knob_rows(rows, "depth"), key=lambda r: r["depth"])
    if len(depth) < 2:
        return None
    lo, hi = depth[0], depth[-1]
    if all(r["bounce_rays"] == 0 and r.get("refraction_rays", 0) == 0 for r in depth):
        return (
            f"Bounce depth ({lo['depth']} to {hi['depth']}): the scene has no mirrors or "
            f"glass, so no depth traces a bounce ray and the error is the same at every depth "
            f"(PSNR {_db(lo['psnr'])}); only timing noise differs."
        )
    rays = f"{hi['bounce_rays']:,} bounce"
    if hi.get("refraction_rays", 0):
        rays += f" and {hi['refraction_rays']:,} refraction"
    # The shallowest depth already within 0.1 dB of the deepest one studied.
    enough = next(r for r in depth if r["psnr"] >= hi["psnr"] - 0.1)
    if enough is hi:
        tail = f"PSNR still improves from depth {depth[-2]['depth']} to {hi['depth']}."
    else:
        tail = f"depth {enough['depth']} is already within 0.1 dB of depth {hi['depth']}."
    return (
        f"Bounce depth ({lo['depth']} to {hi['depth']}): {rays} "
        f"rays and {_ratio(hi['seconds'], lo['seconds'])} the time ({lo['seconds']:.3g} "
        f"to {hi['seconds']:.3g} s) buy PSNR {_db(lo['psnr'])} to {_db(hi['psnr'])} "
        f"(8-bit differences {lo['frac_8bit']:.1%} to {hi['frac_8bit']:.1%}); {tail}"
    )


def _dtype_sentence(rows: list[dict]) -> str | None:
    by_dtype = {r["dtype"]: r for r in _knob_rows(rows, "dtype")}
    if not {"float32", "float64"} <= by_dtype.keys():
        return None
    f32, f64 = by_dtype["float32"], by_dtype["float64"]
    return (
        f"Precision: float32 takes {_ratio(f32['seconds'], f64['seconds'])} the time of "
        f"float64 ({f32['seconds']:.3g} vs {f64['seconds']:.3g} s) at PSNR {_db(f32['psnr'])} "
        f"vs {_db(f64['psnr'])} (max absolute error {f32['max_abs']:.2g} vs "
        f"{f64['max_abs']:.2g}, 8-bit differences {f32['frac_8bit']:.1%} vs "
        f"{f64['frac_8bit']:.1%})."
    )


def _jitter_sentence(rows: list[dict]) -> str | None:
    by_jitter = {r["jitter"]: r for r in _knob_rows(rows, "jitter")}
    if not {False, True} <= by_jitter.keys():
        return None
    reg, jit = by_jitter[False], by_jitter[True]
    return (
        f"Sampling: jittered (seed {SEED}) instead of regular at {reg['spp']} spp takes "
        f"{_ratio(jit['seconds'], reg['seconds'])} the time ({jit['seconds']:.3g} vs "
        f"{reg['seconds']:.3g} s), traces the same camera rays, and gives PSNR "
        f"{_db(jit['psnr'])} vs {_db(reg['psnr'])} (mean absolute error "
        f"{jit['mean_abs']:.2g} vs {reg['mean_abs']:.2g})."
    )


def _light_samples_sentence(rows: list[dict]) -> str | None:
    light = sorted(_knob_rows(rows, "light_samples"), key=lambda r: r["light_samples"])
    if len(light) < 2:
        return None
    lo, hi = light[0], light[-1]
    # The fewest samples already within 0.1 dB of the most studied.
    enough = next(r for r in light if r["psnr"] >= hi["psnr"] - 0.1)
    if enough is hi:
        tail = (
            f"PSNR still improves from {light[-2]['light_samples']} to "
            f"{hi['light_samples']} samples."
        )
    else:
        n = enough["light_samples"]
        tail = (
            f"{n} sample{' is' if n == 1 else 's are'} already within 0.1 dB of "
            f"{hi['light_samples']}."
        )
    return (
        f"Light samples per area light ({lo['light_samples']} to {hi['light_samples']}, "
        f"a regular grid on the light, at {lo['spp']} spp): "
        f"{_ratio(hi['shadow_rays'], lo['shadow_rays'])} the shadow rays and "
        f"{_ratio(hi['seconds'], lo['seconds'])} the time ({lo['seconds']:.3g} to "
        f"{hi['seconds']:.3g} s) buy PSNR {_db(lo['psnr'])} to {_db(hi['psnr'])} and mean "
        f"absolute error {lo['mean_abs']:.2g} to {hi['mean_abs']:.2g} (8-bit differences "
        f"{lo['frac_8bit']:.1%} to {hi['frac_8bit']:.1%}); {tail}"
    )


def _bvh_sentence(study: Study) -> str | None:
    bvh = _knob_rows(study.rows, "bvh")
    if len(bvh) < 2:
        return None
    times = ", ".join(f"{r['bvh']} {r['seconds']:.3g} s" for r in bvh)
    built = [f"{n} {kind} primitives" for kind, n in study.primitives.items() if n > BVH_THRESHOLD]
    default = (
        f"the default builds one here ({', '.join(built)}, more than {BVH_THRESHOLD})"
        if built
        else f"the default builds none here (no kind has more than {BVH_THRESHOLD} "
        f"primitives), so default equals off"
    )
    return f"BVH: {times}; {_bvh_verdict(study.bvh_difference)}; {default}."


def knob_sentences(study: Study) -> dict[str, str]:
    """One sentence per knob on what it costs (time, rays) and buys (error).

    Returns
    -------
    dict
        ``{knob: sentence}`` for each knob the study varied over two values or more.
    """
    sentences = {
        "spp": _spp_sentence(study.rows),
        "depth": _depth_sentence(study.rows),
        "dtype": _dtype_sentence(study.rows),
        "jitter": _jitter_sentence(study.rows),
        "bvh": _bvh_sentence(study),
        "light_samples": _light_samples_sentence(study.rows),
    }
    return {knob: text for knob, text in sentences.items() if text is not None}


def _wrap(text: str, indent: str = "") -> list[str]:
    return textwrap.wrap(text, 96, initial_indent=indent, subsequent_indent=indent + "  ")


def _reference_line(study: Study) -> str:
    if study.reference is None:
        return "Reference: an image given by the caller."
    ref = study.reference
    k = math.isqrt(ref.spp)
    grid = "jittered" if ref.jitter else "regular"
    light = ""
    if ref.light_samples is not None:
        n = math.isqrt(ref.light_samples)
        light = f", {ref.light_samples} light samples ({n}x{n} {grid} grid)"
    return (
        f"Reference: {ref.spp} spp ({k}x{k} {grid} grid), depth {ref.depth}{light}, "
        f"{ref.dtype}, BVH {ref.bvh}, rendered once: {study.reference_seconds:.2f} s, "
        f"{study.reference_rays:,} rays."
    )


def _grid_line(study: Study) -> str:
    """What a grid study combined: each knob's values and the number of settings."""
    values = []
    for knob, name in (
        ("spp", "spp"),
        ("depth", "depth"),
        ("light_samples", "light samples"),
        ("dtype", "precision"),
    ):
        seen = sorted({row[knob] for row in study.rows if row[knob] is not None})
        if seen:
            values.append(f"{name} {'/'.join(str(v) for v in seen)}")
    count = len({setting_of(row) for row in study.rows})
    return (
        f"Grid: every combination of {' x '.join(values)} ({count} settings; regular "
        "sampling, BVH default), so the cheapest settings and the Pareto front below are "
        "found over combinations, not one knob at a time."
    )


def summarize(study: Study, *, psnr: float = 40.0, ssim: float = 0.99) -> str:
    """The plain-text summary: reference, cheapest setting per quality level, knobs.

    Parameters
    ----------
    study : Study
    psnr, ssim : float
        The quality levels of :func:`~raytracer.study.metrics.cheapest`.

    Returns
    -------
    str
        Lines of at most 96 characters, ending with a newline.
    """
    w, h = study.size
    quick = " (--quick)" if study.quick else ""
    if study.scheduler is None:
        how = (
            f"median of {study.repeat} in-process render(s) per setting (in rounds over all "
            f"settings), {study.workers} worker(s)."
        )
    else:
        workers = sorted({row["worker"] for row in study.rows})
        how = (
            f"median of {study.repeat} render(s) per setting, each setting a task on the Dask "
            f"cluster {study.scheduler} ({len(workers)} worker(s) measured; the CSV's worker "
            "column says which worker measured which setting)."
        )
    tinted = " with tinted glass" if study.tint_glass else ""
    lines = _wrap(
        f"Accuracy versus time: {Path(study.source).name} at {w}x{h}{quick}{tinted}, {how}"
    )
    lines += ["", *_wrap(_reference_line(study))]
    baseline = for_scene(BASELINE, area_lights=study.area_lights > 0)
    if study.grid:
        lines += _wrap(_grid_line(study))
    else:
        lines += _wrap(f"Baseline (each knob varies alone around it): {baseline.describe()}.")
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
    sentences = knob_sentences(study)
    if sentences:
        lines += ["", "What each knob costs and buys:"]
        for sentence in sentences.values():
            lines += _wrap(sentence, "  ")
    if study.grid:  # grid labels hold commas themselves
        front = "; ".join(grid_label(r) for r in pareto(study.rows))
    else:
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


def write_outputs(study: Study, out: str | Path) -> dict[str, Path]:
    """Write ``study.csv``, ``summary.txt`` and (with matplotlib) ``pareto.png``.

    Without matplotlib the plot is skipped with a note on stderr; the CSV and
    the summary are written all the same.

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

"""The study's picture: error against time, one knob at a time, the Pareto front drawn.

Needs matplotlib (the ``notebooks`` extra). It is imported inside
:func:`plot_pareto`, so that the rest of the study runs without it; without it
the plot is skipped with a note on stderr.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from raytracer.study.metrics import distinct_rows, pareto
from raytracer.study.run import Study
from raytracer.study.sweep import grid_label, short_label

# One colour per knob; the baseline is drawn black.
COLOURS = {
    "spp": "tab:blue",
    "depth": "tab:orange",
    "dtype": "tab:green",
    "jitter": "tab:red",
    "bvh": "tab:purple",
    "light_samples": "tab:brown",
    "grid": "tab:blue",
}


def plot_pareto(study: Study, path: str | Path) -> bool:
    """Plot PSNR and mean absolute error against time, the Pareto front highlighted.

    Parameters
    ----------
    study : Study
    path : str or Path
        The PNG file to write.

    Returns
    -------
    bool
        True when the file was written; False, with a note on stderr, when
        matplotlib is not installed.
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
    rows = distinct_rows(study.rows)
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
                color="black" if baseline else COLOURS.get(row["knob"], "grey"),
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
        # A grid has too many points to label them all: label the front.
        if study.grid:
            _label_points(axis, front, value_of, grid_label)
        else:
            _label_points(axis, rows, value_of)
    left.set_ylabel("PSNR, dB (clipped images; higher is better)")
    right.set_ylabel("mean absolute error (linear images; lower is better)")
    marker = {"marker": "o", "linestyle": "none"}
    handles = [
        Line2D([], [], color="gold", linewidth=2, label="Pareto front (time vs PSNR)"),
        Line2D([], [], color="black", label="baseline", **marker),
        *(
            Line2D([], [], color=c, label=knob, **marker)
            for knob, c in COLOURS.items()
            if any(r["knob"] == knob for r in study.rows)
        ),
    ]
    # Outside the axes: inside, it would hide points (needs matplotlib >= 3.7).
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    w, h = study.size
    how = "every combination of the knobs" if study.grid else "one knob at a time"
    figure.suptitle(f"{Path(study.source).name}, {w}x{h}: error against time, {how}")
    figure.savefig(path, dpi=120)
    return True


def _label_points(axis, rows, value_of, label_of=short_label) -> None:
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
        label = label_of(row) + ("" if math.isfinite(row["psnr"]) else " (PSNR inf)")
        axis.annotate(
            label,
            (x, y),
            textcoords="offset points",
            xytext=(4, dy),
            fontsize=7,
            arrowprops={"arrowstyle": "-", "color": "grey", "lw": 0.5} if dy < 0 else None,
        )

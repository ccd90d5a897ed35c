"""The command line of the study, ``python -m raytracer.study SCENE``.

:func:`main` runs :func:`~raytracer.study.run.run_study_full` with the flags,
writes the outputs (:func:`~raytracer.study.report.write_outputs`) and prints the
summary. Errors in the scene are reported as ``file:line:col: message`` with exit
status 1, like ``python -m raytracer``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from raytracer.cli import options
from raytracer.core import interrupts
from raytracer.core.errors import SceneError
from raytracer.jobs.cluster import ClusterError
from raytracer.study.report import summarize, write_outputs
from raytracer.study.run import run_study_full
from raytracer.study.sweep import BASELINE, REFERENCE

EXIT_OK, EXIT_ERROR, EXIT_INTERRUPTED = 0, 1, 130
NUMERIC_WARNING = (
    "warning: floating-point trouble while rendering: the scene goes beyond what the renderer"
    " supports (docs/robustness.md), and some pixels may be wrong"
)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m raytracer.study``."""
    p = options.Parser(
        prog="python -m raytracer.study",
        description="Measure what accuracy costs in time: render a scene across samples per "
        "pixel, bounce depth, precision, jitter, BVH and, where the scene has an area light, "
        "light samples, one knob at a time around a baseline "
        f"({BASELINE.describe()}), and compare every image with a converged reference "
        f"({REFERENCE.spp} spp, depth {REFERENCE.depth}, {REFERENCE.light_samples} light "
        f"samples, {REFERENCE.dtype}, regular grid) by "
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
        type=options.size,
        default=None,
        metavar="WxH",
        help="image size in pixels (default: 128x128; 32x32 with --quick)",
    )
    p.add_argument(
        "--repeat",
        type=options.whole(1, 1000, "renders"),
        default=None,
        metavar="R",
        help="renders per setting; the median time is reported (default: 3; 1 with --quick)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a fast look: few settings (spp 1/4/16, depth 0/1/3, float32/64, jitter off/on, "
        "BVH off/default, light samples 1/4/16), reference 64 spp depth 6 64 light samples, "
        "small image, one render each",
    )
    p.add_argument(
        "--grid",
        action="store_true",
        help="every combination of spp x depth x light samples (with an area light) x "
        "precision instead of one knob at a time, so that the Pareto front and the "
        "cheapest setting per quality level are found over combinations",
    )
    p.add_argument(
        "--workers",
        type=options.whole(1, None, "worker processes"),
        default=1,
        metavar="N",
        help="worker processes per render (default: 1, so that every setting is timed on one "
        "core); with --scheduler local, the processes of the local Dask cluster",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run every setting as a task on a Dask cluster: the scheduler's address "
        "(tcp://host:8786) or 'local'; each setting's renders run on one worker, which the "
        "CSV's worker column names (needs the 'cluster' extra; see docs/cluster.md)",
    )
    p.add_argument(
        "--tint-glass",
        action="store_true",
        help="render every setting and the reference with tinted glass, as the renderer's "
        "--tint-glass (light through a transparent material takes on its colour)",
    )
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress lines on stderr (the summary is still printed)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the study from the command line; returns the exit status.

    As for ``python -m raytracer``: SIGINT and SIGTERM print one line and return
    130 or 143, and a study that is stopped or fails writes nothing (a folder
    ``--out`` made for it is removed again).
    """
    args = build_parser().parse_args(argv)
    out = args.out if args.out is not None else Path(f"study-{args.scene.stem}")
    made = not out.exists()
    try:
        with interrupts.handling():
            return _run(args, out)
    except interrupts.Interrupted as e:
        print("raytracer.study: interrupted; nothing written", file=sys.stderr)
        status = e.status
    except KeyboardInterrupt:
        print("raytracer.study: interrupted; nothing written", file=sys.stderr)
        status = EXIT_INTERRUPTED
    finally:
        if made and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
    return status


def _run(args: argparse.Namespace, out: Path) -> int:
    try:
        out.mkdir(parents=True, exist_ok=True)  # fail before the work, not after it
        study = run_study_full(
            args.scene,
            size=args.size,
            repeat=args.repeat,
            quick=args.quick,
            workers=args.workers,
            progress=None if args.quiet else lambda line: print(line, file=sys.stderr),
            grid=args.grid,
            scheduler=args.scheduler,
            tint_glass=args.tint_glass,
        )
        numeric = False
        for caught in study.warnings:
            if issubclass(caught.category, RuntimeWarning):
                # NumPy's words, once, as the renderer puts them (docs/robustness.md).
                if not numeric:
                    print(NUMERIC_WARNING, file=sys.stderr)
                numeric = True
                continue
            print(f"warning: {caught.message}", file=sys.stderr)
        with interrupts.held():  # the outputs whole; after them a signal is too late
            written = write_outputs(study, out)
            interrupts.ignore_from_now()
    except SceneError as e:
        print(str(e), file=sys.stderr)
        return EXIT_ERROR
    except MemoryError:
        print("raytracer.study: out of memory; try a smaller --size", file=sys.stderr)
        return EXIT_ERROR
    except (OSError, ValueError, ClusterError) as e:
        print(f"raytracer.study: {e}", file=sys.stderr)
        return EXIT_ERROR
    print(summarize(study), end="")
    print("\nWrote " + ", ".join(str(p) for p in written.values()))
    return EXIT_OK

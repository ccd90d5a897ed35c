"""``python -m raytracer SCENE OUT``: render a scene file to an image file.

Problems with the scene are reported as ``file:line:col: message`` on stderr
with a non-zero exit status and no traceback, and no output file is written
(an existing one is left as it was). Warnings go to stderr too, as
``file:line:col: warning: message``, and the render goes on.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from raytracer.errors import RenderWarning, SceneError, SceneWarning
from raytracer.settings import RenderSettings

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got '{text}'")
    return int(match[1]), int(match[2])


def _square(what: str):
    """An argparse type: a perfect square, ``what`` naming it in the message."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
        root = int(n**0.5 + 0.5) if n > 0 else 0
        if n < 1 or root * root != n:
            raise argparse.ArgumentTypeError(
                f"{what} must be a perfect square (1, 4, 9, 16, ...), got {n}"
            )
        return n

    return parse


_spp = _square("samples per pixel")


def _non_negative(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {n}")
    return n


def _positive(text: str) -> int:
    n = _non_negative(text)
    if n < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return n


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got '{text}'")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m raytracer``."""
    p = argparse.ArgumentParser(
        prog="raytracer",
        description="Render a course scene file (.scd) to an image with a Whitted ray tracer.",
        epilog="Output format by extension: .png, .jpg, .ppm (8-bit, linear, clipped) or "
        ".npy (float32, not clipped). Errors in the scene are reported as "
        "file:line:col: message.",
    )
    p.add_argument("scene", type=Path, help="the scene file (.scd)")
    p.add_argument("output", type=Path, help="the image to write (.png, .jpg, .ppm or .npy)")
    p.add_argument(
        "--size",
        type=_size,
        default=(512, 512),
        metavar="WxH",
        help="image size in pixels (default: 512x512)",
    )
    p.add_argument(
        "--spp",
        type=_spp,
        default=4,
        metavar="N",
        help="samples per pixel; must be a perfect square: a sqrt(N) x sqrt(N) "
        "regular grid in each pixel, averaged (default: 4)",
    )
    p.add_argument(
        "--depth",
        type=_non_negative,
        default=3,
        metavar="D",
        help="most mirror bounces per camera ray; 0 turns reflections off (default: 3)",
    )
    p.add_argument(
        "--time",
        type=_finite,
        default=0.0,
        metavar="T",
        help="value of the variable t in the scene's {expressions} (default: 0)",
    )
    p.add_argument(
        "--dtype",
        choices=("float64", "float32"),
        default="float64",
        help="floating-point precision of geometry and rays; float32 warns "
        "when the scene is too large for it (default: float64)",
    )
    p.add_argument(
        "--jitter",
        action="store_true",
        help="jitter samples randomly inside their grid cells (default: off)",
    )
    p.add_argument(
        "--seed",
        type=_non_negative,
        default=0,
        help="random seed for --jitter; the same seed gives the same image (default: 0)",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes rendering tiles; 1 renders in this process; the "
        "image is the same for any N (default: all cores, here "
        f"{os.cpu_count() or 1})",
    )
    p.add_argument(
        "--memory",
        type=_positive,
        default=None,
        metavar="MB",
        help="working memory of each rendering process in MiB; tiles hold at most 32k "
        "rays (the cache-friendly size) and fewer when this budget asks (default: 256)",
    )
    p.add_argument(
        "--smooth",
        action="store_true",
        help="shade meshes with averaged vertex normals instead of flat faces",
    )
    p.add_argument(
        "--light-samples",
        type=_square("light samples"),
        default=16,
        metavar="N",
        help="points each area light (type 3) is sampled by; a perfect square: a sqrt(N) x "
        "sqrt(N) grid on the light's square, jittered with --jitter (default: 16)",
    )
    p.add_argument(
        "--opaque",
        action="store_true",
        help="render transparent materials (mt > 0) opaque, with opaque shadows, as the "
        "course's own reference images did (default: transparent, refracting)",
    )
    p.add_argument(
        "--stats",
        type=Path,
        default=None,
        metavar="PATH",
        help="write ray counts, the passes that ran and their times as JSON",
    )
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar and no summary on stderr (warnings and errors are still shown)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    warnings.showwarning = _show_warning
    warnings.simplefilter("default", SceneWarning)
    warnings.simplefilter("default", RenderWarning)
    try:
        return _render(args)
    except SceneError as e:
        print(str(e), file=sys.stderr)
    except KeyboardInterrupt:
        print("raytracer: interrupted; no image written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (OSError, ValueError, MemoryError) as e:
        print(f"raytracer: {_describe(e)}", file=sys.stderr)
    return EXIT_ERROR


def _render(args: argparse.Namespace) -> int:
    from raytracer.image_io import check_output_path, prepare_writer, write_image
    from raytracer.render import render_full
    from raytracer.scene import load_scene
    from raytracer.world import flatten

    fmt = check_output_path(args.output)  # fail before the work, not after it
    started = time.perf_counter()
    scene = load_scene(args.scene, time=args.time)
    world = flatten(scene, smooth=args.smooth)
    if fmt == "JPEG" and args.workers > 1:
        # Worker processes render; meanwhile this one loads the JPEG writer
        # (imageio and its Pillow plugin: a slow import that would otherwise come after).
        threading.Thread(target=prepare_writer, args=(args.output,), daemon=True).start()
    settings = settings_of(args)
    result = render_full(world, settings)
    write_image(args.output, result.image)
    wall = time.perf_counter() - started
    if args.stats is not None:
        report = result.stats.to_json(
            result.plan.effects,
            wall=wall,
            plan=str(result.plan),
            settings={
                "size": list(settings.size),
                "spp": settings.spp,
                "depth": settings.depth,
                "dtype": settings.dtype.name,
                "workers": settings.workers,
            },
        )
        _write_text(args.stats, json.dumps(report, indent=2) + "\n")
    if not args.quiet:
        print(_summary(args, result, wall), file=sys.stderr)
    return EXIT_OK


def settings_of(args: argparse.Namespace) -> RenderSettings:
    """The :class:`~raytracer.settings.RenderSettings` the command line asks for."""
    return RenderSettings(
        size=args.size,
        spp=args.spp,
        depth=args.depth,
        dtype=np.dtype(args.dtype),
        jitter=args.jitter,
        seed=args.seed,
        workers=args.workers,
        memory=None if args.memory is None else args.memory * 2**20,
        progress=None if not args.quiet else False,
        transmission=not args.opaque,
        light_samples=args.light_samples,
    )


def _summary(args, result, wall: float) -> str:
    rays = result.stats.rays
    total = result.stats.total_rays
    w, h = args.size
    return (
        f"raytracer: {args.scene} -> {args.output}: {w}x{h}, {args.spp} spp, depth "
        f"{args.depth}, {args.dtype}, {args.workers} worker(s), {wall:.2f} s. "
        f"Traced {rays['camera']:,} camera, {rays['shadow']:,} shadow, "
        f"{rays['bounce']:,} mirror and {rays['refraction']:,} transmitted rays "
        f"({total / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s). "
        f"{str(result.plan).capitalize()}."
    )


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(text)
    os.replace(tmp, path)


_LOCATED = re.compile(r"^(?P<where>[^\n]*?:\d+:\d+): (?P<message>.*)$", re.DOTALL)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print warnings compiler-style: ``file:line:col: warning: message``."""
    text = str(message)
    match = _LOCATED.match(text)
    if match:
        text = f"{match['where']}: warning: {match['message']}"
    else:
        text = f"raytracer: warning: {text}"
    print(text, file=sys.stderr if file is None else file)


def _describe(error: Exception) -> str:
    if isinstance(error, MemoryError):
        return "out of memory; try a smaller --memory or --size"
    if isinstance(error, OSError) and error.filename is not None:
        return f"{error.filename}: {error.strerror or error}"
    return str(error)

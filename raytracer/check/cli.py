"""The command line of ``python -m raytracer.check SCENE IMAGE``.

Exit status: 0 the image passes, 1 it fails, 2 it cannot be checked (the image
is unreadable or not the ``--size`` asked for, the scene has an error, a usage
error); problems are one line on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import warnings
from pathlib import Path

from raytracer.cli.options import scene_options_of
from raytracer.core import limits
from raytracer.core.errors import SceneError

EXIT_PASS, EXIT_FAIL, EXIT_UNUSABLE = 0, 1, 2


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got '{text}'")
    return int(match[1]), int(match[2])


def build_parser() -> argparse.ArgumentParser:
    """The options of ``python -m raytracer.check``."""
    from raytracer.integrator.mistakes import NAMES

    p = argparse.ArgumentParser(
        prog="python -m raytracer.check",
        description="Compare a student's render of a scene with the contract render: a pass or "
        "fail verdict, the Phong term scales that best explain the image, and which common "
        "mistakes of the catalogue (shared/MISTAKES.md) do, best first.",
        epilog="Pass rule: every channel within 1/255 of the contract render, outside at most "
        "max(4 pixels, 0.1% of them), not counting pixels that a millionth of a pixel's move of "
        "the samples changes. Exit status 0 pass, 1 fail, 2 unusable input. "
        "The catalogued mistakes (render one with python -m raytracer SCENE OUT --mistake "
        "NAME): " + ", ".join(NAMES) + ". See docs/teaching.md.",
    )
    p.add_argument("scene", type=Path, help="the scene file (.scd)")
    p.add_argument("image", type=Path, help="the student's image (.png, .jpg, .ppm or .npy)")
    p.add_argument(
        "--size",
        type=_size,
        default=None,
        metavar="WxH",
        help="the size the image must have (default: whatever it has)",
    )
    p.add_argument("--spp", type=int, default=4, metavar="N", help="samples per pixel (default: 4)")
    p.add_argument("--depth", type=int, default=3, metavar="D", help="bounce limit (default: 3)")
    p.add_argument(
        "--light-samples",
        type=int,
        default=16,
        metavar="N",
        help="points per area light (default: 16)",
    )
    p.add_argument(
        "--time", type=float, default=0.0, metavar="T", help="the scene's t (default: 0)"
    )
    p.add_argument(
        "--dialect",
        choices=("auto", "stanford", "berkeley"),
        default="auto",
        help="how (type k) numbers lights, as for rendering (default: auto)",
    )
    p.add_argument(
        "--include-path",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="look for meshes and textures in DIR too (repeatable)",
    )
    p.add_argument("--opaque", action="store_true", help="the contract render with --opaque")
    p.add_argument("--smooth", action="store_true", help="the contract render with --smooth")
    p.add_argument(
        "--skip-unknown",
        action="store_true",
        help="skip unknown top-level commands with a warning, as for rendering",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=limits.usable_cores(),
        metavar="N",
        help="processes rendering the contract image and the mistakes; the images are the "
        f"same for any N (default: all cores, here {limits.usable_cores()})",
    )
    p.add_argument(
        "--json", type=Path, default=None, metavar="OUT", help="write the result as JSON"
    )
    p.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="OUT.png",
        help="write reference, student, signed difference and best mistake side by side",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing (the exit status tells)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the checker; returns the exit status."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():  # restores the warning hooks afterwards
        warnings.showwarning = _show_warning
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """Check one image as ``args`` say; returns the exit status."""
    from raytracer.check import UnusableImage, check
    from raytracer.check.report import write_report
    from raytracer.core.settings import RenderSettings
    from raytracer.scene import load_scene
    from raytracer.world.model import flatten

    try:
        settings = RenderSettings(
            spp=args.spp,
            depth=args.depth,
            light_samples=args.light_samples,
            transmission=not args.opaque,
            workers=args.workers,
        )
        options = scene_options_of(args)
        world = flatten(load_scene(args.scene, options), options)
        options = {} if args.size is None else {"size": args.size}
        result = check(world, args.image, settings, **options)
    except SceneError as error:
        print(str(error).splitlines()[0], file=sys.stderr)
        return EXIT_UNUSABLE
    except (UnusableImage, ValueError) as error:
        print(f"raytracer.check: {error}", file=sys.stderr)
        return EXIT_UNUSABLE
    except OSError as error:
        where = error.filename if error.filename is not None else args.scene
        print(f"raytracer.check: {where}: {error.strerror or error}", file=sys.stderr)
        return EXIT_UNUSABLE
    if args.json is not None:
        args.json.write_text(json.dumps(result.to_json(), indent=2) + "\n")
    if args.report is not None:
        write_report(result, args.report)
    if not args.quiet:
        print(f"{args.image}: {result.summary()}")
    return EXIT_PASS if result.passed else EXIT_FAIL


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A scene's warnings as one line each: ``file:line:col: warning: message``."""
    text = str(message)
    match = re.match(r"^([^\n]*?:\d+:\d+): (.*)$", text, flags=re.DOTALL)
    text = f"{match[1]}: warning: {match[2]}" if match else f"raytracer.check: warning: {text}"
    print(text, file=sys.stderr if file is None else file)

"""``python -m raytracer.explain SCENE --pixel X,Y``: one pixel's ray tree, as text or JSON.

It takes the renderer's options (:func:`raytracer.cli.main.add_render_options`:
``--size``, ``--spp``, ``--depth``, ``--light-samples``, ``--time``, ``--jitter``,
``--seed``, ``--dialect``, ``--include-path``, ``--smooth``, ``--opaque``,
``--dtype``...) so that the pixel explained is the one a render with the same
options writes. Problems (a pixel outside the image, an error in the scene) are
one located line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import warnings
from pathlib import Path

from raytracer.cli import main as cli
from raytracer.cli import messages
from raytracer.cli.options import scene_options_of
from raytracer.core import interrupts, limits
from raytracer.core.errors import RenderWarning, SceneError, SceneWarning

EXIT_OK, EXIT_ERROR, EXIT_INTERRUPTED = 0, 2, 130


def _pixel(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*,\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected X,Y such as 120,64, got '{text}'")
    return int(match[1]), int(match[2])


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m raytracer.explain``."""
    p = argparse.ArgumentParser(
        prog="python -m raytracer.explain",
        description="Explain one pixel of a render: for each of its samples the ray tree "
        "(what each ray hit, the ambient term, per light its visibility and its diffuse and "
        "specular terms with the numbers of the formula, the reflected and transmitted rays), "
        "then the pixel's colour and its 8-bit value.",
        epilog="Takes the options of python -m raytracer, so the pixel is the one a render "
        "with the same options writes (the .npy output holds its colour). See docs/explain.md.",
    )
    p.add_argument("scene", type=Path, help="the scene file (.scd)")
    p.add_argument(
        "--pixel",
        type=_pixel,
        required=True,
        metavar="X,Y",
        help="the pixel: column X and row Y from the top left, as in the image file",
    )
    p.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="OUT",
        help="also write the tree as JSON to OUT ('-': to stdout instead of the text)",
    )
    cli.add_render_options(p)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0, or 2 for unusable input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        cli.check_arguments(parser, args)
        if args.stats is not None:
            parser.error("argument --stats: a render's option; explain writes --json instead")
    except SystemExit as e:  # argparse's usage errors are 2 already; --help is 0
        return int(e.code or 0)
    warnings.showwarning = messages.show_warning
    warnings.simplefilter("default", SceneWarning)
    warnings.simplefilter("default", RenderWarning)
    time_limit = args.time_limit
    if time_limit is None and args.safe:
        time_limit = limits.SAFE_TIME_LIMIT
    try:
        with interrupts.handling(time_limit=time_limit):
            return _explain(args)
    except SceneError as e:
        print(str(e), file=sys.stderr)
    except interrupts.TimeLimitReached as e:
        print(f"raytracer.explain: time limit of {e.seconds:g} s reached", file=sys.stderr)
    except KeyboardInterrupt as e:
        print(interrupts.INTERRUPTED_MESSAGE, file=sys.stderr)
        return getattr(e, "status", EXIT_INTERRUPTED)
    except (OSError, ValueError, MemoryError) as e:
        where = getattr(e, "filename", None)
        text = f"{where}: {e.strerror or e}" if isinstance(e, OSError) and where else str(e)
        print(f"raytracer.explain: {text}", file=sys.stderr)
    return EXIT_ERROR


def _explain(args: argparse.Namespace) -> int:
    from raytracer.explain.run import explain
    from raytracer.explain.text import format_tree
    from raytracer.io.outputs import Outputs, check_outputs
    from raytracer.scene import load_scene
    from raytracer.world.model import flatten

    settings = cli.settings_of(args).replace(workers=1, progress=False)
    x, y = args.pixel
    if not (x < settings.width and y < settings.height):
        # Before the scene is read: a mistyped pixel is reported at once.
        raise ValueError(
            f"--pixel {x},{y} is outside the {settings.width}x{settings.height} image "
            f"(x from 0 to {settings.width - 1}, y from 0 to {settings.height - 1})"
        )
    to_file = args.json is not None and str(args.json) != "-"
    outputs = [("the --json file", args.json)] if to_file else []
    inputs = [("the scene file", args.scene)]
    check_outputs(outputs, inputs)  # before the work: the file can be written, and is no input
    options = scene_options_of(args)
    scene = load_scene(args.scene, options)
    if scene.dialect_note and not args.quiet:
        print(messages.note(scene.dialect_note), file=sys.stderr)
    if scene.inputs:
        check_outputs(outputs, inputs + [("a file the scene reads", p) for p in scene.inputs])
    world = flatten(scene, options)
    tree = explain(world, args.pixel, settings)
    if args.json is not None:
        text = json.dumps(tree.to_json(), indent=1) + "\n"
        if not to_file:
            sys.stdout.write(text)
            return EXIT_OK
        with Outputs() as staged:  # written whole or not at all
            with staged.open(args.json) as f:
                f.write(text.encode())
            staged.commit(then=interrupts.ignore_from_now)
    sys.stdout.write(format_tree(tree, str(args.scene)))
    return EXIT_OK

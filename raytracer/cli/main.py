"""``python -m raytracer SCENE OUT``: render a scene file to an image file.

Problems with the scene are reported as ``file:line:col: message`` on stderr
with a non-zero exit status and no traceback, and no output file is written
(an existing one is left as it was). Warnings go to stderr too, as
``file:line:col: warning: message``, and the render goes on.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from raytracer.cli import messages, options
from raytracer.cli.messages import note, show_warning
from raytracer.core import interrupts, limits
from raytracer.core.errors import RenderWarning, SceneError, SceneWarning, shorten_words
from raytracer.core.settings import RenderSettings

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m raytracer``."""
    from raytracer.io.images import describe_formats, formats

    p = options.Parser(
        prog="raytracer",
        description="Render a course scene file (.scd) to an image with a Whitted ray tracer.",
        epilog=f"Output format by extension: {describe_formats()}. Errors in the scene are"
        " reported as file:line:col: message. To see why an image differs from the"
        " contract's, and where a pixel's colour comes from: python -m raytracer.check"
        " SCENE IMAGE, python -m raytracer.explain SCENE --pixel X,Y.",
    )
    suffixes = ", ".join(f.suffixes[0] for f in formats())
    p.add_argument("scene", type=Path, help="the scene file (.scd)")
    p.add_argument("output", type=Path, help=f"the image to write ({suffixes})")
    add_render_options(p)
    from raytracer.cli.frames import add_arguments  # --frames, --fps, --scheduler

    add_arguments(p)
    return p


def add_render_options(p: argparse.ArgumentParser) -> None:
    """The options of a render, after the positional arguments.

    Shared with ``python -m raytracer.explain``, so that the pixel it explains is
    the one a render with the same options writes.
    """
    p.add_argument(
        "--size",
        type=options.size,
        default=(512, 512),
        metavar="WxH",
        help="image size in pixels (default: 512x512)",
    )
    p.add_argument(
        "--spp",
        type=options.square(limits.MAX_SPP, "samples per pixel"),
        default=4,
        metavar="N",
        help="samples per pixel; must be a perfect square: a sqrt(N) x sqrt(N) "
        "regular grid in each pixel, averaged (default: 4)",
    )
    p.add_argument(
        "--depth",
        type=options.whole(0, limits.MAX_DEPTH, "bounces"),
        default=3,
        metavar="D",
        help="most mirror bounces per camera ray; 0 turns reflections off (default: 3)",
    )
    p.add_argument(
        "--time",
        type=options.real(-limits.MAX_MAGNITUDE, limits.MAX_MAGNITUDE, "", symmetric=True),
        default=0.0,
        metavar="T",
        help="value of the variable t in the scene's {expressions} (default: 0)",
    )
    p.add_argument(
        "--dialect",
        choices=("auto", "stanford", "berkeley"),
        default="auto",
        help="how (type k) numbers lights: stanford 0 ambient, 1 directional, 2 point, "
        "3 area; berkeley 0 directional, 1 point, 2 spot, 3 ambient; auto: berkeley where "
        "the materials use the ka kd ks ... keywords, with a note saying so (default: auto)",
    )
    p.add_argument(
        "--skip-unknown",
        action="store_true",
        help="skip unknown top-level commands (another renderer's extensions) with a "
        "warning each, and render the rest (default: an unknown command is an error)",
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
        type=options.whole(0, limits.MAX_SEED, ""),
        default=0,
        help="random seed for --jitter; the same seed gives the same image (default: 0)",
    )
    p.add_argument(
        "--workers",
        type=options.whole(1, None, "worker processes"),
        default=limits.usable_cores(),
        metavar="N",
        help="worker processes rendering tiles; 1 renders in this process; more than "
        "the cores is cut to the cores, with a warning; the image is the same for any N "
        f"(default: all cores, here {limits.usable_cores()})",
    )
    p.add_argument(
        "--memory",
        type=options.whole(1, limits.MAX_MEMORY_MB, "MiB"),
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
        type=options.square(limits.MAX_LIGHT_SAMPLES, "light samples"),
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
        "--tint-glass",
        action="store_true",
        help="tinted glass: light through a transparent material (mt > 0) takes on its "
        "colour, per channel: the transmitted term is mt * C * colour(transmitted ray) and a "
        "shadow ray passes mt * C at every crossing (default: untinted, mt alone)",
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
    p.add_argument(
        "--include-path",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="look for the meshes and textures the scene names in DIR too, after the "
        "scene's own folder; repeatable, searched in order (like a compiler's -I)",
    )
    p.add_argument(
        "--max-primitives",
        type=options.whole(1, limits.MAX_PRIMITIVES_OPTION, "objects"),
        default=limits.DEFAULT_MAX_PRIMITIVES,
        metavar="N",
        help="refuse scenes that expand to more than N objects after instancing "
        "(primitives, each triangle of a mesh counting, lights and cameras), before "
        f"building anything (default: {limits.DEFAULT_MAX_PRIMITIVES:,})",
    )
    p.add_argument(
        "--time-limit",
        type=options.real(0, limits.MAX_TIME_LIMIT, "seconds", above=True),
        default=None,
        metavar="SECONDS",
        help="stop after this many seconds of wall time, writing nothing "
        f"(default: none; {limits.SAFE_TIME_LIMIT:g} with --safe)",
    )
    p.add_argument(
        "--safe",
        action="store_true",
        help="for scene files from others (a course server): read only regular files "
        "inside the scene's folder and the --include-path folders (no absolute paths, "
        "no '..', no links out of them), and cap pixels, samples, depth and time; "
        "see docs/security.md",
    )
    from raytracer.integrator.mistakes import NAMES

    p.add_argument(
        "--mistake",
        choices=NAMES,
        default=None,
        metavar="NAME",
        help="render a common bug of the assignment instead of the contract, to see what it "
        "looks like (shared/MISTAKES.md; python -m raytracer.check recognises them): "
        + ", ".join(NAMES),
    )


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    An interrupt (Ctrl-C, SIGTERM) prints one line and returns 130 or 143, with
    no image written and nothing left behind; so does ``--time-limit``, with 1.
    """
    parser = build_parser()
    args = parser.parse_args(options.arguments(argv))
    check_arguments(parser, args)
    warnings.showwarning = show_warning
    warnings.simplefilter("default", SceneWarning)
    warnings.simplefilter("default", RenderWarning)
    messages.reset()
    _clamp_workers(args)
    time_limit = args.time_limit
    if time_limit is None and args.safe:
        time_limit = limits.SAFE_TIME_LIMIT
    try:
        with interrupts.handling(time_limit=time_limit):
            return _render(args)
    except SceneError as e:
        print(shorten_words(str(e)), file=sys.stderr)
    except interrupts.TimeLimitReached as e:
        message = f"raytracer: time limit of {e.seconds:g} s reached; no image written"
        print(message, file=sys.stderr)
    except KeyboardInterrupt as e:
        print(interrupts.INTERRUPTED_MESSAGE, file=sys.stderr)
        return getattr(e, "status", EXIT_INTERRUPTED)
    except (OSError, ValueError, MemoryError) as e:
        print(shorten_words(f"raytracer: {_describe(e, args)}"), file=sys.stderr)
    return EXIT_ERROR


def check_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Usage errors the argument types cannot see alone: folders, and --safe's caps."""
    for folder in args.include_path:
        if not folder.is_dir():
            parser.error(f"argument --include-path: '{folder}' is not a folder")
    if not args.safe:
        return
    width, height = args.size
    caps = (
        ("--size", width * height, limits.SAFE_MAX_PIXELS, "pixels"),
        ("--spp", args.spp, limits.SAFE_MAX_SPP, "samples per pixel"),
        ("--light-samples", args.light_samples, limits.SAFE_MAX_SPP, "light samples"),
        ("--depth", args.depth, limits.SAFE_MAX_DEPTH, "bounces"),
        ("--frames", args.frames.count if args.frames else 1, limits.SAFE_MAX_FRAMES, "frames"),
    )
    for flag, value, cap, what in caps:
        if value > cap:
            parser.error(f"argument {flag}: --safe allows at most {cap:,} {what}, got {value:,}")
    # The work of the whole run: no more camera samples than the largest image allows.
    frames = args.frames.count if args.frames else 1
    samples, most = frames * width * height * args.spp, limits.SAFE_MAX_PIXELS * limits.SAFE_MAX_SPP
    if samples > most:
        parser.error(
            f"argument --frames: --safe allows at most {most:,} camera samples in all (frames x"
            f" pixels x --spp), got {samples:,}; fewer --frames, a smaller --size or --spp"
        )


def _clamp_workers(args: argparse.Namespace) -> None:
    """More worker processes than cores only compete for them: use the cores, and say so."""
    cores = limits.usable_cores()
    if args.workers > cores:
        warnings.warn(
            f"--workers {args.workers} is more than the {cores} core(s) this process may use;"
            f" using {cores}",
            RenderWarning,
            stacklevel=2,
        )
        args.workers = cores


def _render(args: argparse.Namespace) -> int:
    from raytracer.io.animations import check_single_image
    from raytracer.io.images import prepare_writer, write_image
    from raytracer.io.outputs import Outputs, check_outputs
    from raytracer.jobs.render import render_full
    from raytracer.scene import load_scene
    from raytracer.world.model import flatten

    if args.frames is not None or args.scheduler is not None:
        from raytracer.cli import frames as cli_frames  # animations, and renders on Dask

        return cli_frames.run(args, scene_reader(args), settings_of(args))
    # Fail before the work, not after it: every output can be written, and none is
    # another or an input (the scene file now; its meshes and textures once read).
    fmt = check_single_image(args.output, args.size)
    outputs = [("the image", args.output)]
    if args.stats is not None:
        outputs.append(("the --stats file", args.stats))
    inputs = [("the scene file", args.scene)]
    check_outputs(outputs, inputs)
    started = time.perf_counter()
    reading = options.scene_options_of(args)
    scene = load_scene(args.scene, reading)
    if scene.dialect_note:
        print(note(scene.dialect_note), file=sys.stderr)
    if scene.inputs:
        check_outputs(outputs, inputs + [("a file the scene reads", p) for p in scene.inputs])
    world = flatten(scene, reading)
    if fmt == "JPEG" and args.workers > 1:
        # Worker processes render; meanwhile this one loads the JPEG writer
        # (imageio and its Pillow plugin: a slow import that would otherwise come after).
        threading.Thread(target=prepare_writer, args=(args.output,), daemon=True).start()
    settings = settings_of(args)
    result = render_full(world, settings)
    with Outputs() as staged:
        # Both files are complete before either replaces anything; after the
        # commit an interrupt no longer matters: the work is done.
        write_image(args.output, result.image, outputs=staged)
        wall = time.perf_counter() - started
        if args.stats is not None:
            with staged.open(args.stats) as f:
                f.write(_stats_json(args, result, settings, wall).encode())
        staged.commit(then=interrupts.ignore_from_now)
    if not args.quiet:
        print(_summary(args, result, wall), file=sys.stderr)
    return EXIT_OK


def _stats_json(args: argparse.Namespace, result, settings: RenderSettings, wall: float) -> str:
    """The ``--stats`` report: ray counts, the passes that ran, their times."""
    from raytracer.lights import registry  # only with --stats: start-up stays light

    report = result.stats.to_json(
        result.plan.effects,
        wall=wall,
        light_kinds=registry.names(),
        plan=str(result.plan),
        settings=settings.to_json(),
    )
    return json.dumps(report, indent=2) + "\n"


def scene_reader(args: argparse.Namespace):
    """``read(path, time) -> Scene``: the scene file read with the command line's options.

    Used for every frame of ``--frames``, with
    :func:`raytracer.cli.options.scene_options_of` as one
    image is read.
    """
    from raytracer.scene import load_scene

    reading = options.scene_options_of(args)

    def read(path: Path, time: float):
        return load_scene(path, reading.replace(time=time))

    return read


def settings_of(args: argparse.Namespace) -> RenderSettings:
    """The :class:`~raytracer.core.settings.RenderSettings` the command line asks for."""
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
        tint_glass=args.tint_glass,
        light_samples=args.light_samples,
        mistake=args.mistake,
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


def _describe(error: Exception, args: argparse.Namespace | None = None) -> str:
    if isinstance(error, MemoryError):
        return f"out of memory; try {options.memory_advice(args)}"
    if isinstance(error, OSError) and error.filename is not None:
        return f"{error.filename}: {error.strerror or error}"
    return str(error)

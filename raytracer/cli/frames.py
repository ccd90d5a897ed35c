"""``python -m raytracer SCENE OUT --frames A:B:N [--fps F] [--scheduler S]``.

The command line's animations, and its renders on a Dask cluster: the options
(:func:`add_arguments`, which :func:`raytracer.cli.main.build_parser` calls) and the
render (:func:`run`, which :func:`raytracer.cli.main.main` hands them to). The frames
come from :func:`raytracer.jobs.frames.iter_frames` and go to
:class:`raytracer.io.animations.FrameWriter`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from raytracer.cli import messages
from raytracer.cli.options import scene_options_of
from raytracer.core.settings import RenderSettings
from raytracer.core.stats import Stats
from raytracer.io.animations import DEFAULT_FPS, FrameWriter, check_output, check_single_image
from raytracer.jobs.frames import FrameRange, Loader, frame_times, iter_frames


def _frame_range(text: str) -> FrameRange:
    from raytracer.core import limits

    shown = text if len(text) <= 60 else text[:60] + "..."
    try:
        frames = FrameRange.parse(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).replace(text, shown)) from None
    if frames.count > limits.MAX_FRAMES:
        raise argparse.ArgumentTypeError(
            f"expected at most {limits.MAX_FRAMES:,} frames, got {frames.count:,}"
            " (docs/security.md)"
        )
    if max(abs(frames.start), abs(frames.stop)) > limits.MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(
            f"frame times must have magnitudes up to {limits.MAX_MAGNITUDE:g}, got '{shown}'"
        )
    return frames


def _fps(text: str) -> float:
    from raytracer.cli import options
    from raytracer.core import limits

    return options.real(limits.MIN_FPS, limits.MAX_FPS, "frames per second")(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--frames``, ``--fps`` and ``--scheduler`` to the renderer's command line."""
    parser.add_argument(
        "--frames",
        type=_frame_range,
        default=None,
        metavar="A:B:N",
        help="render N frames at times evenly spaced from A to B (both included) instead of "
        "one image at --time; OUT is then one file per frame, named with a field "
        "({frame}, {frame:03d} or %%04d, counting from 0), or one animation (.gif; .mp4 "
        "with the 'video' extra)",
    )
    parser.add_argument(
        "--fps",
        type=_fps,
        default=DEFAULT_FPS,
        metavar="F",
        help=f"frames per second of a .gif or .mp4 (default: {DEFAULT_FPS:g})",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="render on a Dask cluster: the scheduler's address (tcp://host:8786), or "
        "'local' for a LocalCluster of --workers processes; the image is the same "
        "(needs the 'cluster' extra; see docs/cluster.md)",
    )


def run(args: argparse.Namespace, load: Loader, settings: RenderSettings) -> int:
    """``python -m raytracer`` with ``--frames`` or ``--scheduler``; returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    load : callable
        ``load(path, time) -> Scene`` with the command line's reading options.
    settings : RenderSettings
        The render settings it asks for.
    """
    import json

    from raytracer.core import interrupts
    from raytracer.io.outputs import check_outputs
    from raytracer.jobs.cluster import ClusterError
    from raytracer.world.model import flatten

    frames = args.frames if args.frames is not None else [args.time]
    times = frame_times(frames)
    if args.frames is None:  # one image: named as a render here names it
        check_single_image(args.output, settings.size)
    try:
        output = check_output(args.output, len(times), fps=args.fps, size=settings.size)
    except ModuleNotFoundError as error:
        print(f"raytracer: {error}", file=sys.stderr)
        return 1
    names = output.names(len(times))
    # Every output (each frame, the --stats file) against the others and the inputs,
    # before anything renders; the scene's own files are added once it is read.
    if output.kind == "frames":
        outputs = [(f"frame {i}", name) for i, name in enumerate(names)]
    else:
        outputs = [("the animation" if output.kind in ("gif", "mp4") else "the image", names[0])]
    if args.stats is not None:
        outputs.append(("the --stats file", args.stats))
    check_outputs(outputs, [("the scene file", args.scene)])

    first = []

    def read(path: Path, time: float):
        scene = load(path, time)
        if not first:  # what the scene says about itself, once, as for one image
            first.append(scene)
            note = getattr(scene, "dialect_note", "")
            if note:
                print(messages.note(note), file=sys.stderr)
            found = [("a file the scene reads", p) for p in getattr(scene, "inputs", ())]
            if found:
                check_outputs(outputs, [("the scene file", args.scene), *found])
        return flatten(scene, scene_options_of(args))

    started = time.perf_counter()
    stats, plans, rendered = Stats(), [], []
    source = iter_frames(args.scene, times, settings, scheduler=args.scheduler, load=read)
    try:
        with FrameWriter(output) as writer:
            for frame in source:
                writer.add(frame.index, frame.image)
                stats.merge(frame.stats)
                plans.append(frame.plan)
                rendered.append(frame.seconds)
            wall = time.perf_counter() - started
            also = {}
            if args.stats is not None:
                effects = sorted({e for plan in plans for e in plan.effects})
                from raytracer.lights import registry

                report = stats.to_json(
                    effects,
                    wall=wall,
                    light_kinds=registry.names(),
                    frames=writer.count,
                    times=[float(t) for t in times],
                    frame_seconds=[round(s, 6) for s in rendered],
                    scheduler=args.scheduler,
                    settings=settings.to_json(),
                )
                also[Path(args.stats)] = (json.dumps(report, indent=2) + "\n").encode()
            # After the renames an interrupt no longer matters: the work is done.
            writer.commit(also=also, then=interrupts.ignore_from_now)
    except ClusterError as error:
        print(f"raytracer: {error}", file=sys.stderr)
        return 1
    finally:
        source.close()  # now: an interrupted render on a cluster cancels its tasks here
    if not args.quiet:
        w, h = settings.size
        where = f"{settings.workers} worker(s)"
        if args.scheduler is not None:
            where = f"Dask scheduler {args.scheduler}" + (
                f" ({settings.workers} worker(s))" if args.scheduler == "local" else ""
            )
        span = f"t = {times[0]:g}" if len(times) == 1 else f"t = {times[0]:g} to {times[-1]:g}"
        print(
            f"raytracer: {args.scene} -> {args.output}: {writer.count} frame(s), {span}, "
            f"{w}x{h}, {settings.spp} spp, depth {settings.depth}, {settings.dtype.name}, "
            f"{where}, {wall:.2f} s ({wall / max(writer.count, 1):.3f} s a frame). Traced "
            f"{stats.total_rays:,} rays.",
            file=sys.stderr,
        )
    return 0

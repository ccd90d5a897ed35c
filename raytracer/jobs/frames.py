"""Animations: the frame times of ``--frames A:B:N``, and the frames rendered in order.

A scene file animates through its ``{expr}`` values in ``t`` (docs/contract.md
section 1). Frame ``i`` of ``N`` is the scene read at

    t_i = A + i (B - A) / (N - 1),    i = 0 .. N-1    (``numpy.linspace``: t_{N-1} = B)

and rendered exactly as ``--time t_i`` renders it, so every frame is bit-identical
to the single image of its time, here, in a process pool or on a Dask cluster
(:mod:`raytracer.jobs.cluster`).

A frame whose scene does not read (an expression that divides by zero at its
``t``) is a :class:`FrameError`: the ``file:line:col`` of the expression, the
frame and its time. Every expression of the file is evaluated at every frame's
time before the first frame renders, so such a frame fails in a moment, not
after hours of rendering.

The names of numbered frames are :mod:`raytracer.io.framenames`; writing
the frames (numbered images, a GIF, an MP4) is :mod:`raytracer.io.animations`'s
work, and the ``--frames`` command line :mod:`raytracer.cli.frames`'.

From Python, :func:`render_frames` yields the images and :func:`iter_frames` the
frames with their times and ray counts::

    from raytracer import render_frames

    for image in render_frames("scenes/orbit.scd", "0:1:4", size=(64, 64)):
        print(image.shape)
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import SceneError
from raytracer.core.settings import RenderSettings
from raytracer.jobs.render import Frame

if TYPE_CHECKING:
    from raytracer.scene.model import Scene
    from raytracer.world.model import World


class FrameError(SceneError):
    """A frame whose scene cannot be read or flattened at its time.

    The location is the scene's (e.g. the expression that divides by zero); the
    message adds the frame and its time, so that ``--time`` reproduces it.

    Attributes
    ----------
    frame : int
        The frame's number (from 0).
    time : float
        Its value of ``t``.
    """

    def __init__(self, error: SceneError, frame: int, time: float, count: int) -> None:
        super().__init__(
            f"{error.message} (frame {frame} of {count}, at t = {time!r})", error.where
        )
        self.frame, self.time = frame, time


# --------------------------------------------------------------------------------------
# Frame times


@dataclass(frozen=True)
class FrameRange:
    """``N`` frames at evenly spaced times from ``start`` to ``stop``, both included.

    Examples
    --------
    >>> FrameRange.parse("0:1:5").times().tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> FrameRange.parse("2:2:1").times().tolist()
    [2.0]
    """

    start: float
    stop: float
    count: int

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise ValueError(f"frame times must be finite, got {self.start} and {self.stop}")
        if self.count < 1:
            raise ValueError(f"the number of frames must be at least 1, got {self.count}")

    @classmethod
    def parse(cls, text: str) -> FrameRange:
        """Read ``A:B:N`` (start time, end time, number of frames)."""
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"expected A:B:N (start time, end time, frames), got '{text}'")
        try:
            start, stop = float(parts[0]), float(parts[1])
        except ValueError:
            raise ValueError(f"expected numbers for the times in A:B:N, got '{text}'") from None
        try:
            count = int(parts[2])
        except ValueError:
            raise ValueError(
                f"expected a whole number of frames in A:B:N, got '{parts[2]}'"
            ) from None
        return cls(start, stop, count)

    def times(self) -> NDArray:
        """``(count,) float64``: the frames' times (``numpy.linspace``)."""
        return np.linspace(self.start, self.stop, self.count)

    def __str__(self) -> str:
        return f"{self.start:g}:{self.stop:g}:{self.count}"


def frame_times(frames: FrameRange | str | Iterable[float]) -> NDArray:
    """The times of ``frames``: an ``A:B:N`` range (or its text) or the times themselves.

    Returns
    -------
    (N,) float64

    Examples
    --------
    >>> frame_times("0:3:4").tolist(), frame_times([0.5, 2]).tolist()
    ([0.0, 1.0, 2.0, 3.0], [0.5, 2.0])
    """
    if isinstance(frames, str):
        frames = FrameRange.parse(frames)
    if isinstance(frames, FrameRange):
        return frames.times()
    times = np.asarray(list(frames), dtype=np.float64).reshape(-1)
    if times.size == 0:
        raise ValueError("no frames to render")
    if not np.all(np.isfinite(times)):
        raise ValueError("frame times must be finite")
    return times


# --------------------------------------------------------------------------------------
# Rendering frames


# How a scene file is read at a time: load_scene's signature, so that the command line
# can pass its reading options along.
Loader = Callable[[Path, float], "Scene"]


def iter_frames(
    scene: str | Path | Callable[[float], Scene | World],
    frames: FrameRange | str | Iterable[float],
    settings: RenderSettings | None = None,
    *,
    scheduler: Any = None,
    smooth: bool = False,
    load: Loader | None = None,
    timeout: float | None = None,
    **options: Any,
) -> Iterator[Frame]:
    """Render the frames of an animation, in order.

    Parameters
    ----------
    scene : str, Path or callable
        The scene file, read afresh at every frame's time; or a function of the
        time returning a :class:`~raytracer.scene.model.Scene` or a World.
    frames : FrameRange, str or iterable of float
        ``"A:B:N"`` or the times themselves.
    settings : RenderSettings or None
        As for :func:`raytracer.render`; ``progress`` shows a bar over frames.
    scheduler : None, "local", str or distributed.Client
        None: render here, in the settings' ``workers`` processes. ``"local"``: on a
        Dask ``LocalCluster`` of ``workers`` processes; an address
        (``tcp://host:8786``): on that Dask cluster; a ``Client``: on its cluster.
        The images are the same in every case.
    smooth : bool
        Smooth-shade meshes (``--smooth``).
    load : callable or None
        ``load(path, time) -> Scene``, how to read the file (default
        :func:`raytracer.load_scene`).
    timeout : float or None
        Seconds to wait for a Dask scheduler (default
        :data:`raytracer.jobs.cluster.CONNECT_TIMEOUT`).
    **options
        Fields of :class:`~raytracer.core.settings.RenderSettings` to change.

    Yields
    ------
    Frame

    Raises
    ------
    FrameError
        For a frame whose scene cannot be read at its time; before any frame is
        rendered when it is one of the file's expressions that fails.
    raytracer.jobs.cluster.ClusterError
        No ``dask.distributed`` (the ``cluster`` extra), or a scheduler that cannot
        be reached within the timeout.
    """
    settings = RenderSettings.of(settings, **options)
    times = frame_times(frames)
    world_at = _world_loader(scene, smooth=smooth, load=load, count=len(times))
    if isinstance(scene, str | Path):
        check_expressions(Path(scene), times, load=load)
    quiet = settings.replace(progress=False)
    if scheduler is None:
        source = _local_frames(world_at, times, quiet)
    else:
        from raytracer.jobs import cluster

        source = cluster.cluster_frames(
            world_at, times, quiet, scheduler=scheduler, timeout=timeout
        )
    bar = _progress_bar(len(times), settings.progress)
    try:
        for frame in source:
            yield frame
            bar.update()
    finally:
        # Now, not when the garbage collector gets to it: an interrupted render on a
        # cluster cancels its tasks here.
        source.close()
        bar.close()


def render_frames(
    scene: str | Path | Callable[[float], Scene | World],
    frames: FrameRange | str | Iterable[float],
    settings: RenderSettings | None = None,
    **options: Any,
) -> Iterator[NDArray]:
    """Render an animation's frames; yields each ``(H, W, 3) float64`` image in order.

    Takes the arguments of :func:`iter_frames`, which yields the frames with their
    times and ray counts.

    Examples
    --------
    A red ball that moves right as ``t`` grows, given as a function of the time:

    >>> from raytracer.scene import parse_scene
    >>> text = '''(Material m (color 1 0 0) (ma 1)) (Sphere s (material m))
    ...   (Light a (type 0) (color 1 1 1)) (Camera c)
    ...   (G g (I c1 c) (I a1 a) (I s1 s (T {4 * t} 0 5))) (Render g)'''
    >>> images = list(render_frames(lambda t: parse_scene(text, time=t), "0:1:3", size=(8, 8)))
    >>> len(images), images[0].shape, images[0][4, 4].tolist(), images[2][4, 4].tolist()
    (3, (8, 8, 3), [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    """
    for frame in iter_frames(scene, frames, settings, **options):
        yield frame.image


def _local_frames(world_at, times: Sequence[float], settings: RenderSettings) -> Iterator[Frame]:
    """The frames rendered here, one after another, each through :func:`render_full`."""
    from raytracer.jobs.render import render_full

    for index, t in enumerate(times):
        started = time.perf_counter()
        result = render_full(world_at(index, float(t)), settings)
        seconds = time.perf_counter() - started
        yield Frame(index, float(t), result.image, result.stats, result.plan, seconds)


def _world_loader(scene, *, smooth: bool, load: Loader | None, count: int):
    """``world_at(index, time)``: the frame's world, scene errors as :class:`FrameError`."""
    from raytracer.world.model import World, flatten

    if isinstance(scene, str | Path):
        path = Path(scene)
        if load is None:
            from raytracer.scene import load_scene as load

        def read(t: float):
            return load(path, time=t)
    elif callable(scene):
        read = scene
    else:
        raise TypeError(
            "an animation needs its scene file (or a function of the time), since every "
            f"frame reads it at its own t; got {type(scene).__name__}"
        )

    def world_at(index: int, t: float) -> World:
        try:
            model = read(t)
            return model if isinstance(model, World) else flatten(model, smooth=smooth)
        except FrameError:
            raise
        except SceneError as error:
            raise FrameError(error, index, t, count) from None

    return world_at


def check_expressions(path: Path, times: Sequence[float], *, load: Loader | None = None) -> None:
    """Fail now, not after hours, if an expression of the file fails at a frame's time.

    Every ``{expr}`` of the file is evaluated at every time (microseconds each).
    Where one fails, the scene is read in full at that time to confirm (an
    expression in a part of the file the reader skips does not count).

    Raises
    ------
    FrameError
        The first frame whose scene does not read.
    SceneError
        The file is not a regular file of at most ``MAX_SCENE_BYTES`` (as
        :func:`raytracer.scene.load_scene` refuses it).
    """
    from raytracer.core.limits import MAX_SCENE_BYTES
    from raytracer.io.files import read_regular
    from raytracer.scene.expressions import evaluate
    from raytracer.scene.lexer import TokenKind, decode, iter_tokens

    # Read as every mode reads a scene file: a named pipe or a device is refused
    # here, before any frame or cluster starts, not read until memory runs out.
    data = read_regular(path, limit=MAX_SCENE_BYTES, what="scene file")
    try:
        text = decode(data)
        expressions = [tok for tok in iter_tokens(text, str(path)) if tok.kind is TokenKind.EXPR]
    except SceneError:
        return  # reading the first frame reports it, with its location
    if not expressions:
        return
    world_at = _world_loader(path, smooth=False, load=load, count=len(times))
    for index, t in enumerate(times):
        for tok in expressions:
            try:
                evaluate(tok.text, tok.inner_start, time=float(t))
            except SceneError:
                world_at(index, float(t))  # raises the FrameError if the reader agrees
                break


def _progress_bar(total: int, progress: bool | None):
    """A tqdm bar over frames on stderr (after a second), or one that shows nothing."""
    from raytracer.jobs.render import NoBar

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="frame", desc="frames", delay=1.0, file=sys.stderr, leave=False)

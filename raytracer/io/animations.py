"""Writing animations: numbered images, a GIF or an MP4, all of them or nothing.

Outputs, by the name given (checked by :func:`check_output` before any rendering):

* a name with a frame field writes one image per frame: ``{frame}`` (the frame
  number padded to four digits, as ``%04d``), ``{frame:03d}`` (any Python format
  of an int) or printf's ``%04d``; frames count from 0 (the names:
  :func:`raytracer.io.framenames.frame_name`); the extension picks the image format as
  for one image (``.png``, ``.jpg``, ``.ppm``, ``.npy``);
* ``.gif``: one looping GIF (Pillow through imageio; GIF keeps 256 colours per
  frame and delays in hundredths of a second, so 24 fps plays at 25);
* ``.mp4``: one H.264 video (yuv420p, which needs an even width and height),
  through imageio-ffmpeg, the optional ``video`` extra.

Nothing is left behind by a render that fails or is interrupted: every file is
written to a hidden temporary file beside its target as the frames come, and all
of them are renamed into place together after the last frame
(:class:`FrameWriter`, built on :class:`raytracer.io.outputs.Outputs`); until then
existing files stay as they were.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import struct
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from raytracer.io.framenames import FIELD, frame_name, has_frame_field
from raytracer.io.images import check_output_path, check_sides, to_8bit, write_image
from raytracer.io.outputs import staging_prefix


class NumberedImage(Protocol):
    """What :func:`write_frames` needs of a frame (:class:`raytracer.jobs.render.Frame`)."""

    index: int
    image: NDArray


DEFAULT_FPS = 24.0
# imageio-ffmpeg's scale, 0 to 10 (10 best); 7 is libx264 at CRF 15, visually lossless.
MP4_QUALITY = 7
ANIMATIONS = (".gif", ".mp4")


# --------------------------------------------------------------------------------------
# Checking the outputs, before any rendering


@dataclass(frozen=True)
class Output:
    """Where the frames go and how: checked before any rendering.

    Attributes
    ----------
    path : Path
        As given.
    kind : {"frames", "gif", "mp4", "image"}
        Numbered images, one animation, or one image (a single frame).
    fps : float
        Frames per second of an animation.
    """

    path: Path
    kind: str
    fps: float = DEFAULT_FPS

    def names(self, count: int) -> list[Path]:
        """The files a render of ``count`` frames writes."""
        if self.kind != "frames":
            return [self.path]
        return [self.path.with_name(frame_name(self.path.name, i)) for i in range(count)]


def check_output(
    path: str | Path, count: int, *, fps: float = DEFAULT_FPS, size: tuple[int, int] | None = None
) -> Output:
    """Check where ``count`` frames will go, before rendering them.

    Parameters
    ----------
    path : str or Path
        A name with a frame field, a ``.gif`` or ``.mp4``, or (one frame) an image.
    count : int
        The number of frames.
    fps : float
        Frames per second of a GIF or MP4.
    size : (int, int) or None
        ``(width, height)``: an MP4 needs both even.

    Returns
    -------
    Output

    Raises
    ------
    ValueError
        A name that cannot hold the frames, a missing folder, a bad frame field, an
        odd MP4 size, a frame rate that is not positive.
    ModuleNotFoundError
        ``.mp4`` without imageio-ffmpeg (the ``video`` extra).
    """
    path = Path(path)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"--fps must be a positive number, got {fps}")
    suffix = path.suffix.lower()
    if FIELD.search(str(path.parent)):
        raise ValueError(f"the frame field must be in the file name, not the folder: '{path}'")
    if has_frame_field(path):
        _check_frame_widths(path)
        try:
            names = [p.name for p in Output(path, "frames").names(count)]
        except (ValueError, TypeError) as error:
            raise ValueError(f"bad frame field in '{path.name}': {error}") from None
        _check_frame_names(path, names)  # in frame order: the first bad one is named
        if len(set(names)) < count:
            raise ValueError(f"the frame field of '{path.name}' gives two frames the same name")
        check_output_path(path.with_name(frame_name(path.name, 0)), size)
        return Output(path, "frames", fps)
    if suffix in ANIMATIONS:
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise ValueError(f"cannot write '{path}': folder '{folder}' does not exist")
        if path.is_dir():
            raise ValueError(f"cannot write '{path}': it is a folder")
        if suffix == ".gif":
            _check_gif(path, count, fps, size)
        if suffix == ".mp4":
            _require_ffmpeg()
            if size is not None and (size[0] % 2 or size[1] % 2):
                raise ValueError(
                    f"an MP4 (H.264, yuv420p) needs an even width and height, got "
                    f"{size[0]}x{size[1]}"
                )
        return Output(path, suffix[1:], fps)
    if count == 1:
        check_output_path(path, size)
        return Output(path, "image", fps)
    raise ValueError(
        f"'{path}' holds one image but there are {count} frames: name the frames with a "
        f"field ('{path.stem}_{{frame}}{path.suffix or '.png'}' or "
        f"'{path.stem}_%04d{path.suffix or '.png'}') or write one animation (.gif, .mp4)"
    )


def _check_frame_widths(path: Path) -> None:
    """Refuse a field wider than a file name (``{frame:>999999999}`` would fill memory)."""
    from raytracer.io.outputs import NAME_MAX

    for match in FIELD.finditer(path.name):
        spec = match["spec"] or match["width"] or ""
        if any(len(d) > 3 or int(d) > NAME_MAX for d in re.findall(r"\d+", spec)):
            raise ValueError(
                f"bad frame field in '{path.name}': '{match[0]}' is wider than the {NAME_MAX}"
                " bytes a file name may have; use {frame} or {frame:03d}"
            )


def _check_frame_names(path: Path, names: Iterable[str]) -> None:
    """Every name a frame field gives is one a file can have: printable, short enough."""
    from raytracer.io.outputs import NAME_MAX

    for name in names:
        if not name.isprintable() or "/" in name:
            shown = name.encode("unicode_escape").decode("ascii")
            raise ValueError(
                f"bad frame field in '{path.name}': it gives the name '{shown}', which is not a"
                " file name; use {frame} or {frame:03d}"
            )
        if len(os.fsencode(name)) > NAME_MAX:
            raise ValueError(
                f"bad frame field in '{path.name}': it gives names of more than {NAME_MAX} bytes,"
                " longer than a file name may be; shorten the name"
            )


def check_single_image(path: str | Path, size: tuple[int, int] | None = None) -> str:
    """The one rule for an image without ``--frames``, in every mode: its format.

    The name is written as it is, in one of the image formats; a frame field or
    an animation's extension asks for ``--frames``.

    Raises
    ------
    ValueError
        A name with a frame field, a ``.gif`` or ``.mp4``, or one
        :func:`~raytracer.io.images.check_output_path` refuses.
    """
    path = Path(path)
    if has_frame_field(path) or path.suffix.lower() in ANIMATIONS:
        raise ValueError(
            f"'{path}' names frames or an animation, but without --frames there is one image:"
            " give --frames A:B:N, or name one image (.png, .jpg, .ppm, .npy)"
        )
    return check_output_path(path, size)


def _check_gif(path: Path, count: int, fps: float, size: tuple[int, int] | None) -> None:
    """A GIF's limits, before rendering: its delays, its sides, the frames it keeps."""
    from raytracer.core.limits import GIF_MAX_FPS, IMAGE_MEMORY_SHARE, human_bytes, usable_memory

    if fps > GIF_MAX_FPS:
        raise ValueError(
            f"cannot write '{path}': a GIF keeps delays in hundredths of a second, so at most"
            f" {GIF_MAX_FPS:g} frames a second, and --fps is {fps:g}; lower --fps or write .mp4"
        )
    if size is None:
        return
    check_sides(path, "GIF", size)
    # Every frame is kept, 8-bit, until the GIF is encoded at the end.
    need = 3 * size[0] * size[1] * count
    memory = usable_memory()
    if memory is not None and need > IMAGE_MEMORY_SHARE * memory:
        raise ValueError(
            f"cannot write '{path}': a GIF of {count:,} frames of {size[0]}x{size[1]} keeps"
            f" {human_bytes(need)} of frames until it is encoded, more than half of the"
            f" {human_bytes(memory)} this process may use; fewer --frames, a smaller --size, or"
            " numbered"
            " images (out_{frame}.png)"
        )


def _require_ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ModuleNotFoundError(
            "writing .mp4 needs imageio-ffmpeg, the 'video' extra: "
            "pip install 'raytracer[video]' (or write a .gif or numbered frames)",
            name="imageio_ffmpeg",
        ) from None
    return imageio_ffmpeg


# --------------------------------------------------------------------------------------
# Writers: frames in, one commit at the end or nothing at all


class FrameWriter:
    """Frames in, files out: every file staged beside its target and renamed at the end.

    Built on :class:`raytracer.io.outputs.Outputs`: numbered images, a GIF, an MP4 or
    one image are written to hidden temporary files beside their targets as the
    frames come, and :meth:`commit` renames them all into place at once, with
    SIGINT and SIGTERM held meanwhile. Leaving the ``with`` block without a commit
    (an error, Ctrl-C) removes every temporary file: the targets stay as they were.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> with FrameWriter(check_output(folder / "f{frame:02d}.npy", 2)) as writer:
    ...     for i in range(2):
    ...         writer.add(i, np.zeros((1, 1, 3)))
    ...     writer.commit()
    >>> sorted(p.name for p in folder.iterdir())
    ['f00.npy', 'f01.npy']
    """

    def __init__(self, output: Output) -> None:
        from raytracer.io.outputs import Outputs

        self.output = output
        self.count = 0
        self._staged = Outputs()
        self._frames: list[NDArray] = []  # a GIF's 8-bit frames, encoded at the end
        self._video = None  # an MP4's ffmpeg stream, and the file it writes
        self._video_file: Path | None = None

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, *exc) -> None:
        self._close_video()
        if self._video_file is not None:
            self._video_file.unlink(missing_ok=True)
        self._staged.discard()

    def add(self, frame: int, image: NDArray) -> None:
        """Write (or keep, for a GIF) one frame, ``(H, W, 3)`` linear colour."""
        kind = self.output.kind
        if kind == "frames":
            path = self.output.path.with_name(frame_name(self.output.path.name, frame))
            write_image(path, image, outputs=self._staged)
        elif kind == "image":
            write_image(self.output.path, image, outputs=self._staged)
        elif kind == "gif":
            self._frames.append(to_8bit(image))
        else:
            self._add_video(np.ascontiguousarray(to_8bit(image)))
        self.count += 1

    def _add_video(self, rgb: NDArray) -> None:
        if self._video is None:
            ffmpeg = _require_ffmpeg()
            folder = self.output.path.parent if str(self.output.path.parent) else Path(".")
            fd, name = tempfile.mkstemp(
                prefix=staging_prefix(self.output.path.name, ".ffmpeg.part"),
                suffix=".ffmpeg.part",
                dir=folder,
            )
            os.close(fd)
            self._video_file = Path(name)
            height, width, _ = rgb.shape
            self._video = ffmpeg.write_frames(
                name,
                (width, height),
                fps=self.output.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=MP4_QUALITY,
                # The size was checked to be even: no resizing. The container is
                # named because the temporary file's name does not end in .mp4.
                macro_block_size=1,
                output_params=["-f", "mp4"],
                ffmpeg_log_level="error",
            )
            self._video.send(None)
        try:
            self._video.send(rgb)
        except (OSError, RuntimeError, ValueError) as error:  # ffmpeg's own refusal
            raise ValueError(f"cannot write '{self.output.path}': ffmpeg says {error}") from None

    def _close_video(self) -> None:
        if self._video is not None:
            try:
                self._video.close()
            finally:
                self._video = None

    def commit(
        self, *, also: dict[Path, bytes] | None = None, then: Callable[[], None] | None = None
    ) -> None:
        """Finish the files and rename them (and ``also``, more files) into place together.

        Parameters
        ----------
        also : dict of Path to bytes, or None
            Other files to write with the frames (the ``--stats`` report).
        then : callable or None
            Called after the renames, with the signals still held (see
            :meth:`raytracer.io.outputs.Outputs.commit`).
        """
        if self.output.kind == "gif":
            import imageio.v3 as iio

            with self._staged.open(self.output.path) as f:
                # Pillow takes the delay in milliseconds; GIF keeps hundredths of a second.
                try:
                    iio.imwrite(
                        f,
                        np.stack(self._frames),
                        extension=".gif",
                        duration=1000 / self.output.fps,
                        loop=0,
                    )
                except (OSError, ValueError, TypeError, OverflowError, struct.error) as error:
                    raise ValueError(
                        f"cannot write '{self.output.path}': the GIF encoder says {error}"
                    ) from None
        elif self.output.kind == "mp4":
            self._close_video()
            with self._staged.open(self.output.path) as f, open(self._video_file, "rb") as video:
                shutil.copyfileobj(video, f)
            self._video_file.unlink()
            self._video_file = None
        for path, data in (also or {}).items():
            with self._staged.open(path) as f:
                f.write(data)
        self._staged.commit(then=then)


def write_frames(output: Output, frames: Iterable[NumberedImage]) -> int:
    """Write frames as they come; all of them, or (on any error or Ctrl-C) nothing.

    Parameters
    ----------
    output : Output
        From :func:`check_output`.
    frames : iterable of NumberedImage
        In order.

    Returns
    -------
    int
        The number of frames written.
    """
    try:
        with FrameWriter(output) as writer:
            for frame in frames:
                writer.add(frame.index, frame.image)
            writer.commit()
    finally:
        close = getattr(frames, "close", None)
        if close is not None:  # a generator that rendered them: stop it now
            close()
    return writer.count

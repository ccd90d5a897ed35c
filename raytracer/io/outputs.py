"""The files a render writes: checked before the work, each written whole or not at all.

The command line writes an image and, with ``--stats``, a JSON report (and
frames, where asked). For each of them:

* :func:`check_outputs` runs before anything is rendered: the folder exists and
  can be written to (found by creating and removing a temporary file there,
  which also catches read-only file systems), the path is not a folder, and no
  output is another output or one of the inputs (the scene file, its meshes and
  textures), however the two paths are spelt (hard links included). Messages
  name each path as the user gave it.
* :class:`Outputs` writes each file to a temporary file beside its target and,
  once every one is complete, renames them all into place with the stopping
  signals held (:func:`raytracer.core.interrupts.held`), so an interrupted or failed
  run leaves every existing file as it was and no temporary file behind.
* A path that is a symbolic link is written *through*: the file it points to is
  replaced, the link stays (:func:`target`).

Examples
--------
>>> import tempfile
>>> folder = Path(tempfile.mkdtemp())
>>> with Outputs() as out:
...     with out.open(folder / "a.txt") as f:
...         _ = f.write(b"hello")
...     out.commit()
>>> (folder / "a.txt").read_bytes(), [p.name for p in folder.iterdir()]
(b'hello', ['a.txt'])
>>> try:
...     check_outputs([("the image", folder / "a.txt"), ("the --stats file", folder / "a.txt")])
... except ValueError as error:
...     print(str(error).replace(str(folder), "F"))
the --stats file 'F/a.txt' is the same file as the image 'F/a.txt'
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import BinaryIO

from raytracer.core.interrupts import held

__all__ = ["Outputs", "check_outputs", "target"]


def target(path: str | Path) -> Path:
    """The file writing ``path`` replaces: ``path`` itself, or where its symbolic link leads."""
    return Path(os.path.realpath(path))


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)  # hard links and every spelling of one path
    except OSError:  # one of them does not exist (yet)
        return target(a) == target(b)


def check_outputs(
    outputs: Sequence[tuple[str, str | Path]], inputs: Sequence[tuple[str, str | Path]] = ()
) -> None:
    """Check, before any work, that every output can be written and collides with nothing.

    Parameters
    ----------
    outputs : sequence of (str, path)
        Each output and how messages call it, e.g. ``("the image", "out.png")``.
    inputs : sequence of (str, path)
        The files the render reads, e.g. ``("the scene file", "scene.scd")``.

    Raises
    ------
    ValueError
        An output's folder is missing or cannot be written to, it is a folder or a
        read-only file, or it is the same file as another output or an input;
        the message names the paths as given.
    """
    for label, path in outputs:
        _check_writable(label, Path(path))
    for i, (label, path) in enumerate(outputs):
        for other_label, other in outputs[:i]:
            if _same_file(Path(path), Path(other)):
                raise ValueError(f"{label} '{path}' is the same file as {other_label} '{other}'")
        for input_label, source in inputs:
            if _same_file(Path(path), Path(source)):
                raise ValueError(
                    f"{label} '{path}' is {input_label} '{source}': refusing to write over an input"
                )


def _check_writable(label: str, path: Path) -> None:
    where = target(path)
    if where.is_dir():
        raise ValueError(f"cannot write {label} '{path}': it is a folder")
    folder = where.parent
    if not folder.is_dir():
        shown = path.parent if str(path.parent) else Path(".")
        raise ValueError(f"cannot write {label} '{path}': folder '{shown}' does not exist")
    try:
        with held():  # a Ctrl-C here must not leave the probe behind
            fd, probe = tempfile.mkstemp(prefix=f".{where.name}.", suffix=".part", dir=folder)
            os.close(fd)
            os.unlink(probe)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ValueError(f"cannot write {label} '{path}': {reason}") from None
    if where.exists() and not os.access(where, os.W_OK):
        raise ValueError(f"cannot write {label} '{path}': the file is read-only")


class Outputs:
    """Files written together: each to a temporary file beside it, renamed into place at the end.

    Use as a context manager: whatever was not committed when the block ends
    (an error, an interrupt) is removed, and the targets stay as they were.
    """

    def __init__(self) -> None:
        # (temporary file, the file it will replace), in the order they were opened.
        self._staged: list[tuple[str, Path]] = []

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, *exc) -> None:
        self.discard()

    @contextlib.contextmanager
    def open(self, path: str | Path) -> Iterator[BinaryIO]:
        """A binary file for the new contents of ``path``, which it replaces at :meth:`commit`.

        Raises
        ------
        OSError
            The temporary file cannot be made; its ``filename`` is ``path`` as given.
        """
        destination = target(path)
        try:
            with held():  # made and recorded as one step: discard() finds every one
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{destination.name}.", suffix=".part", dir=destination.parent
                )
                self._staged.append((tmp, destination))
        except OSError as error:
            raise OSError(error.errno, error.strerror, str(path)) from None
        # mkstemp makes the file private (0600); give it the mode any new file gets.
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            yield f

    def commit(self, *, then: Callable[[], None] | None = None) -> None:
        """Rename every staged file into place, with SIGINT and SIGTERM held meanwhile.

        Parameters
        ----------
        then : callable or None
            Called after the renames, while the signals are still held (the
            command line stops listening for them there: the work is done).
        """
        with held():
            for tmp, destination in self._staged:
                os.replace(tmp, destination)
            self._staged.clear()
            if then is not None:
                then()

    def discard(self) -> None:
        """Remove every staged file that was not committed."""
        for tmp, _ in self._staged:
            Path(tmp).unlink(missing_ok=True)
        self._staged.clear()

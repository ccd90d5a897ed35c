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

__all__ = ["NAME_MAX", "Outputs", "check_outputs", "staging_prefix", "target"]

# The longest file name (bytes, one path component) the common file systems hold.
NAME_MAX = 255
# The random part mkstemp adds to a name.
_RANDOM = 8


def target(path: str | Path) -> Path:
    """The file writing ``path`` replaces: ``path`` itself, or where its symbolic link leads."""
    return Path(os.path.realpath(path))


def staging_prefix(name: str, suffix: str = ".part") -> str:
    """The ``prefix`` of a hidden temporary file for ``name`` whose name stays legal.

    ``.NAME.XXXXXXXX.part``, with NAME cut (by bytes) so that the whole is at most
    :data:`NAME_MAX` bytes: a legal output name of 241 to 255 bytes is staged too.

    Examples
    --------
    >>> staging_prefix("o.png")
    '.o.png.'
    >>> len(staging_prefix("x" * 255)) + 8 + len(".part")
    255
    """
    room = NAME_MAX - _RANDOM - len(os.fsencode(suffix)) - 2
    return f".{os.fsdecode(os.fsencode(name)[:room])}."


def _keys(path: Path) -> set:
    """What identifies the file writing ``path`` replaces: its real path, and its inode if any."""
    real = target(path)
    keys: set = {("path", str(real))}
    try:
        info = os.stat(real)
        keys.add(("inode", info.st_dev, info.st_ino))  # hard links and every spelling
    except (OSError, ValueError):
        pass  # not there (yet)
    return keys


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

    Notes
    -----
    Linear in the number of paths (the frames of an animation are many): each
    folder is probed once, and collisions are found through each file's real
    path and inode.
    """
    probed: set[Path] = set()
    for label, path in outputs:
        _check_writable(label, Path(path), probed)
    read: dict = {}
    for input_label, source in inputs:
        for key in _keys(Path(source)):
            read.setdefault(key, (input_label, source))
    written: dict = {}
    for label, path in outputs:
        keys = _keys(Path(path))
        for key in keys:
            if key in written:
                other_label, other = written[key]
                raise ValueError(
                    f"{label} '{_short(path)}' is the same file as {other_label} '{_short(other)}'"
                )
            if key in read:
                input_label, source = read[key]
                raise ValueError(
                    f"{label} '{_short(path)}' is {input_label} '{_short(source)}': refusing to"
                    " write over an input"
                )
        for key in keys:
            written[key] = (label, path)


def _check_writable(label: str, path: Path, probed: set[Path] | None = None) -> None:
    where = target(path)
    if where.is_dir():
        raise ValueError(f"cannot write {label} '{path}': it is a folder")
    folder = where.parent
    if not folder.is_dir():
        shown = path.parent if str(path.parent) else Path(".")
        raise ValueError(f"cannot write {label} '{path}': folder '{shown}' does not exist")
    name_bytes = len(os.fsencode(where.name))
    if name_bytes > NAME_MAX:
        raise ValueError(
            f"cannot write {label} '{_short(path)}': its name is {name_bytes:,} bytes long, and"
            f" a file name may have at most {NAME_MAX}"
        )
    if probed is None or folder not in probed:
        try:
            with held():  # a Ctrl-C here must not leave the probe behind
                fd, probe = tempfile.mkstemp(
                    prefix=staging_prefix(where.name), suffix=".part", dir=folder
                )
                os.close(fd)
                os.unlink(probe)
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise ValueError(f"cannot write {label} '{_short(path)}': {reason}") from None
        if probed is not None:
            probed.add(folder)
    if where.exists() and not os.access(where, os.W_OK):
        raise ValueError(f"cannot write {label} '{path}': the file is read-only")


def _short(path: str | Path, most: int = 200) -> str:
    """A path as messages show it: whole up to ``most`` characters, else cut with its length."""
    text = str(path)
    return text if len(text) <= most else f"{text[: most // 2]}...({len(text):,} characters)"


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
                    prefix=staging_prefix(destination.name), suffix=".part", dir=destination.parent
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

"""Reading the files a scene names: only regular files, of bounded size, from known folders.

A scene file is untrusted input, and so are the names in it. Every file the
renderer reads (the scene itself, the meshes of ``Include``, textures) goes
through this module:

* :func:`read_regular` opens a file without blocking and reads it only if it is
  a regular file no larger than a limit, so that a named pipe never hangs the
  load and ``/dev/zero`` is never read until memory runs out;
* :class:`FileAccess` finds the file a name in a scene means, like a compiler's
  ``-I``: against the scene's folder first, then each ``--include-path`` folder
  in order; a name found nowhere is an error that lists the folders tried. With
  ``safe`` (the command line's ``--safe``, docs/security.md) only files inside
  those folders may be read: no absolute names, no ``..``, no symbolic link that
  leads out of them.

Every problem is a :class:`~raytracer.core.errors.SceneError` at the ``file:line:col``
of the name in the scene.

Examples
--------
>>> import tempfile
>>> folder = Path(tempfile.mkdtemp())
>>> _ = (folder / "m.obj").write_text("v 0 0 0")
>>> access = FileAccess(folder)
>>> access.resolve("m.obj") == folder / "m.obj"
True
>>> try:
...     access.resolve("missing.obj")
... except SceneError as error:
...     print(str(error).replace(str(folder), "FOLDER"))
file 'missing.obj' not found; looked in FOLDER (the scene's folder); --include-path DIR adds \
a folder to look in
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from raytracer.core.errors import Location, SceneError
from raytracer.core.limits import MAX_INCLUDE_BYTES, human_bytes

__all__ = ["FileAccess", "describe_kind", "read_regular", "short_name"]

# The longest name a file system holds: a component, and a whole path (bytes).
NAME_MAX, PATH_MAX = 255, 4096

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def short_name(text: str, most: int = 200) -> str:
    """A file name as messages show it: whole up to ``most`` characters, else cut.

    A scene (or an MTL file) may hold a name of megabytes; the message shows
    its start and its length instead of echoing all of it.

    Examples
    --------
    >>> short_name("a.png"), short_name("x" * 1000, most=10)
    ('a.png', 'xxxxx...(1,000 characters)')
    """
    return text if len(text) <= most else f"{text[: most // 2]}...({len(text):,} characters)"


def describe_kind(mode: int) -> str:
    """What a file that is not a regular one is, from its ``st_mode``.

    Examples
    --------
    >>> describe_kind(os.stat("/dev/null").st_mode)
    'a character device'
    """
    return next((text for test, text in _KINDS if test(mode)), "not a regular file")


def read_regular(
    path: str | Path,
    *,
    limit: int,
    what: str = "file",
    shown: str | None = None,
    where: Location | None = None,
) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : str or Path
        The file.
    limit : int
        The most bytes it may hold.
    what : str
        How messages name it: "scene file", "mesh file", ...
    shown : str or None
        How messages name the path (default: ``path`` as given).
    where : Location or None
        Where the scene asks for it (an ``Include``), for the error.

    Returns
    -------
    bytes

    Raises
    ------
    SceneError
        The file cannot be opened, is not a regular file (a folder, a named pipe,
        a device), or is larger than ``limit``.

    Notes
    -----
    The file is opened with ``O_NONBLOCK`` and checked with ``fstat`` on the open
    descriptor: opening a named pipe for reading would otherwise wait for a
    writer forever, and checking the name before opening it would leave a gap
    in which the name could be swapped for another file.
    """
    shown = short_name(str(path) if shown is None else shown)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    flags |= getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise SceneError(f"cannot read {what} '{shown}': {reason}", where) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise SceneError(
                f"cannot read {what} '{shown}': it is {describe_kind(info.st_mode)}; "
                "only regular files are read",
                where,
            )
        if info.st_size > limit:
            raise SceneError(_too_large(what, shown, info.st_size, limit), where)
        chunks = []
        size = 0
        while size <= limit:  # the file may grow while it is read
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise SceneError(_too_large(what, shown, size, limit, grew=True), where)
        return b"".join(chunks)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise SceneError(f"cannot read {what} '{shown}': {reason}", where) from None
    finally:
        os.close(fd)


def _too_large(what: str, shown: str, size: int, limit: int, *, grew: bool = False) -> str:
    size_text = f"more than {human_bytes(limit)}" if grew else human_bytes(size)
    return (
        f"{what} '{shown}' is too large: {size_text}, and the limit is {human_bytes(limit)} "
        "(docs/security.md)"
    )


@dataclass
class FileAccess:
    """Where the files a scene names may come from.

    Attributes
    ----------
    folder : Path
        The scene's folder: names are looked up here first.
    include_paths : tuple of Path
        More folders, looked in after the scene's, in order (``--include-path``).
    safe : bool
        Read only regular files inside ``folder`` and ``include_paths``: names may
        be neither absolute nor contain ``..``, and a symbolic link may not lead
        out of those folders (docs/security.md).
    limit : int
        The most bytes a named file may hold.
    inputs : list of Path
        Every file resolved so far, in order (the command line refuses to write
        an image over one of them).
    """

    folder: Path
    include_paths: tuple[Path, ...] = ()
    safe: bool = False
    limit: int = MAX_INCLUDE_BYTES
    inputs: list[Path] = field(default_factory=list)

    def folders(self) -> list[tuple[Path, str]]:
        """The folders names are looked up in, in order, each with how messages call it."""
        out = [(self.folder, "the scene's folder")]
        out += [(Path(p), "--include-path") for p in self.include_paths]
        return out

    def resolve(
        self,
        text: str,
        where: Location | None = None,
        *,
        what: str = "file",
        first: Path | None = None,
    ) -> Path:
        """The file a name in the scene means: a regular file, found in the known folders.

        Parameters
        ----------
        text : str
            The name as the scene gives it, e.g. ``"meshes/teapot.obj"``.
        where : Location or None
            Where the name is written, for errors.
        what : str
            How messages name the file ("mesh file", "texture", ...).
        first : Path or None
            A folder to look in before the others: that of the file holding the
            name (a texture named in an MTL file is looked for beside it). With
            :attr:`safe` it must itself be inside the allowed folders.

        Returns
        -------
        Path
            The file: ``folder / text`` for the first folder that has it (an
            absolute name as it is).

        Raises
        ------
        SceneError
            Found nowhere (the message lists the folders tried); not a regular
            file; larger than :attr:`limit`; or, with :attr:`safe`, an absolute
            name, a ``..`` or a link out of the allowed folders.
        """
        shown = short_name(text)
        try:
            encoded = os.fsencode(text)
        except UnicodeError:
            encoded = text.encode("utf-8", "surrogatepass")
        longest = max((len(part) for part in encoded.split(b"/")), default=0)
        if longest > NAME_MAX or len(encoded) > PATH_MAX or b"\0" in encoded:
            why = (
                "holds a zero byte"
                if b"\0" in encoded
                else (
                    f"is {len(encoded):,} bytes long; file names have at most {NAME_MAX} bytes a"
                    f" folder and {PATH_MAX:,} in all"
                )
            )
            raise SceneError(f"{what} name '{shown}' {why}", where)
        name = Path(text)
        if self.safe:
            self._check_safe_name(text, name, where, what)
        folders = self.folders()
        if first is not None and (not self.safe or self._allowed(first)):
            folders.insert(0, (first, "the folder of the file that names it"))
        if name.is_absolute():
            candidates = [(name, None)]
        else:
            candidates = [(folder / name, folder) for folder, _ in folders]
        for path, folder in candidates:
            try:
                info = path.stat()
            except (OSError, ValueError):
                continue  # missing here (or a name the file system cannot hold)
            if self.safe:
                self._check_inside(text, path, folder, where, what)
            if not stat.S_ISREG(info.st_mode):
                found = "" if str(path) == text else f" ({path})"
                raise SceneError(
                    f"{what} '{shown}'{found} is {describe_kind(info.st_mode)}; only regular "
                    "files are read",
                    where,
                )
            if info.st_size > self.limit:
                raise SceneError(_too_large(what, text, info.st_size, self.limit), where)
            self.inputs.append(path)
            return path
        if name.is_absolute():
            raise SceneError(f"{what} '{shown}' not found", where)
        tried = ", ".join(f"{folder} ({how})" for folder, how in folders)
        hint = "" if self.include_paths else "; --include-path DIR adds a folder to look in"
        raise SceneError(f"{what} '{shown}' not found; looked in {tried}{hint}", where)

    def _check_safe_name(self, text: str, name: Path, where: Location | None, what: str) -> None:
        shown = short_name(text)
        if name.is_absolute():
            raise SceneError(
                f"--safe: {what} '{shown}' is an absolute path; names must be relative to the "
                "scene's folder or an --include-path folder",
                where,
            )
        if ".." in name.parts:
            raise SceneError(
                f"--safe: {what} '{shown}' goes up a folder with '..'; names must stay inside "
                "the scene's folder or an --include-path folder",
                where,
            )

    def _allowed(self, folder: Path) -> bool:
        """Whether ``folder`` is inside the scene's folder or an include path (links resolved)."""
        real = Path(os.path.realpath(folder))
        return any(real.is_relative_to(os.path.realpath(f)) for f, _ in self.folders())

    def _check_inside(
        self, text: str, path: Path, folder: Path | None, where: Location | None, what: str
    ) -> None:
        """Refuse a file that a symbolic link puts outside the folder it was found in."""
        shown = short_name(text)
        real = Path(os.path.realpath(path))
        base = Path(os.path.realpath(folder if folder is not None else self.folder))
        if not real.is_relative_to(base):
            raise SceneError(
                f"--safe: {what} '{shown}' leads out of {folder} through a symbolic link "
                f"(to {real}); only files inside the scene's folder and the --include-path "
                "folders are read",
                where,
            )

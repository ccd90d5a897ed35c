"""Wavefront OBJ meshes: the ``v`` and ``f`` lines the course's ``Include`` reads.

Only geometry is read (docs/contract.md section 6): ``v x y z [w]`` lines give vertices
(``w`` and anything after it ignored) and ``f`` lines faces; every other line
(``vn``, ``vt``, ``g``, ``o``, ``s``, ``usemtl``, ``mtllib``, comments, blank
lines) is skipped. A face corner ``a``, ``a/b``, ``a//c`` or ``a/b/c`` takes its
first number, the vertex index:

* 1-based, so ``1`` is the first vertex of the file (a positive index may name a
  vertex defined further down the file, as most OBJ readers allow);
* negative, relative to the vertices read so far: ``-1`` is the last one before
  the face;
* ``0`` is an error, as is an index beyond the vertices there are.

A polygon with n > 3 corners becomes the fan ``(v0, vi, vi+1)``, i = 1 .. n-2,
which is exact for the planar convex polygons OBJ files hold.

Bytes are decoded as Latin-1: every byte is a character, so a comment in any
encoding (the course's files come from Meshlab, with CRLF line ends) never stops
a load, and the numbers, which must be ASCII, are checked as such: a stray
non-ASCII byte in a ``v`` or ``f`` line is a bad number, reported at its
``file:line:col``. Columns count bytes.

A file without faces is an error. When a file has several problems, the first
one in the file is reported.

Parsing is a loop over lines that only splits them; the numbers are converted
by NumPy in one call per kind, and only when that fails is the file searched
for the culprit to report.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from raytracer.errors import Location, SceneError

# What a coordinate or an index may be made of. Python's float() and int() also
# take "nan", "inf", "1_000" and non-ASCII digits; OBJ numbers are none of those.
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_INDEX = re.compile(r"[+-]?\d+", re.ASCII)
_NOT_NUMBER_CHARS = re.compile(r"[^0-9.eE+\-\s]")
_NOT_INDEX_CHARS = re.compile(r"[^0-9+\-\s]")
_TOKEN = re.compile(r"\S+")


@dataclass(frozen=True)
class ObjMesh:
    """A triangle mesh as read from an OBJ file.

    Attributes
    ----------
    vertices : (V, 3) float64
        Vertex positions in the file's frame.
    faces : (F, 3) intp
        0-based vertex indices of each triangle, in the file's winding (polygons
        already split into fans).
    """

    vertices: NDArray
    faces: NDArray

    def vertex_normals(self) -> NDArray:
        """Area-weighted averages of the face normals around each vertex.

        Returns
        -------
        (V, 3) float64
            Unit normals, on the side the faces' winding calls outward
            (counter-clockwise seen from outside). A vertex that no face of
            non-zero area touches, or whose faces' normals cancel (a sheet
            folded back on itself), gets the zero vector: a triangle then shades
            with the average of its other corners' normals, and with its
            geometric normal where all three interpolate to zero
            (:func:`raytracer.shapes.triangles.surface`).

        Notes
        -----
        The cross product ``(p1 - p0) x (p2 - p0)`` of a face has twice its area
        as length, so summing the raw cross products weights each face by its
        area, and a zero-area face adds exactly nothing.

        Examples
        --------
        >>> square = ObjMesh(
        ...     np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]),
        ...     np.array([[0, 1, 2], [0, 2, 3]]),
        ... )
        >>> square.vertex_normals()[0].tolist()
        [0.0, 0.0, 1.0]
        """
        p = self.vertices[self.faces]  # (F, 3 corners, 3)
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # (F, 3), |.| = 2 area
        count = len(self.vertices)
        corners = self.faces.ravel()
        total = np.stack(
            [
                np.bincount(corners, weights=np.repeat(face[:, i], 3), minlength=count)
                for i in range(3)
            ],
            axis=1,
        )
        length = np.sqrt(np.sum(total * total, axis=1, keepdims=True))
        out = np.zeros_like(total)
        np.divide(total, length, out=out, where=length > 0)
        return out


def read_obj(path: str | Path, *, where: Location | None = None) -> ObjMesh:
    """Read the triangles of an OBJ file.

    Parameters
    ----------
    path : str or Path
        The OBJ file.
    where : Location or None
        Where the file is asked for (the ``Include`` command): a file that
        cannot be read is reported there.

    Returns
    -------
    ObjMesh

    Raises
    ------
    SceneError
        The file is missing or unreadable (at ``where``); or, at the
        ``file:line:col`` of the culprit, a malformed number, a vertex with
        fewer than three coordinates, a face with fewer than three corners, a
        vertex index of 0 or out of range; or the file has no faces.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise SceneError(f"cannot read mesh file '{path}': {reason}", where) from None
    return parse_obj(data.decode("latin-1"), file=str(path))


def parse_obj(text: str, *, file: str = "<obj>") -> ObjMesh:
    r"""Parse the text of an OBJ file; see :func:`read_obj` and the module notes.

    Parameters
    ----------
    text : str
        The file's contents (any of LF, CRLF or CR line ends).
    file : str
        The name errors are reported under.

    Returns
    -------
    ObjMesh

    Examples
    --------
    >>> mesh = parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 -2 -1\n")
    >>> mesh.faces.tolist()
    [[0, 1, 2], [0, 2, 3]]
    """
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    v_rows: list[list[str]] = []  # the x, y, z tokens of each v line
    v_line: list[int] = []  # its line number
    f_tokens: list[str] = []  # every face corner's vertex index, as text
    f_size: list[int] = []  # corners of each face
    f_line: list[int] = []  # line number of each face
    f_seen: list[int] = []  # vertices read before each face (for negative indices)
    errors: list[SceneError] = []  # the first error of each kind; the earliest is raised
    for number, line in enumerate(lines, 1):
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key in ("v", "f") and len(parts) < 4:
            if not errors:  # the first of these; later passes may find earlier ones
                errors.append(_too_short(file, lines, number, key, len(parts) - 1))
            continue
        if key == "v":
            v_rows.append(parts[1:4])
            v_line.append(number)
        elif key == "f":
            f_tokens.extend([p.split("/", 1)[0] for p in parts[1:]])
            f_size.append(len(parts) - 1)
            f_line.append(number)
            f_seen.append(len(v_rows))
    size = np.array(f_size, dtype=np.intp)
    try:
        vertices = _vertices(v_rows, v_line, lines, file)
    except SceneError as e:
        errors.append(e)
    try:
        index = _indices(
            f_tokens, size, np.array(f_line), np.array(f_seen), len(v_rows), lines, file
        )
    except SceneError as e:
        errors.append(e)
    if errors:
        # Report the first problem in the file, whichever pass found it.
        raise min(errors, key=lambda e: (e.where.line, e.where.col))
    if not f_size:
        raise SceneError("the mesh has no faces (no 'f' lines)", Location(file, 1, 1))
    return ObjMesh(vertices=vertices, faces=_fans(index, size))


def _too_short(file: str, lines: list[str], number: int, key: str, got: int) -> SceneError:
    what = {
        "v": "a vertex needs three coordinates (v x y z)",
        "f": "a face needs at least three vertices",
    }[key]
    return SceneError(f"{what}, got {got}", _at(file, lines, number, 0))


def _vertices(rows: list[list[str]], numbers: list[int], lines, file) -> NDArray:
    """The ``(V, 3)`` coordinates, or the location of the first bad one."""
    if not rows:
        return np.zeros((0, 3))
    # One check of the joined text rules out what float() would wrongly accept;
    # a remaining malformed token (e.g. "1e") fails the conversion.
    joined = " ".join(" ".join(r) for r in rows)
    if not _NOT_NUMBER_CHARS.search(joined):
        try:
            values = np.array(rows).astype(np.float64)
        except ValueError:
            pass
        else:
            if np.isfinite(values).all():
                return values
    for row, number in zip(rows, numbers, strict=True):
        for j, token in enumerate(row):
            if not _NUMBER.fullmatch(token):
                raise SceneError(f"bad number {token!r}", _at(file, lines, number, j + 1))
            if not np.isfinite(float(token)):
                raise SceneError(
                    f"coordinate {token} is too large for a float",
                    _at(file, lines, number, j + 1),
                )
    raise AssertionError("unreachable: some coordinate failed to convert")  # pragma: no cover


def _indices(tokens, size, line, seen, total: int, lines, file) -> NDArray:
    """The 0-based vertex index of every face corner, checked against the vertices."""
    if not tokens:
        return np.zeros(0, dtype=np.intp)
    face_of = np.repeat(np.arange(len(size)), size)
    raw = None
    if not _NOT_INDEX_CHARS.search(" ".join(tokens)):
        try:
            raw = np.array(tokens).astype(np.int64)
        except (ValueError, OverflowError):
            raw = None
    if raw is None:
        for i, tok in enumerate(tokens):
            huge = _INDEX.fullmatch(tok) and abs(int(tok)) >= 2**62
            if not _INDEX.fullmatch(tok) or huge:
                where = _corner_at(file, lines, i, face_of, size, line)
                token = _TOKEN.match(lines[where.line - 1], where.col - 1).group()
                problem = "out of range" if huge else "expected an integer"
                raise SceneError(f"bad vertex index {token!r}: {problem}", where)
    before = seen[face_of]
    index = np.where(raw > 0, raw - 1, before + raw)
    wrong = (raw == 0) | (index < 0) | (index >= total)
    if wrong.any():
        i = int(np.argmax(wrong))
        r = int(raw[i])
        where = _corner_at(file, lines, i, face_of, size, line)
        if r == 0:
            message = "vertex index 0: OBJ indices start at 1 (or at -1 for the last vertex)"
        elif r > 0:
            message = f"vertex index {r} is out of range: the file has {total} vertices"
        else:
            message = (
                f"relative vertex index {r} reaches before the first vertex: "
                f"{int(before[i])} vertices precede this face"
            )
        raise SceneError(message, where)
    return index.astype(np.intp)


def _fans(index: NDArray, size: NDArray) -> NDArray:
    """Split faces of ``size`` corners (flat ``index``) into triangle fans ``(F, 3)``."""
    start = np.cumsum(size) - size  # first corner of each face in ``index``
    pieces = size - 2
    face = np.repeat(np.arange(len(size)), pieces)
    # Triangle k of a face uses its corners 0, k + 1, k + 2.
    k = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    first = start[face]
    return np.stack([index[first], index[first + k + 1], index[first + k + 2]], axis=1)


def _at(file: str, lines: list[str], number: int, token: int) -> Location:
    """The location of the ``token``-th whitespace-separated token of a line (0-based)."""
    for j, m in enumerate(_TOKEN.finditer(lines[number - 1])):
        if j == token:
            return Location(file, number, m.start() + 1)
    return Location(file, number, len(lines[number - 1]) + 1)  # pragma: no cover


def _corner_at(file, lines, corner: int, face_of, size, line) -> Location:
    """The location of a face corner given by its position in the flat corner list."""
    face = int(face_of[corner])
    first = int(np.cumsum(size)[face] - size[face])
    return _at(file, lines, int(line[face]), corner - first + 1)

"""Wavefront OBJ meshes: the ``v`` and ``f`` lines the course's ``Include`` reads.

Geometry is read as docs/contract.md section 6 says: ``v x y z [w]`` lines give
vertices (``w`` and anything after it ignored) and ``f`` lines faces. A face
corner ``a``, ``a/b``, ``a//c`` or ``a/b/c`` takes its first number, the vertex
index:

* 1-based, so ``1`` is the first vertex of the file (a positive index may name a
  vertex defined further down the file, as most OBJ readers allow);
* negative, relative to the vertices read so far: ``-1`` is the last one before
  the face;
* ``0`` is an error, as is an index beyond the vertices there are.

A polygon with n > 3 corners becomes the fan ``(v0, vi, vi+1)``, i = 1 .. n-2,
which is exact for the planar convex polygons OBJ files hold.

Beyond geometry (docs/textures.md):

* ``g name`` and ``o name`` lines start a group, ``usemtl name`` lines pick a
  material by name; every face records the group and the material in force
  (``-1`` before the first such line). They never fail: what they name is only
  text here (``MatMesh`` gives it meaning).
* With ``texcoords=True``, ``vt u [v [w]]`` lines give texture coordinates
  (``v`` defaults to 0, ``w`` is ignored) and a corner's second number,
  ``a/b`` or ``a/b/c``, indexes them by the rules of vertex indices; a corner
  without one (``a`` or ``a//c``) has none (``-1``). Without it (the default,
  what ``Include`` of an untextured material asks for) ``vt`` lines are skipped
  and second numbers are not looked at, as before.

Every other line (``vn``, ``s``, ``mtllib``, comments, blank lines) is skipped.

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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.core.limits import MAX_INCLUDE_BYTES, MAX_MAGNITUDE, check_magnitude
from raytracer.io.files import read_regular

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
    texcoords : (VT, 2) float64 or None
        The ``vt`` coordinates ``(u, v)``; None unless read with ``texcoords=True``.
    face_texcoords : (F, 3) intp or None
        0-based ``vt`` index of each triangle corner, ``-1`` where the corner has
        none; None unless read with ``texcoords=True``.
    groups : tuple of str
        The names of the ``g`` and ``o`` lines, each once, in order of first use.
    face_group : (F,) intp or None
        Index into ``groups`` of each triangle's group, ``-1`` before any; None
        for a mesh made by hand.
    materials : tuple of str
        The names of the ``usemtl`` lines, each once, in order of first use.
    face_material : (F,) intp or None
        Index into ``materials`` of each triangle's material, ``-1`` before any
        ``usemtl``; None for a mesh made by hand.
    material_lines : tuple of int
        The line of the first ``usemtl`` of each name in ``materials``.
    """

    vertices: NDArray
    faces: NDArray
    texcoords: NDArray | None = None
    face_texcoords: NDArray | None = None
    groups: tuple[str, ...] = ()
    face_group: NDArray | None = None
    materials: tuple[str, ...] = ()
    face_material: NDArray | None = None
    material_lines: tuple[int, ...] = ()

    def select(self, which: NDArray) -> ObjMesh:
        r"""The triangles at indices (or where the mask) ``which``, sharing every vertex.

        Examples
        --------
        >>> mesh = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nf 3 2 1\n")
        >>> part = mesh.select(mesh.face_group == 1)
        >>> part.faces.tolist(), part.face_group.tolist(), part.vertices is mesh.vertices
        ([[2, 1, 0]], [1], True)
        """

        def pick(a: NDArray | None) -> NDArray | None:
            return None if a is None else a[which]

        return replace(
            self,
            faces=self.faces[which],
            face_texcoords=pick(self.face_texcoords),
            face_group=pick(self.face_group),
            face_material=pick(self.face_material),
        )

    def corner_texcoords(self) -> NDArray | None:
        r"""The ``(u, v)`` of every triangle corner, ``(F, 3, 2)``; NaN where it has none.

        None when the mesh was read without texture coordinates.

        Examples
        --------
        >>> text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt .5 1\nf 1/1 2/1 3\n"
        >>> parse_obj(text, texcoords=True).corner_texcoords()[0].tolist()
        [[0.5, 1.0], [0.5, 1.0], [nan, nan]]
        """
        if self.texcoords is None or self.face_texcoords is None:
            return None
        index = self.face_texcoords
        if not len(self.texcoords):
            return np.full((*index.shape, 2), np.nan)
        out = self.texcoords[np.maximum(index, 0)]
        out[index < 0] = np.nan
        return out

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


def read_obj(
    path: str | Path, *, where: Location | None = None, texcoords: bool = False
) -> ObjMesh:
    """Read the triangles of an OBJ file.

    Parameters
    ----------
    path : str or Path
        The OBJ file.
    where : Location or None
        Where the file is asked for (the ``Include`` command): a file that
        cannot be read is reported there.
    texcoords : bool
        Also read the ``vt`` lines and the corners' texture indices (see the
        module notes); their errors are then reported too.

    Returns
    -------
    ObjMesh

    Raises
    ------
    SceneError
        The file is missing, unreadable, not a regular file or larger than
        :data:`raytracer.core.limits.MAX_INCLUDE_BYTES` (at ``where``); or, at the
        ``file:line:col`` of the culprit, a malformed number, a vertex with
        fewer than three coordinates, a face with fewer than three corners, a
        vertex index of 0 or out of range; or the file has no faces.
    """
    # Only a regular file, of bounded size: a named pipe or /dev/zero is refused.
    data = read_regular(path, limit=MAX_INCLUDE_BYTES, what="mesh file", where=where)
    return parse_obj(data.decode("latin-1"), file=str(path), texcoords=texcoords)


def parse_obj(text: str, *, file: str = "<obj>", texcoords: bool = False) -> ObjMesh:
    r"""Parse the text of an OBJ file; see :func:`read_obj` and the module notes.

    Parameters
    ----------
    text : str
        The file's contents (any of LF, CRLF or CR line ends).
    file : str
        The name errors are reported under.
    texcoords : bool
        Also read ``vt`` lines and the corners' texture indices.

    Returns
    -------
    ObjMesh

    Examples
    --------
    >>> mesh = parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 -2 -1\n")
    >>> mesh.faces.tolist()
    [[0, 1, 2], [0, 2, 3]]
    >>> mesh = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nf 1/1 2/2 3\n",
    ...                  texcoords=True)
    >>> mesh.face_texcoords.tolist(), mesh.texcoords.tolist()
    ([[0, 1, -1]], [[0.0, 0.0], [1.0, 0.0]])
    """
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    v_rows: list[list[str]] = []  # the x, y, z tokens of each v line
    v_line: list[int] = []  # its line number
    t_rows: list[list[str]] = []  # the u, v tokens of each vt line (texcoords only)
    t_line: list[int] = []
    f_tokens: list[str] = []  # every face corner's vertex index, as text
    t_tokens: list[str] = []  # every face corner's vt index, as text ("": none)
    f_size: list[int] = []  # corners of each face
    f_line: list[int] = []  # line number of each face
    f_seen: list[int] = []  # vertices read before each face (for negative indices)
    t_seen: list[int] = []  # vt lines read before each face
    groups: dict[str, int] = {}  # g/o names, and usemtl names, each numbered once
    materials: dict[str, int] = {}
    material_lines: list[int] = []
    group = material = -1  # in force at each face
    f_group: list[int] = []
    f_material: list[int] = []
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
            corners = parts[1:]
            f_tokens.extend([p.split("/", 1)[0] for p in corners])
            f_size.append(len(corners))
            f_line.append(number)
            f_seen.append(len(v_rows))
            f_group.append(group)
            f_material.append(material)
            if texcoords:
                t_tokens.extend([_second(p) for p in corners])
                t_seen.append(len(t_rows))
        elif key == "vt" and texcoords:
            if len(parts) < 2:
                if not errors:
                    errors.append(_too_short(file, lines, number, key, 0))
                continue
            # v is optional and defaults to 0 (a 1D texture).
            t_rows.append([parts[1], parts[2] if len(parts) > 2 else "0"])
            t_line.append(number)
        elif key in ("g", "o"):
            # A group named by several words (g a b) is one group of that name here.
            group = groups.setdefault(" ".join(parts[1:]) or "default", len(groups))
        elif key == "usemtl":
            name = " ".join(parts[1:])
            if name not in materials:
                materials[name] = len(materials)
                material_lines.append(number)
            material = materials[name]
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
    uv = uv_index = None
    if texcoords:
        try:
            uv = _vertices(t_rows, t_line, lines, file, width=2)
        except SceneError as e:
            errors.append(e)
        try:
            uv_index = _indices(
                t_tokens,
                size,
                np.array(f_line),
                np.array(t_seen),
                len(t_rows),
                lines,
                file,
                what=_TEXCOORD,
            )
        except SceneError as e:
            errors.append(e)
    if errors:
        # Report the first problem in the file, whichever pass found it.
        raise min(errors, key=lambda e: (e.where.line, e.where.col))
    if not f_size:
        raise SceneError("the mesh has no faces (no 'f' lines)", Location(file, 1, 1))
    pieces = size - 2  # triangles of each face
    return ObjMesh(
        vertices=vertices,
        faces=_fans(index, size),
        texcoords=uv,
        face_texcoords=None if uv_index is None else _fans(uv_index, size),
        groups=tuple(groups),
        face_group=np.repeat(np.array(f_group, dtype=np.intp), pieces),
        materials=tuple(materials),
        face_material=np.repeat(np.array(f_material, dtype=np.intp), pieces),
        material_lines=tuple(material_lines),
    )


def _second(corner: str) -> str:
    """The second number of a face corner ``a/b[/c]`` as text; "" for ``a`` and ``a//c``."""
    fields = corner.split("/", 2)
    return fields[1] if len(fields) > 1 else ""


def _too_short(file: str, lines: list[str], number: int, key: str, got: int) -> SceneError:
    what = {
        "v": "a vertex needs three coordinates (v x y z)",
        "f": "a face needs at least three vertices",
        "vt": "a texture coordinate needs at least u (vt u [v])",
    }[key]
    return SceneError(f"{what}, got {got}", _at(file, lines, number, 0))


def _vertices(rows: list[list[str]], numbers: list[int], lines, file, *, width: int = 3) -> NDArray:
    """The ``(V, width)`` coordinates, or the location of the first bad one."""
    if not rows:
        return np.zeros((0, width))
    # One check of the joined text rules out what float() would wrongly accept;
    # a remaining malformed token (e.g. "1e") fails the conversion.
    joined = " ".join(" ".join(r) for r in rows)
    if not _NOT_NUMBER_CHARS.search(joined):
        try:
            values = np.array(rows).astype(np.float64)
        except ValueError:
            pass
        else:
            if (np.abs(values) <= MAX_MAGNITUDE).all():  # the supported range; NaN fails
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
            check_magnitude(float(token), _at(file, lines, number, j + 1), "coordinate")
    raise AssertionError("unreachable: some coordinate failed to convert")  # pragma: no cover


@dataclass(frozen=True)
class _IndexKind:
    """What a corner's index points at, for messages; ``optional``: it may be absent."""

    index: str
    item: str
    items: str
    optional: bool


_VERTEX = _IndexKind("vertex index", "vertex", "vertices", optional=False)
_TEXCOORD = _IndexKind(
    "texture coordinate index", "texture coordinate", "texture coordinates (vt)", optional=True
)


def _indices(tokens, size, line, seen, total: int, lines, file, what=_VERTEX) -> NDArray:
    """The 0-based index of every face corner, checked against the items there are.

    With ``what.optional`` an empty token is a corner without one: ``-1``.
    """
    if not tokens:
        return np.zeros(0, dtype=np.intp)
    face_of = np.repeat(np.arange(len(size)), size)
    absent = None
    if what.optional:
        text = np.array(tokens)
        absent = text == ""
        if absent.all():
            return np.full(len(tokens), -1, dtype=np.intp)
        if absent.any():
            text[absent] = "1"  # a placeholder that converts and is in range
            tokens = text.tolist()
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
                raise SceneError(f"bad {what.index} {token!r}: {problem}", where)
    before = seen[face_of]
    index = np.where(raw > 0, raw - 1, before + raw)
    wrong = (raw == 0) | (index < 0) | (index >= total)
    if absent is not None:
        wrong &= ~absent
    if wrong.any():
        i = int(np.argmax(wrong))
        r = int(raw[i])
        where = _corner_at(file, lines, i, face_of, size, line)
        if r == 0:
            message = f"{what.index} 0: OBJ indices start at 1 (or at -1 for the last {what.item})"
        elif r > 0:
            message = f"{what.index} {r} is out of range: the file has {total} {what.items}"
        else:
            message = (
                f"relative {what.index} {r} reaches before the first {what.item}: "
                f"{int(before[i])} {what.items} precede this face"
            )
        raise SceneError(message, where)
    if absent is not None:
        index[absent] = -1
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

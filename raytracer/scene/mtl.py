"""Wavefront MTL material libraries, and the scene commands that use them.

Two top-level commands of a student's extension (docs/textures.md), neither with
a name of its own:

* ``(Mtllib "city.mtl")`` reads a material library. Each ``newmtl`` becomes a
  material of the scene, under the name ``"<newmtl name> (<file name>)"``
  (spaces: no scene file can write it, so it cannot clash with a scene's own
  materials).
* ``(MatMesh "city.obj")`` reads an OBJ file and defines one mesh per ``g`` or
  ``o`` group, named after the group (characters a name cannot hold become
  ``_``, with a warning; faces before any group form the group ``default``).
  Instances place a group by that name, like an ``Include``'s mesh. Each face
  takes the material its ``usemtl`` names, from the libraries the ``Mtllib``
  commands before it read (a later library's material of the same name wins);
  a face without ``usemtl``, or naming a material no library has, takes
  :data:`DEFAULT_MATERIAL` (the latter warned about once per name). The OBJ's
  own ``mtllib`` lines are not followed: the scene says which libraries apply.

From MTL keys to the Phong coefficients of docs/contract.md section 3:

========  ===========================================================
scene     from the MTL
========  ===========================================================
C         ``Kd`` (``Kd r`` alone is grey r); default 0.8 0.8 0.8;
          ``map_Kd`` replaces it with its image (docs/textures.md)
ml        1: the diffuse term is ``Kd I max(n.l, 0)``
ma        1: the ambient term is ``Kd A`` (``Ka`` is not read)
ms        the mean of ``Ks`` (default 0)
msm       0: highlights are white, ``ms`` times the light (a grey ``Ks``
          exactly)
msp       ``Ns`` (default 0)
mr        ``ms``, the scene format's own default for a material without
          ``(mr ...)``
mt        ``1 - d``; without ``d``, ``Tr`` (default 0: opaque)
mtn       ``Ni`` (default 0, which reads as 1)
========  ===========================================================

``map_Kd`` may carry options (``-s 1 1 1``, ``-o ...``, ``-clamp on``, ...):
they are read past and warned about; the rest of the line is the file name. It
is found beside the MTL file first, then as an ``Include``'s path is
(:meth:`raytracer.scene.parser.CommandReader.resolve`). Other texture maps
(``map_Ks``, ``map_Bump``, ``bump``, ``disp``, ``decal``, ``refl``, ...) are not
rendered: each key is warned about once per library. ``Ka``, ``Ke``, ``Km``,
``Tf``, ``illum`` and ``sharpness`` are read past silently; any other key is
warned about once per library. Malformed numbers are errors at their
``file:line:col``; lines before the first ``newmtl`` are warned about.

The range of each key (docs/textures.md), checked at its ``file:line:col`` as a
scene's numbers are: every number has a magnitude of at most 1e50 (the
supported range, docs/robustness.md); ``Kd`` and ``Ks`` channels are fractions
of the light, and one far outside 0..1 (below 0 or above 10) is warned about,
once per key and library; ``Ns`` must not be negative; ``d`` and ``Tr`` are in
0..1; ``Ni`` is 0 or below (read as 1) or in 0.001..1000. The others are errors.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from raytracer.core.errors import Location, SceneError
from raytracer.core.limits import (
    MAX_INCLUDE_BYTES,
    MAX_INDEX,
    MAX_MATERIALS,
    MIN_INDEX,
    check_magnitude,
)
from raytracer.io.files import FileAccess, read_regular
from raytracer.scene import model

__all__ = [
    "COMMANDS",
    "DEFAULT_COLOR",
    "DEFAULT_MATERIAL",
    "MtlMaterial",
    "parse_mtl",
    "read_mtl",
    "to_material",
]

# The colour of an MTL material without Kd, and of DEFAULT_MATERIAL.
DEFAULT_COLOR = (0.8, 0.8, 0.8)
# The material of MatMesh faces that name none a library has.
DEFAULT_MATERIAL = "MatMesh default"

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_TOKEN = re.compile(r"\S+")
_NAME_BAD = re.compile(r"[^A-Za-z0-9_]+")
# Keys read past without a word.
_SILENT = frozenset({"Ka", "Ke", "Km", "Tf", "illum", "sharpness"})
# Texture maps this renderer does not draw.
_OTHER_MAPS = frozenset(
    {"map_Ka", "map_Ks", "map_Ke", "map_Ns", "map_d", "map_Tr", "map_bump", "map_Bump"}
    | {"bump", "disp", "decal", "refl", "map_refl", "norm", "map_Pr", "map_Pm"}
)
# map_Kd options and how many values each takes (at most; -o, -s, -t take 1 to 3).
_MAP_OPTIONS = {
    "-blendu": 1,
    "-blendv": 1,
    "-bm": 1,
    "-boost": 1,
    "-cc": 1,
    "-clamp": 1,
    "-imfchan": 1,
    "-mm": 2,
    "-o": 3,
    "-s": 3,
    "-t": 3,
    "-texres": 1,
}


@dataclass(frozen=True)
class MtlMaterial:
    """One ``newmtl`` of a library, as written (None: the key was not given).

    Attributes
    ----------
    name : str
    where : Location
        Its ``newmtl`` line.
    kd, ks : tuple of 3 floats or None
    ns, d, tr, ni : float or None
    map_kd : str or None
        The ``map_Kd`` file name, as written (options removed).
    map_where : Location or None
        Where that file name is.
    """

    name: str
    where: Location
    kd: tuple[float, float, float] | None = None
    ks: tuple[float, float, float] | None = None
    ns: float | None = None
    d: float | None = None
    tr: float | None = None
    ni: float | None = None
    map_kd: str | None = None
    map_where: Location | None = None


def to_material(
    mtl: MtlMaterial, name: str, texture: Path | None = None, where: Location | None = None
) -> model.Material:
    """The scene material of an MTL material, by the table of the module notes.

    Parameters
    ----------
    mtl : MtlMaterial
    name : str
        The material's name in the scene.
    texture : Path or None
        The resolved ``map_Kd`` file.
    where : Location or None
        Where the material is defined (default: its ``newmtl`` line).

    Examples
    --------
    >>> m = to_material(MtlMaterial("brick", Location("a.mtl", 1, 1), kd=(1, .5, 0),
    ...                 ks=(.5, .5, .5), ns=30, d=.75, ni=1.5), "brick (a.mtl)")
    >>> m.color, m.ma, m.ml, m.ms, m.msp, m.msm, m.mr, m.mt, m.mtn
    ((1.0, 0.5, 0.0), 1.0, 1.0, 0.5, 30.0, 0.0, 0.5, 0.25, 1.5)
    """
    kd = mtl.kd if mtl.kd is not None else DEFAULT_COLOR
    ms = float(np.mean(mtl.ks)) if mtl.ks is not None else 0.0
    if mtl.d is not None:
        mt = 1.0 - mtl.d
    elif mtl.tr is not None:
        mt = mtl.tr
    else:
        mt = 0.0
    return model.Material(
        name=name,
        color=(float(kd[0]), float(kd[1]), float(kd[2])),
        ma=1.0,
        ml=1.0,
        ms=ms,
        msp=float(mtl.ns) if mtl.ns is not None else 0.0,
        msm=0.0,
        mr=ms,
        mt=float(mt),
        mtn=float(mtl.ni) if mtl.ni is not None else 0.0,
        where=where or mtl.where,
        texture=texture,
        texture_where=mtl.map_where if texture is not None else None,
    )


def read_mtl(
    path: str | Path, *, where: Location | None = None, limit: int = MAX_MATERIALS
) -> tuple[list[MtlMaterial], list[tuple[str, Location]]]:
    """Read a material library.

    Parameters
    ----------
    path : str or Path
    where : Location or None
        Where the file is asked for: a file that cannot be read is reported there.
    limit : int
        The most materials it may define (:data:`~raytracer.core.limits.MAX_MATERIALS`,
        less what the scene's other libraries took).

    Returns
    -------
    materials : list of MtlMaterial
        In file order.
    warnings : list of (str, Location)
        What was read past, and where.

    Raises
    ------
    SceneError
        The file cannot be read, holds a malformed number (at its location), or
        defines more than ``limit`` materials (at the first ``newmtl`` too many).
    """
    data = read_regular(path, limit=MAX_INCLUDE_BYTES, what="material library", where=where)
    # Latin-1, as for OBJ files: every byte is a character, names come through.
    return parse_mtl(data.decode("latin-1"), file=str(path), limit=limit)


def parse_mtl(
    text: str, *, file: str = "<mtl>", limit: int = MAX_MATERIALS
) -> tuple[list[MtlMaterial], list[tuple[str, Location]]]:
    r"""Parse the text of an MTL file; see :func:`read_mtl`.

    Examples
    --------
    >>> materials, warnings = parse_mtl("newmtl red\nKd 1 0 0\nNs 10\nmap_Kd red.png\n")
    >>> materials[0].kd, materials[0].ns, materials[0].map_kd, warnings
    ((1.0, 0.0, 0.0), 10.0, 'red.png', [])
    """
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    materials: list[MtlMaterial] = []
    warnings: list[tuple[str, Location]] = []
    noted: set[str] = set()
    current: dict | None = None

    def note(key: str, message: str, where: Location) -> None:
        if key not in noted:
            noted.add(key)
            warnings.append((message, where))

    def finish() -> None:
        if current is not None:
            materials.append(MtlMaterial(**current))

    for number, line in enumerate(lines, 1):
        tokens = [(m.group(), m.start() + 1) for m in _TOKEN.finditer(line.split("#", 1)[0])]
        if not tokens:
            continue
        key, col = tokens[0]
        where = Location(file, number, col)
        if key == "newmtl":
            finish()
            name = " ".join(t for t, _ in tokens[1:])
            if not name:
                raise SceneError("newmtl needs a material name", where)
            if len(materials) >= limit:  # before the file's millions are all built
                raise SceneError(_too_many(limit), where)
            current = {"name": name, "where": where}
            continue
        if current is None:
            note("before", f"{key!r} before the first newmtl: read past", where)
            continue
        values = tokens[1:]
        if key in ("Kd", "Ks"):
            current[key.lower()] = _color(values, key, where, file, number)
            far = _far_channel(current[key.lower()])
            if far is not None:
                note(
                    f"far {key}",
                    f"{key} {far:g} (material {current['name']!r}) is far outside 0..1 (a"
                    f" colour is the fraction of the light each channel passes on): pixels"
                    f" {'clip to full colour' if far > 0 else 'go dark and clip at black'}"
                    f" where it acts; other such {key} values of this library are not noted",
                    where,
                )
        elif key in ("Ns", "d", "Tr", "Ni"):
            current[key.lower()] = _scalar(values, key, where, file, number)
            _check_scalar(key, current[key.lower()], Location(file, number, values[0][1]))
        elif key == "map_Kd":
            name, name_at, options = _map_file(values, where)
            if options:
                note(
                    "map options",
                    f"map_Kd options {' '.join(options)} are not rendered: the image is used"
                    " as it is",
                    where,
                )
            current["map_kd"] = name
            current["map_where"] = Location(file, number, name_at)
        elif key in _OTHER_MAPS:
            note(key, f"{key} (a texture map other than map_Kd) is not rendered; read past", where)
        elif key not in _SILENT:
            note(key, f"unknown MTL key {key!r}; read past", where)
    finish()
    return materials, warnings


def _too_many(limit: int) -> str:
    return (
        f"too many materials: the scene's material libraries may define {MAX_MATERIALS:,} in"
        f" all, and this newmtl is one more than the {limit:,} left (docs/security.md);"
        " merge materials or split the library"
    )


def _numbers(values, key: str, where: Location, file: str, number: int) -> list[float]:
    out = []
    for text, col in values:
        if not _NUMBER.fullmatch(text):
            raise SceneError(f"bad number {text!r} in {key}", Location(file, number, col))
        value = float(text)
        if not np.isfinite(value):
            raise SceneError(f"{key} value {text} is too large", Location(file, number, col))
        check_magnitude(value, Location(file, number, col), f"{key} value")
        out.append(value)
    return out


# A colour channel beyond these is far enough out of 0..1 to be a slip (as a
# scene's coefficients: raytracer.scene.materials.COEFFICIENT_LIMIT).
_CHANNEL_LIMIT = 10.0


def _far_channel(color: tuple[float, float, float]) -> float | None:
    """The first channel far outside 0..1 (below 0 or above 10), or None."""
    return next((c for c in color if not 0.0 <= c <= _CHANNEL_LIMIT), None)


def _check_scalar(key: str, value: float, where: Location) -> None:
    """Refuse ``Ns``, ``d``, ``Tr`` or ``Ni`` outside its range (module notes)."""
    if key == "Ns" and value < 0:
        raise SceneError(f"Ns (the highlight exponent) must not be negative, got {value:g}", where)
    if key in ("d", "Tr") and not 0.0 <= value <= 1.0:
        what = "d (dissolve: 1 is opaque)" if key == "d" else "Tr (transparency: 0 is opaque)"
        raise SceneError(f"{what} must be in 0..1, got {value:g}", where)
    if key == "Ni" and value > 0 and not MIN_INDEX <= value <= MAX_INDEX:
        raise SceneError(
            f"Ni (the index of refraction) {value:g} is outside the supported"
            f" {MIN_INDEX:g}..{MAX_INDEX:g} (0 reads as 1; glass is about 1.5)",
            where,
        )


def _color(values, key, where, file, number) -> tuple[float, float, float]:
    """Read ``Kd r g b``; ``Kd r`` alone is grey r (``Kd spectral ...`` is an error)."""
    if not values:
        raise SceneError(f"{key} needs a colour ({key} r g b)", where)
    numbers = _numbers(values[:3], key, where, file, number)
    if len(numbers) == 2:
        raise SceneError(f"{key} needs one or three values, got 2", where)
    if len(numbers) == 1:
        numbers *= 3
    return (numbers[0], numbers[1], numbers[2])


def _scalar(values, key, where, file, number) -> float:
    if not values:
        raise SceneError(f"{key} needs a number", where)
    return _numbers(values[:1], key, where, file, number)[0]


def _map_file(values, where: Location) -> tuple[str, int, list[str]]:
    """The file name of a ``map_Kd`` line after its options, its column, and the options."""
    i, options = 0, []
    while i < len(values) and values[i][0] in _MAP_OPTIONS:
        option = values[i][0]
        taken = 0
        i += 1
        # -o, -s and -t take one to three numbers; the others a fixed count.
        while (
            taken < _MAP_OPTIONS[option]
            and i < len(values) - 1
            and (option not in ("-o", "-s", "-t") or _NUMBER.fullmatch(values[i][0]))
        ):
            taken += 1
            i += 1
        options.append(" ".join(v for v, _ in values[i - taken - 1 : i]))
    if i >= len(values):
        raise SceneError("map_Kd needs a file name", where)
    return " ".join(v for v, _ in values[i:]), values[i][1], options


# --------------------------------------------------------------------------------------
# The scene commands


def _pool(reader) -> dict[str, str]:
    """The MTL materials the ``Mtllib`` commands read so far: MTL name -> scene name."""
    pool = getattr(reader, "mtl_pool", None)
    if pool is None:
        pool = {}
        reader.mtl_pool = pool
        reader.mtl_files = set()
    return pool


def _file_argument(reader, node, command: str, example: str, what: str):
    """The quoted file name of ``(command "file")``, resolved, and where it is."""
    if len(node.items) < 2:
        raise SceneError(
            f'expected a file name in double quotes after {command}, e.g. "{example}"',
            node.close or node.open,
        )
    item = node.items[1]
    text = reader.file_name(item, example=example)
    if len(node.items) > 2:
        extra = node.items[2]
        where = extra.where if hasattr(extra, "where") else extra.open
        reader.warn(f'({command} "file") takes only a file name; the rest is ignored', where)
    return reader.resolve(text, item.where, what=what), item.where


def read_mtllib(reader, node) -> None:
    """``(Mtllib "file.mtl")``: add a library's materials to the scene (module notes)."""
    pool = _pool(reader)
    path, where = _file_argument(reader, node, "Mtllib", "materials.mtl", "material library")
    key = str(path.resolve()) if path.exists() else str(path)
    if key in reader.mtl_files:
        reader.warn(f"material library '{path}' is read already; this Mtllib is skipped", where)
        return
    reader.mtl_files.add(key)
    materials, notes = read_mtl(path, where=where, limit=MAX_MATERIALS - len(pool))
    for message, at in notes:
        reader.warn(message, at)
    folder = path.parent
    for mtl in materials:
        name = f"{mtl.name} ({path.name})"
        if name in reader.definitions:  # the same file name from another folder
            name = f"{mtl.name} ({path})"
        texture = None if mtl.map_kd is None else _map_path(reader, folder, mtl)
        if mtl.name in pool:
            reader.warn(
                f"material {mtl.name!r} of '{path.name}' replaces the one of the same name"
                " read before, for the MatMesh commands that follow",
                mtl.where,
            )
        reader.definitions[name] = to_material(mtl, name, texture)
        pool[mtl.name] = name


def _map_path(reader, folder: Path, mtl: MtlMaterial) -> Path:
    """A ``map_Kd`` file: beside the library, else where the scene's files are found."""
    files = getattr(reader, "files", None)
    beside = FileAccess(folder, (), safe=files is not None and files.safe)
    try:
        path = beside.resolve(mtl.map_kd, mtl.map_where, what="texture")
    except SceneError:
        # Not beside the library (or not readable there): the scene's own lookup,
        # whose error, if any, lists the folders it tried.
        return reader.resolve(mtl.map_kd, mtl.map_where, what="texture")
    if files is not None:
        files.inputs.append(path)
    return path


def _scene_name(group: str) -> str:
    """A group's name as a scene name: runs of other characters become ``_``."""
    return _NAME_BAD.sub("_", group) or "default"


def read_matmesh(reader, node) -> None:
    """``(MatMesh "file.obj")``: one mesh per group, per-face materials (module notes)."""
    from raytracer.scene.obj import read_obj  # meshes are optional work: import late

    pool = _pool(reader)
    path, where = _file_argument(reader, node, "MatMesh", "model.obj", "mesh file")
    obj = read_obj(path, where=where, texcoords=True)
    file = str(path)

    # Each usemtl name's scene material; unknown ones (and faces without) the default.
    palette = [pool.get(name) for name in obj.materials]
    for name, line, found in zip(obj.materials, obj.material_lines, palette, strict=True):
        if found is None:
            known = ", ".join(repr(n) for n in list(pool)[:8]) + (", ..." if len(pool) > 8 else "")
            known = known or "none: no Mtllib before this MatMesh"
            reader.warn(
                f"usemtl {name!r}: no material library read so far defines it (they define"
                f" {known}); its faces take the default material",
                Location(file, line, 1),
            )
    before_any = (obj.face_material < 0).any()  # faces before the first usemtl
    if None in palette or before_any:
        _define_default(reader, node.open)
    palette = [DEFAULT_MATERIAL if key is None else key for key in palette]
    if before_any:
        palette.append(DEFAULT_MATERIAL)
        face_material = np.where(obj.face_material >= 0, obj.face_material, len(palette) - 1)
        obj = replace(obj, face_material=face_material)

    groups = np.where(obj.face_group >= 0, obj.face_group, len(obj.groups))
    names = [*obj.groups, "default"]
    meshes: dict[str, list[int]] = {}  # scene name -> group indices (names may merge)
    for g in np.unique(groups):
        meshes.setdefault(_scene_name(names[g]), []).append(int(g))
    for name, members in meshes.items():
        written = ", ".join(repr(names[g]) for g in members)
        if any(names[g] != name for g in members):
            reader.warn(f"OBJ group {written} of '{path.name}' is instanced as {name!r}", where)
        previous = reader.definitions.get(name)
        if previous is not None:
            raise SceneError(
                f"OBJ group {written} of '{path.name}' defines the name {name!r}, which is"
                f" defined already (at {previous.where})",
                where,
            )
        part = obj.select(np.isin(groups, members))
        used = np.unique(part.face_material)
        _warn_untextured(reader, part, used, palette, name, where)
        reader.definitions[name] = model.Mesh(
            name=name,
            path=path,
            material=palette[int(part.face_material[0])],
            where=node.open,
            texcoords=True,
            group=names[members[0]],
            palette=tuple(palette),
            source=part,
        )


def _define_default(reader, where: Location) -> None:
    if DEFAULT_MATERIAL not in reader.definitions:
        mtl = MtlMaterial(DEFAULT_MATERIAL, where)
        reader.definitions[DEFAULT_MATERIAL] = to_material(mtl, DEFAULT_MATERIAL)


def _warn_untextured(reader, part, used, palette, name: str, where: Location) -> None:
    """Warn when faces of textured materials have no ``vt`` (they take the mean colour)."""
    textured = [int(i) for i in used if reader.definitions[palette[int(i)]].texture is not None]
    if not textured:
        return
    faces = np.isin(part.face_material, textured)
    missing = int((faces & (part.face_texcoords < 0).any(axis=1)).sum())
    if missing:
        reader.warn(
            f"{missing} triangles of group {name!r} have a textured material but no texture"
            " coordinates (vt); they take the texture's mean colour",
            where,
        )


COMMANDS: dict[str, Callable] = {"Mtllib": read_mtllib, "MatMesh": read_matmesh}

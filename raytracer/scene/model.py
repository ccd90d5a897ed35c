"""The scene model: what a ``.scd`` file says, as plain immutable data.

The parser (:mod:`raytracer.scene.parser`) produces a :class:`Scene`; the
flattener (:mod:`raytracer.world.model`) turns it into arrays. Nothing numeric happens
here beyond holding the numbers the file gave: transforms stay as lists of
``(kind, values)`` until :mod:`raytracer.scene.transforms` builds their matrices, and
every definition keeps the :class:`~raytracer.core.errors.Location` it came from so
that later errors (a singular transform, say) can still name file, line and column.

A light's kind is stored by its name in the light registry
(:mod:`raytracer.lights.registry`: ``"point"``, ``"area"``, ...), whatever
dialect's ``(type k)`` numbering the file used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from raytracer.core.errors import Location

Color = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Material:
    """A Phong material (docs/contract.md section 3).

    ``mr`` is already resolved: when the file gave none it equals ``ms``.
    ``mt`` and ``mtn`` (transmission, index of refraction) are read and kept.
    ``texture`` is the resolved image file of ``(texture "file.png")`` (or an
    MTL ``map_Kd``), whose colour replaces ``color`` at each hit
    (docs/textures.md); ``texture_where`` is where the file is named.
    """

    name: str
    color: Color
    ma: float
    ml: float
    ms: float
    msp: float
    msm: float
    mr: float
    mt: float
    mtn: float
    where: Location
    texture: Path | None = None
    texture_where: Location | None = None


@dataclass(frozen=True, slots=True)
class Sphere:
    """A sphere of ``radius`` at the origin of its own frame."""

    name: str
    radius: float
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the solid in its own space: its radius."""
        return float(self.radius)


@dataclass(frozen=True, slots=True)
class Mesh:
    """A triangle mesh read from an OBJ file (``Include``); ``path`` is resolved.

    ``corners`` holds a mesh written in the scene file itself instead, as a
    student's ``(TRI name (material m) (V x1 y1 z1 x2 y2 z2 x3 y3 z3))`` inside a
    group does: the corners of its triangles, three ``(x, y, z)`` per triangle,
    in the group's frame; ``path`` is then the scene file and no OBJ is read.

    ``texcoords``: read the OBJ's ``vt`` coordinates (its material has a
    texture). A group of an OBJ placed by ``MatMesh`` (docs/textures.md) has
    ``source``, its triangles as read (a :class:`~raytracer.scene.obj.ObjMesh`
    whose ``face_material`` indexes ``palette``, the material of each face by
    definition name), ``group``, its name in the OBJ file, and ``material``, the
    material of its first face.
    """

    name: str
    path: Path
    material: str
    where: Location
    corners: tuple[tuple[float, float, float], ...] | None = None
    texcoords: bool = False
    group: str | None = None
    palette: tuple[str, ...] = ()
    source: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Light:
    """A light, before placement; ``kind`` names its kind in the light registry.

    ``params`` are the values only its kind reads, ``((key, value), ...)`` as
    the kind's reader gave them: an area light's ``size``, the side of its square
    (0.3 unless the file gave ``(size s)``, ``(side s)`` or ``(offset h)``,
    s = 2h); a spot light's ``angularfalloff``, its cone exponent x
    (docs/contract.md sections 8 and 10).
    """

    name: str
    kind: str
    color: Color
    falloff: float
    deaddistance: float
    where: Location
    params: tuple[tuple[str, Any], ...] = ()

    def param(self, key: str, default: Any = None) -> Any:
        """The value of ``key`` in :attr:`params`, or ``default``."""
        return next((value for name, value in self.params if name == key), default)


@dataclass(frozen=True, slots=True)
class Camera:
    """A camera's viewport: corners ``(l, b, -n)`` ... ``(r, t, -n)`` in its frame."""

    name: str
    l: float  # noqa: E741 - the scene format's own name
    r: float
    b: float
    t: float
    n: float
    where: Location


@dataclass(frozen=True, slots=True)
class Transform:
    """One transform of an instance, as written.

    ``kind`` is ``"T"``, ``"S"``, ``"R"`` or ``"Xform"``; ``values`` are the numbers
    after it, already completed to their full form by the parser: three for
    ``T`` and ``S``, four (degrees, axis x, y, z) for ``R``, sixteen (row-major)
    for ``Xform``.
    """

    kind: str
    values: tuple[float, ...]
    where: Location


@dataclass(frozen=True, slots=True)
class Instance:
    """``(I name target transforms...)``: ``target`` placed by ``transforms``.

    The first transform listed is applied to the target first.
    """

    name: str
    target: str
    transforms: tuple[Transform, ...]
    where: Location


@dataclass(frozen=True, slots=True)
class Group:
    """``(G name (I ...) ...)``: a group of instances."""

    name: str
    instances: tuple[Instance, ...]
    where: Location


Definition = Material | Sphere | Mesh | Light | Camera | Group


@dataclass(frozen=True, slots=True)
class Scene:
    """A whole scene file.

    Attributes
    ----------
    path : Path
        The file it was read from (meshes are found relative to its folder).
    definitions : dict of str to Definition
        Every named definition, in file order; names are unique across kinds.
    render : str
        The name of the group to render (the last ``Render`` command wins).
    render_where : Location
        Where that ``Render`` command is.
    dialect : str
        ``"stanford"`` (``ma ml ms ...``) or ``"berkeley"`` (``ka kd ks ...``).
    time : float
        The value the expression variable ``t`` had while the file was read.
    dialect_note : str
        Why the Berkeley light numbering was chosen, as ``"file:line:col: ..."``,
        when the automatic rule chose it (the materials use ``k`` keywords) and no
        warning said so already; else empty. The command line prints it once.
    inputs : tuple of Path
        Every file the scene's names resolved to (meshes, textures, ...), in the
        order they were read: the command line refuses to write over one.
    """

    path: Path
    definitions: dict[str, Definition]
    render: str
    render_where: Location
    dialect: str = "stanford"
    time: float = 0.0
    warnings: tuple[str, ...] = field(default=())
    dialect_note: str = ""
    inputs: tuple[Path, ...] = ()

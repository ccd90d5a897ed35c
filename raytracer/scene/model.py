"""The scene model: what a ``.scd`` file says, as plain immutable data.

The parser (:mod:`raytracer.scene.parser`) produces a :class:`Scene`; the
flattener (:mod:`raytracer.world`) turns it into arrays. Nothing numeric happens
here beyond holding the numbers the file gave: transforms stay as lists of
``(kind, values)`` until :mod:`raytracer.transforms` builds their matrices, and
every definition keeps the :class:`~raytracer.errors.Location` it came from so
that later errors (a singular transform, say) can still name file, line and column.

Light kinds are stored in this project's own numbering (:class:`LightKind`),
whatever dialect the file used.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

from raytracer.errors import Location

Color = tuple[float, float, float]


class LightKind(enum.IntEnum):
    """Light types, numbered as in the Stanford dialect (``(type k)``)."""

    AMBIENT = 0
    DIRECTIONAL = 1
    POINT = 2
    AREA = 3  # a square panel sampled by points (docs/contract.md section 8)
    SPOT = 4  # the Berkeley dialect's type 2: read, warned about, not rendered yet


@dataclass(frozen=True, slots=True)
class Material:
    """A Phong material (docs/contract.md section 3).

    ``mr`` is already resolved: when the file gave none it equals ``ms``.
    ``mt`` and ``mtn`` (transmission, index of refraction) are read and kept.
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


@dataclass(frozen=True, slots=True)
class Sphere:
    """A sphere of ``radius`` at the origin of its own frame."""

    name: str
    radius: float
    material: str
    where: Location


@dataclass(frozen=True, slots=True)
class Mesh:
    """A triangle mesh read from an OBJ file (``Include``); ``path`` is resolved."""

    name: str
    path: Path
    material: str
    where: Location


@dataclass(frozen=True, slots=True)
class Light:
    """A light, before placement; ``kind`` is in this project's numbering.

    ``size`` is the side of an area light's square (0.3 unless the file gave
    ``(size s)``, ``(side s)`` or ``(offset h)``, s = 2h); other kinds ignore it.
    """

    name: str
    kind: LightKind
    color: Color
    falloff: float
    deaddistance: float
    where: Location
    size: float = 0.3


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
    """

    path: Path
    definitions: dict[str, Definition]
    render: str
    render_where: Location
    dialect: str = "stanford"
    time: float = 0.0
    warnings: tuple[str, ...] = field(default=())

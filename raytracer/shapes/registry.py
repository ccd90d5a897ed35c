"""The registry of primitive kinds: how a kind joins the scene format and the world.

A kind is registered once, with :func:`register`, as a :class:`ShapeKind`:

* its scene ``command`` (``Sphere``) and the function that reads it into a
  scene-model definition (see :class:`raytracer.scene.parser.CommandReader`);
* a ``collector``: during flattening it receives every instance of the kind's
  definitions with its world matrix, and at the end returns the kind's
  :class:`~raytracer.shapes.base.ShapeSet`.

The world is then the tuple of the non-empty sets, in the order of
:data:`BUILT_IN` (spheres, triangle meshes, then the kinds of docs/contract.md
section 9, which register themselves when their module is first imported, see
:data:`LAZY`), then kinds registered from outside the package; global primitive
ids are offsets into that tuple. Nothing else in the
renderer needs to know a kind exists: a plugin kind defined outside
``raytracer/`` renders, casts shadows and is accelerated like the built-in ones
(``tests/shapes/test_plugin_shape.py`` shows one).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import NDArray

if TYPE_CHECKING:
    from raytracer.scene.model import Instance
    from raytracer.shapes.base import ShapeSet

# Commands of the scene format that are not primitive kinds.
RESERVED_COMMANDS = frozenset({"Material", "Light", "Camera", "G", "Render"})
# The built-in kinds, in the order they number their primitives (whatever order
# their modules happen to be imported in); other kinds follow in the order they
# were registered.
BUILT_IN = (
    "sphere",
    "triangle",
    "cylinder",
    "cone",
    "lens",
    "quadric",
    "torus",
    "superquadric",
)


@dataclass(frozen=True)
class FlattenOptions:
    """Choices the flattener passes on to every kind's collector.

    Attributes
    ----------
    smooth : bool
        Shade meshes with averaged vertex normals.
    material_ids : mapping of str to int
        The material id of each material, by definition name, for kinds whose
        definitions name several (a ``MatMesh`` group's per-face materials).
    """

    smooth: bool = False
    material_ids: Mapping[str, int] = field(default_factory=dict)


class Collector(Protocol):
    """Gathers one kind's instances during a walk of the instance graph."""

    def add(self, definition: Any, matrix: NDArray, material: int, instance: Instance) -> None:
        """One instance of ``definition`` placed by the ``(4, 4)`` world ``matrix``."""
        ...

    def finish(self) -> ShapeSet:
        """Every instance added so far, as the kind's set of arrays."""
        ...


@dataclass(frozen=True)
class ShapeKind:
    """A primitive kind, as the scene reader and the flattener see it.

    Attributes
    ----------
    name : str
        Short name, used in statistics (``"sphere"``).
    command : str
        The scene command that defines one (``"Sphere"``).
    definition : type
        The scene-model class the command reads into; it has the fields ``name``,
        ``material`` (a material's name) and ``where`` (a Location).
    read : callable
        ``read(reader, node, name) -> definition``: reads one command (see
        :class:`raytracer.scene.parser.CommandReader`).
    collector : callable
        ``collector(options: FlattenOptions) -> Collector``.
    noun : str
        How messages name one (``"a sphere"``).
    """

    name: str
    command: str
    definition: type
    read: Callable[..., Any]
    collector: Callable[[FlattenOptions], Collector]
    noun: str


_KINDS: dict[str, ShapeKind] = {}

# The kinds of docs/contract.md section 9, each imported the first time a scene uses
# its command: a render that uses none of them does not pay for importing them.
LAZY = {
    "Cylinder": "raytracer.shapes.cylinder",
    "Cone": "raytracer.shapes.cone",
    "Lens": "raytracer.shapes.lens",
    "Quadric": "raytracer.shapes.quadric",
    "Torus": "raytracer.shapes.torus",
    "Superquadric": "raytracer.shapes.superquadric",
}


def register(kind: ShapeKind) -> ShapeKind:
    """Add a kind (or replace the kind of the same name); returns it.

    Raises
    ------
    ValueError
        The command is one of the format's own, or another kind's.
    """
    if kind.command in RESERVED_COMMANDS:
        raise ValueError(f"{kind.command!r} is a command of the scene format itself")
    for other in _KINDS.values():
        if other.name != kind.name and other.command == kind.command:
            raise ValueError(f"command {kind.command!r} is taken by the kind {other.name!r}")
    _KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Remove a kind registered from outside the package (a test's plugin, say)."""
    _KINDS.pop(name, None)


def kinds() -> tuple[ShapeKind, ...]:
    """Every registered kind, in registration order (the built-in ones first)."""
    import raytracer.shapes  # noqa: F401  (registers the built-in kinds)

    built_in = [_KINDS[name] for name in BUILT_IN if name in _KINDS]
    return (*built_in, *(k for k in _KINDS.values() if k.name not in BUILT_IN))


def for_command(command: str) -> ShapeKind | None:
    """The kind a scene command defines (importing its module if need be), or None."""
    if command in LAZY:
        importlib.import_module(LAZY[command])
    return next((k for k in kinds() if k.command == command), None)


def commands() -> tuple[str, ...]:
    """Every kind's scene command, registered or to be imported on first use."""
    known = tuple(k.command for k in kinds())
    return (*known, *(c for c in LAZY if c not in known))


def load_all() -> tuple[ShapeKind, ...]:
    """Import every built-in kind now (a benchmark or a listing wants them all); the kinds."""
    for module in LAZY.values():
        importlib.import_module(module)
    return kinds()


def for_definition(definition: Any) -> ShapeKind | None:
    """The kind a scene-model definition belongs to, or None (lights, groups, ...).

    A kind not yet imported can have no definitions: they are made by its reader.
    """
    return next((k for k in kinds() if isinstance(definition, k.definition)), None)

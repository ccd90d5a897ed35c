"""The registry of primitive kinds: how a kind joins the scene format and the world.

A kind is registered once, with :func:`register`, as a :class:`ShapeKind`:

* its scene ``command`` (``Sphere``) and the function that reads it into a
  scene-model definition (see :class:`raytracer.scene.parser.CommandReader`);
* a ``collector``: during flattening it receives every instance of the kind's
  definitions with its world matrix, and at the end returns the kind's
  :class:`~raytracer.shapes.base.ShapeSet`;
* its ``order``: the world is the tuple of the non-empty sets in ascending
  order (kinds of equal order in the order they were registered), and global
  primitive ids are offsets into that tuple. The built-in kinds take 0
  (spheres), 10 (triangle meshes) and 20 to 70 (the kinds of docs/contract.md
  section 9); a kind registered from outside the package takes
  :data:`PLUGIN_ORDER` unless it says otherwise.

No list here names the kinds or their order. A built-in kind is found the first
time a scene uses its command, by a naming rule: the command ``Torus`` is looked
for in the module ``raytracer.shapes.torus`` (the command in lower case), which
registers it on import (:func:`for_command`). So a render imports only the kinds
its scene uses, and a new built-in kind is one module named after its command.
The two exceptions are the format's first commands, ``Sphere`` and ``Include``,
whose definitions the scene model itself holds (``model.Sphere``,
``model.Mesh``, which a scene built in code may use without any command): their
modules, :data:`MODEL_KINDS`, are imported before the registry answers. Nothing
else in the renderer needs to know a kind exists: a plugin kind defined
outside ``raytracer/`` renders, casts shadows and is accelerated like the
built-in ones (``tests/test_plugin_shape.py`` shows one).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import NDArray

if TYPE_CHECKING:
    from raytracer.scene.model import Instance
    from raytracer.shapes.base import ShapeSet

# Commands of the scene format that are not primitive kinds.
RESERVED_COMMANDS = frozenset({"Material", "Light", "Camera", "G", "Render"})
# The order of kinds registered without one (plugins): after every built-in kind.
PLUGIN_ORDER = 100
# Where the naming rule looks for a command's kind: ``<PACKAGE>.<command lower>``.
PACKAGE = "raytracer.shapes"
# The kinds of the scene model's own definitions (Sphere, Mesh), imported on the
# registry's first answer rather than at start-up.
MODEL_KINDS = ("raytracer.shapes.sphere_set", "raytracer.shapes.mesh_set")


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
    order : int
        Where its primitives come in the world's ids (lower first; see the module notes).
    """

    name: str
    command: str
    definition: type
    read: Callable[..., Any]
    collector: Callable[[FlattenOptions], Collector]
    noun: str
    order: int = PLUGIN_ORDER


_KINDS: dict[str, ShapeKind] = {}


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
    """Every registered kind, by ``order`` (then in registration order)."""
    for module in MODEL_KINDS:
        if module not in sys.modules:
            importlib.import_module(module)
    return tuple(sorted(_KINDS.values(), key=lambda k: k.order))


def for_command(command: str) -> ShapeKind | None:
    """The kind a scene command defines, or None.

    A command no registered kind defines is looked for by the naming rule (the
    module notes): if ``raytracer.shapes.<command lower>`` exists, it is imported
    (registering its kind) and asked again.
    """
    kind = next((k for k in kinds() if k.command == command), None)
    if kind is not None or not command.isidentifier():
        return kind
    import importlib.util  # on first use: start-up does not need it

    module = f"{PACKAGE}.{command.lower()}"
    if module in sys.modules or importlib.util.find_spec(module) is None:
        return None
    importlib.import_module(module)
    return next((k for k in kinds() if k.command == command), None)


def commands() -> tuple[str, ...]:
    """Every kind's scene command, importing every built-in kind to list them all."""
    return tuple(k.command for k in load_all())


def load_all() -> tuple[ShapeKind, ...]:
    """Import every module of the package now, and return every kind.

    For an error message, a benchmark or a listing that wants every kind.
    """
    import pkgutil  # on first use: start-up does not need it

    package = importlib.import_module(PACKAGE)
    for module in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"{PACKAGE}.{module.name}")
    return kinds()


def for_definition(definition: Any) -> ShapeKind | None:
    """The kind a scene-model definition belongs to, or None (lights, groups, ...).

    A kind not yet imported can have no definitions: they are made by its reader.
    """
    return next((k for k in kinds() if isinstance(definition, k.definition)), None)

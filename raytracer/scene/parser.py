"""Read ``.scd`` files into a :class:`~raytracer.scene.model.Scene` (docs/contract.md section 1).

Reading happens in three passes, none of them recursive, so that no input can
exhaust Python's stack:

1. :func:`_build_tree` turns the tokens into a tree of parenthesised lists,
   checking that the parentheses balance.
2. :func:`_detect_dialect` looks at every ``Material`` for the Berkeley keywords
   (``ka kd ks ...``), because they change how the light types are numbered and
   lights may come before materials.
3. :class:`CommandReader` interprets the top-level commands in file order, so
   that a name can only be used after its definition. The commands of primitive
   kinds (``Sphere``, ``Include`` and any registered plugin's) are read by the
   kinds themselves (:mod:`raytracer.shapes.registry`), through the reader's
   public methods.

Errors stop the read with a :class:`~raytracer.errors.SceneError` naming file,
line and column. Warnings (unknown sub-commands, instances of undefined targets,
...) are collected into :attr:`Scene.warnings` and issued with :func:`warnings.warn`
once the whole file has been read.

Examples
--------
>>> scene = parse_scene('''
... (Material m (color 1 0 0) (ms .5))
... (Sphere s (material m))
... (G g (I s1 s (T 0 0 {-2*5})))
... (Render g)
... ''')
>>> scene.definitions["m"].mr, scene.definitions["s"].radius
(0.5, 1.0)
>>> scene.definitions["g"].instances[0].transforms[0].values
(0.0, 0.0, -10.0)
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from raytracer.errors import Location, SceneError, SceneWarning
from raytracer.scene.expressions import evaluate
from raytracer.scene.lexer import Token, TokenKind, decode, iter_tokens
from raytracer.scene.model import (
    Camera,
    Definition,
    Group,
    Instance,
    Light,
    LightKind,
    Material,
    Scene,
    Transform,
)

__all__ = ["load_scene", "parse_scene"]

_NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_NAME = re.compile(r"[A-Za-z0-9_]+")

# The format's own commands; the primitive kinds add theirs (registry.kinds()).
_OWN_COMMANDS = ("Material", "Light", "Camera", "G", "Render")


def _commands() -> tuple[str, ...]:
    from raytracer.shapes import registry

    return (*_OWN_COMMANDS[:1], *(k.command for k in registry.kinds()), *_OWN_COMMANDS[1:])


# The Berkeley material keywords and the Stanford ones they stand for.
_BERKELEY = {
    "ka": "ma",
    "kd": "ml",
    "ks": "ms",
    "ksp": "msp",
    "ksm": "msm",
    "kt": "mt",
    "ktn": "mtn",
}
_STANFORD = frozenset({"ma", "ml", "ms", "msp", "msm", "mr", "mt", "mtn"})

# (type k) in each dialect, mapped to this project's (Stanford) numbering.
_LIGHT_KINDS = {
    "stanford": {
        0: LightKind.AMBIENT,
        1: LightKind.DIRECTIONAL,
        2: LightKind.POINT,
        3: LightKind.AREA,
    },
    "berkeley": {
        0: LightKind.DIRECTIONAL,
        1: LightKind.POINT,
        2: LightKind.SPOT,
        3: LightKind.AMBIENT,
    },
}

_KIND_NAMES = {
    Material: "a material",
    Light: "a light",
    Camera: "a camera",
    Group: "a group",
}


def _noun(definition: Definition) -> str:
    """How messages name a definition: "a sphere", "a group", ..."""
    from raytracer.shapes import registry

    kind = registry.for_definition(definition)
    return kind.noun if kind is not None else _KIND_NAMES[type(definition)]


# --------------------------------------------------------------------------
# Pass 1: the tree of parenthesised lists


@dataclass(slots=True, eq=False)
class _List:
    """A parenthesised list: its items are tokens (never parentheses) and lists."""

    open: Location
    items: list[_Item] = field(default_factory=list)
    close: Location | None = None
    # Whether a top-level command keyword starts one of its sub-lists, as in
    # "(Material m (color 1 0 0)" followed by "(Sphere ...": a forgotten ')'.
    holds_command: bool = False


_Item = Token | _List


def _where(item: _Item) -> Location:
    return item.where if isinstance(item, Token) else item.open


def _describe(item: _Item) -> str:
    """Show an item as a student would recognise it in their file."""
    if isinstance(item, _List):
        return "'(' (a list in parentheses)"
    if item.kind is TokenKind.STRING:
        text = f'"{item.text}"'
    elif item.kind is TokenKind.EXPR:
        text = f"{{{item.text}}}"
    else:
        text = item.text
    if len(text) > 40:
        text = text[:37] + "..."
    return repr(text)


def _build_tree(tokens: Iterable[Token]) -> list[_List]:
    """Group tokens into the top-level commands, iteratively (any depth is fine)."""
    known = frozenset(_commands())
    commands: list[_List] = []
    stack: list[_List] = []
    for token in tokens:
        if token.kind is TokenKind.LPAREN:
            node = _List(token.where)
            if stack:
                stack[-1].items.append(node)
            else:
                commands.append(node)
            stack.append(node)
        elif token.kind is TokenKind.RPAREN:
            if not stack:
                raise SceneError("unmatched ')': no '(' is open here", token.where)
            stack.pop().close = token.where
        elif not stack:
            raise SceneError(
                f"expected '(' to start a command, got {_describe(token)}", token.where
            )
        else:
            node = stack[-1]
            nested = len(stack) > 1 and not node.items
            if nested and token.kind is TokenKind.WORD and token.text in known:
                stack[-2].holds_command = True
            node.items.append(token)
    if stack:
        # The innermost open list that swallowed a top-level command is the most
        # likely culprit; failing that, the innermost open list.
        culprit = next((node for node in reversed(stack) if node.holds_command), stack[-1])
        raise SceneError("unclosed '(' opened here", culprit.open)
    return commands


# --------------------------------------------------------------------------
# Pass 2: the dialect


def _head(node: _List) -> str | None:
    """Return the first word of a list, if it starts with one."""
    if node.items and isinstance(node.items[0], Token) and node.items[0].kind is TokenKind.WORD:
        return node.items[0].text
    return None


def _detect_dialect(commands: list[_List], warn: Callable[[str, Location], None]) -> str:
    """Return "berkeley" if any material uses a ``k`` keyword, else "stanford"."""
    first: dict[str, Location] = {}
    for command in commands:
        if _head(command) != "Material":
            continue
        for item in command.items[2:]:
            if not isinstance(item, _List):
                continue
            key = _head(item)
            family = "berkeley" if key in _BERKELEY else "stanford" if key in _STANFORD else None
            if family is not None and family not in first:
                first[family] = item.open
    if "berkeley" not in first:
        return "stanford"
    if "stanford" in first:
        later = max(first.values(), key=lambda where: (where.line, where.col))
        warn(
            "materials mix the keywords of both dialects (ma ml ms ... and ka kd ks ...);"
            " reading the file as berkeley, whose light types are 0 directional, 1 point,"
            " 2 spot, 3 ambient",
            later,
        )
    return "berkeley"


# --------------------------------------------------------------------------
# Pass 3: the commands


@dataclass(frozen=True, slots=True)
class Arity:
    """What a sub-command takes: ``low`` to ``high`` numbers, or one name.

    ``args`` names the values for messages, as in ``(color r g b)``.
    """

    args: str
    low: int
    high: int
    name: bool = False

    def usage(self, key: str) -> str:
        return f"({key} {self.args})"


_ONE = Arity("x", 1, 1)
_RGB = Arity("r g b", 3, 3)
# The (material m) sub-command every primitive kind takes.
MATERIAL = {"material": Arity("m", 1, 1, name=True)}

_MATERIAL_KEYS = {"color": _RGB, **{key: _ONE for key in sorted(_STANFORD)}}
_LIGHT_KEYS = {
    "type": Arity("k", 1, 1),
    "color": _RGB,
    "falloff": _ONE,
    "deaddistance": _ONE,
    # An area light's side, as the course file and two students' wrote it: (size s),
    # (side s), or (offset h) for a lattice of lamps h apart, s = 2h.
    "size": Arity("s", 1, 1),
    "side": Arity("s", 1, 1),
    "offset": Arity("h", 1, 1),
}
# The side of an area light that gives none (a student's default offset of 0.15).
DEFAULT_AREA_SIZE = 0.3
_CAMERA_KEYS = dict.fromkeys(("perspective", "l", "r", "b", "t", "n", "f"), _ONE)
_TRANSFORM_KEYS = {
    "T": Arity("x y z", 2, 3),
    "S": Arity("x y z", 2, 3),
    "R": Arity("deg ax ay az", 1, 4),
    "Xform": Arity("m00 m01 ... m33", 16, 16),
}
# Read by the course loader and ignored; any values are accepted.
_IGNORED_INSTANCE_KEYS = frozenset({"color", "lod"})


@dataclass(frozen=True, slots=True)
class Sub:
    """A sub-command that was read: its list, and its values with their tokens."""

    node: _List
    key: str  # as written (ka, not ma)
    values: tuple[float | str, ...]
    tokens: tuple[_Item, ...]

    @property
    def where(self) -> Location:
        """Where its first value is, for messages about it."""
        return _where(self.tokens[0]) if self.tokens else self.node.open


class CommandReader:
    """Interprets the top-level commands, in file order.

    A primitive kind's ``read(reader, node, name)`` (see
    :class:`raytracer.shapes.registry.ShapeKind`) uses these methods:
    :meth:`subcommands` to read its ``(key values...)`` lists against a table of
    :class:`Arity`, :meth:`material_ref` for its ``(material m)`` (the table
    :data:`MATERIAL`), :meth:`file_name` and :meth:`resolve` for a quoted file
    name, and :meth:`warn`. ``node.items`` are the command's items (its keyword
    and name first), ``node.open`` and ``node.close`` its parentheses' locations.
    """

    def __init__(self, folder: Path, time: float, dialect: str) -> None:
        self.folder = folder
        self.time = time
        self.dialect = dialect
        self.definitions: dict[str, Definition] = {}
        self.warnings: list[str] = []
        self.render: tuple[str, Location] | None = None

    def warn(self, message: str, where: Location) -> None:
        self.warnings.append(f"{where}: {message}")

    # Values

    def number(self, item: _Item) -> float:
        if isinstance(item, Token) and item.kind is TokenKind.EXPR:
            return evaluate(item.text, item.inner_start, time=self.time)
        if isinstance(item, Token) and item.kind is TokenKind.WORD:
            if _NUMBER.fullmatch(item.text):
                value = float(item.text)
                if not math.isfinite(value):
                    raise SceneError(f"number out of range: {item.text!r}", item.where)
                return value
        raise SceneError(f"expected a number, got {_describe(item)}", _where(item))

    def name(self, item: _Item) -> str:
        if isinstance(item, Token) and item.kind is TokenKind.WORD and _NAME.fullmatch(item.text):
            return item.text
        raise SceneError(
            f"expected a name (letters, digits and '_'), got {_describe(item)}", _where(item)
        )

    def name_at(self, node: _List, index: int, after: str) -> str:
        """Read the name at ``node.items[index]``; ``after`` is what it follows, for messages."""
        if index >= len(node.items):
            raise SceneError(f"expected a name after {after}", node.close or node.open)
        return self.name(node.items[index])

    def values(self, node: _List, key: str, arity: Arity) -> Sub:
        given = node.items[1:]
        if len(given) < arity.low:
            what = "name" if arity.name else "number"
            need = f"{arity.low}" if arity.low == arity.high else f"at least {arity.low}"
            raise SceneError(
                f"missing {what}: {arity.usage(key)} needs {need}, got {len(given)}",
                node.close or node.open,
            )
        if len(given) > arity.high:
            most = f"{arity.high}" if arity.low == arity.high else f"at most {arity.high}"
            self.warn(
                f"too many values in {arity.usage(key)}: expected {most},"
                f" got {len(given)}; extras ignored",
                _where(given[arity.high]),
            )
            given = given[: arity.high]
        read = self.name if arity.name else self.number
        return Sub(node, key, tuple(read(item) for item in given), tuple(given))

    # Sub-commands

    def sub_key(self, item: _Item, command: str) -> tuple[_List, str]:
        """Check that ``item`` is a ``(key ...)`` list; return it and its key."""
        if not isinstance(item, _List):
            raise SceneError(
                f"expected a sub-command in parentheses inside {command}, got {_describe(item)}",
                _where(item),
            )
        if not item.items:
            raise SceneError("empty parentheses: expected a sub-command", item.open)
        key = _head(item)
        if key is None:
            raise SceneError(
                f"expected a sub-command name after '(', got {_describe(item.items[0])}",
                _where(item.items[0]),
            )
        return item, key

    def subcommands(
        self,
        items: list[_Item],
        command: str,
        table: dict[str, Arity],
        aliases: dict[str, str] | None = None,
    ) -> dict[str, Sub]:
        """Read ``(key values...)`` lists; unknown keys warn, a repeated key's last use wins."""
        found: dict[str, Sub] = {}
        for item in items:
            node, written = self.sub_key(item, command)
            key = (aliases or {}).get(written, written)
            if key not in table:
                self.warn(f"unknown sub-command {written!r} in {command}; skipped", node.open)
                continue
            sub = self.values(node, written, table[key])
            if key in found:
                first = found[key].node.open
                self.warn(
                    f"repeated sub-command {written!r} in {command}"
                    f" (first at {first.line}:{first.col}); the last one wins",
                    node.open,
                )
            found[key] = sub
        return found

    def material_ref(self, subs: dict[str, Sub], owner: str, name: str, node: _List) -> str:
        """Return the name in ``(material m)``, which must be a defined material."""
        sub = subs.get("material")
        if sub is None:
            raise SceneError(f"{owner} {name!r} has no (material ...)", node.open)
        material = str(sub.values[0])
        target = self.definitions.get(material)
        if target is None:
            raise SceneError(f"undefined material {material!r}", _where(sub.tokens[0]))
        if not isinstance(target, Material):
            raise SceneError(
                f"{material!r} is {_noun(target)}, not a material",
                _where(sub.tokens[0]),
            )
        return material

    # Commands

    def command(self, node: _List) -> None:
        if not node.items:
            message = "empty command '()': expected a command such as (Sphere ...)"
            raise SceneError(message, node.open)
        keyword = _head(node)
        if keyword is None:
            raise SceneError(
                f"expected a command name after '(', got {_describe(node.items[0])}",
                _where(node.items[0]),
            )
        if keyword == "Render":
            self.read_render(node)
            return
        reader = _READERS.get(keyword)
        if reader is None:
            from raytracer.shapes import registry

            kind = registry.for_command(keyword)
            if kind is not None:
                reader = kind.read
        if reader is None:
            commands = _commands()
            hint = next((c for c in commands if c.lower() == keyword.lower()), None)
            extra = f" (did you mean {hint!r}? commands are case-sensitive)" if hint else ""
            raise SceneError(
                f"unknown command {keyword!r}{extra}; the commands are {', '.join(commands)}",
                node.items[0].where,
            )
        name = self.name_at(node, 1, f"{keyword!r}")
        previous = self.definitions.get(name)
        if previous is not None:
            raise SceneError(
                f"duplicate name {name!r} (first defined at {previous.where})",
                _where(node.items[1]),
            )
        self.definitions[name] = reader(self, node, name)

    def read_material(self, node: _List, name: str) -> Material:
        subs = self.subcommands(node.items[2:], "Material", _MATERIAL_KEYS, _BERKELEY)

        def get(key: str, default: float) -> float:
            return float(subs[key].values[0]) if key in subs else default

        if "msp" in subs and get("msp", 0.0) < 0.0:
            sub = subs["msp"]
            raise SceneError(f"{sub.key} must not be negative", _where(sub.tokens[0]))
        color = subs["color"].values if "color" in subs else (0.0, 0.0, 0.0)
        ms = get("ms", 0.0)
        return Material(
            name=name,
            color=(float(color[0]), float(color[1]), float(color[2])),
            ma=get("ma", 0.0),
            ml=get("ml", 0.0),
            ms=ms,
            msp=get("msp", 0.0),
            msm=get("msm", 0.0),
            # The course framework derived the mirror coefficient from ms.
            mr=get("mr", ms),
            mt=get("mt", 0.0),
            mtn=get("mtn", 0.0),
            where=node.open,
        )

    def read_light(self, node: _List, name: str) -> Light:
        subs = self.subcommands(node.items[2:], "Light", _LIGHT_KEYS)
        kind = _LIGHT_KINDS[self.dialect][0]
        if "type" in subs:
            number = float(subs["type"].values[0])
            if number not in (0.0, 1.0, 2.0, 3.0):
                raise SceneError(
                    f"unknown light type {number:g} (expected 0, 1, 2 or 3)",
                    _where(subs["type"].tokens[0]),
                )
            # SPOT (the Berkeley dialect's 2) is kept as read: what it contributes
            # is the renderer's decision.
            kind = _LIGHT_KINDS[self.dialect][int(number)]
        color = subs["color"].values if "color" in subs else (0.0, 0.0, 0.0)
        deaddistance = 0.1
        if "deaddistance" in subs:
            deaddistance = float(subs["deaddistance"].values[0])
            if deaddistance < 0.0:
                raise SceneError(
                    "deaddistance must not be negative", _where(subs["deaddistance"].tokens[0])
                )
        return Light(
            name=name,
            kind=kind,
            color=(float(color[0]), float(color[1]), float(color[2])),
            falloff=float(subs["falloff"].values[0]) if "falloff" in subs else 0.0,
            deaddistance=deaddistance,
            where=node.open,
            size=self.area_size(subs, name),
        )

    def area_size(self, subs: dict[str, Sub], name: str) -> float:
        """The side of an area light from ``(size s)``, ``(side s)`` or ``(offset h)``."""
        given = [(key, subs[key]) for key in ("size", "side", "offset") if key in subs]
        if not given:
            return DEFAULT_AREA_SIZE
        if len(given) > 1:
            keys = " and ".join(f"({key} ...)" for key, _ in given)
            self.warn(
                f"light {name!r} gives {keys}; ({given[0][0]} ...) is used", given[1][1].node.open
            )
        key, sub = given[0]
        value = float(sub.values[0])
        if value < 0:
            raise SceneError(f"({key} ...) must not be negative", sub.where)
        return 2.0 * value if key == "offset" else value

    def read_camera(self, node: _List, name: str) -> Camera:
        subs = self.subcommands(node.items[2:], "Camera", _CAMERA_KEYS)
        defaults = {"l": -0.33, "r": 0.33, "b": -0.33, "t": 0.33, "n": -1.0}
        # (perspective p) and (f x) are checked above but have no effect.
        values = {
            key: float(subs[key].values[0]) if key in subs else default
            for key, default in defaults.items()
        }
        return Camera(name=name, where=node.open, **values)

    def file_name(self, item: _Item, *, example: str) -> str:
        """The text of a quoted file name such as ``"mesh.obj"`` (``example``)."""
        if not (isinstance(item, Token) and item.kind is TokenKind.STRING):
            raise SceneError(
                f'expected a file name in double quotes, e.g. "{example}", got {_describe(item)}',
                _where(item),
            )
        if not item.text.strip():
            raise SceneError("empty file name", item.where)
        return item.text

    def resolve(self, text: str) -> Path:
        """Resolve a file name against the scene's folder, falling back on the cwd."""
        beside = self.folder / text
        if not _is_file(beside) and _is_file(Path(text)):
            # The course ran its loader from the folder holding the meshes.
            return Path(text)
        # When neither exists the mesh reader reports the missing file later.
        return beside

    def read_group(self, node: _List, name: str) -> Group:
        instances: list[Instance] = []
        for item in node.items[2:]:
            sub, key = self.sub_key(item, "G")
            if key != "I":
                self.warn(f"unknown sub-command {key!r} in G; skipped", sub.open)
                continue
            instance = self.read_instance(sub, name)
            if instance is not None:
                instances.append(instance)
        return Group(name=name, instances=tuple(instances), where=node.open)

    def read_instance(self, node: _List, group: str) -> Instance | None:
        """Read ``(I inst target transforms...)``; None when the target is undefined."""
        inst = self.name_at(node, 1, "'I' (the instance's name)")
        target = self.name_at(node, 2, f"the instance name {inst!r} (what it places)")
        transforms: list[Transform] = []
        for item in node.items[3:]:
            sub, key = self.sub_key(item, "I")
            if key in _IGNORED_INSTANCE_KEYS:
                continue
            if key not in _TRANSFORM_KEYS:
                self.warn(f"unknown sub-command {key!r} in I; skipped", sub.open)
                continue
            transforms.append(self.read_transform(self.values(sub, key, _TRANSFORM_KEYS[key])))
        where = _where(node.items[2])
        definition = self.definitions.get(target)
        if definition is None:
            # Everything must be defined before use, so this also covers a group
            # defined later and a group placing itself.
            self.warn(f"instance {inst!r} of undefined {target!r}; skipped", where)
            return None
        if isinstance(definition, Material):
            raise SceneError(
                f"{target!r} is a material; an instance places a sphere, mesh, light,"
                " camera or group",
                where,
            )
        return Instance(name=inst, target=target, transforms=tuple(transforms), where=node.open)

    def read_transform(self, sub: Sub) -> Transform:
        values = tuple(float(v) for v in sub.values)
        if sub.key in ("T", "S") and len(values) == 2:
            values = (*values, 0.0 if sub.key == "T" else 1.0)
        elif sub.key == "R":
            if len(values) in (2, 3):
                self.warn(
                    "(R deg ax ay az) needs all three axis components;"
                    " rotating about the z axis (0, 0, 1)",
                    sub.node.open,
                )
            if len(values) < 4:
                values = (values[0], 0.0, 0.0, 1.0)
            elif values[1:] == (0.0, 0.0, 0.0):
                raise SceneError("rotation axis is zero", sub.node.open)
        return Transform(kind=sub.key, values=values, where=sub.node.open)

    def read_render(self, node: _List) -> None:
        name = self.name_at(node, 1, "'Render' (the group to render)")
        if len(node.items) > 2:
            self.warn(
                f"too many values in (Render name): expected 1, got {len(node.items) - 1};"
                " extras ignored",
                _where(node.items[2]),
            )
        definition = self.definitions.get(name)
        where = _where(node.items[1])
        if definition is None:
            raise SceneError(f"undefined group {name!r}", where)
        if not isinstance(definition, Group):
            raise SceneError(f"{name!r} is {_noun(definition)}, not a group (G ...)", where)
        self.render = (name, node.open)


_READERS: dict[str, Callable[[CommandReader, _List, str], Definition]] = {
    "Material": CommandReader.read_material,
    "Light": CommandReader.read_light,
    "Camera": CommandReader.read_camera,
    "G": CommandReader.read_group,
}


# --------------------------------------------------------------------------
# Entry points


def _is_file(path: Path) -> bool:
    """Whether ``path`` is a file; False, not an exception, for unusable paths."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        # Path.is_file raises for e.g. a name too long for the file system.
        return False


def _end_of_file(text: str, file: str) -> Location:
    """Column 1 of the last line (a final line break does not start a new line)."""
    breaks = len(re.findall(r"\r\n|\r|\n", text))
    ends_with_break = text.endswith(("\n", "\r"))
    line = max(1, breaks if ends_with_break else breaks + 1)
    return Location(file, line, 1)


def _parse(text: str, path: str | Path, time: float) -> Scene:
    file = str(path)
    time = float(time)
    if not math.isfinite(time):
        raise ValueError(f"time must be finite, got {time}")
    commands = _build_tree(iter_tokens(text, file))
    pending: list[str] = []

    def warn(message: str, where: Location) -> None:
        pending.append(f"{where}: {message}")

    dialect = _detect_dialect(commands, warn)
    reader = CommandReader(Path(path).parent, time, dialect)
    reader.warnings.extend(pending)
    for command in commands:
        reader.command(command)
    if reader.render is None:
        raise SceneError(
            "no Render command: end the file with (Render name) naming the group to render",
            _end_of_file(text, file),
        )
    render, render_where = reader.render
    return Scene(
        path=Path(path),
        definitions=reader.definitions,
        render=render,
        render_where=render_where,
        dialect=dialect,
        time=time,
        warnings=tuple(reader.warnings),
    )


def parse_scene(text: str, *, path: str | Path = "<string>", time: float = 0.0) -> Scene:
    """Read a scene from its text.

    Parameters
    ----------
    text : str
        The contents of a ``.scd`` file.
    path : str or Path
        The file name to report in errors and warnings; meshes (``Include``) are
        found relative to its folder.
    time : float
        The value of the expression variable ``t``.

    Returns
    -------
    Scene
        The scene; its ``warnings`` hold every warning as ``"file:line:col: message"``.

    Raises
    ------
    SceneError
        For the first error in the file, with its location.

    Warns
    -----
    SceneWarning
        Each warning of the scene, once the whole file has been read.

    Examples
    --------
    >>> scene = parse_scene("(G g) (Render g)", path="empty.scd")
    >>> scene.render, str(scene.render_where)
    ('g', 'empty.scd:1:7')
    """
    scene = _parse(text, path, time)
    for message in scene.warnings:
        warnings.warn(message, SceneWarning, stacklevel=2)
    return scene


def load_scene(path: str | Path, *, time: float = 0.0) -> Scene:
    """Read a scene file.

    Parameters
    ----------
    path : str or Path
        The ``.scd`` file; it must be UTF-8 text (CRLF or LF line breaks).
    time : float
        The value of the expression variable ``t``.

    Returns
    -------
    Scene
        The scene, as :func:`parse_scene` reads it.

    Raises
    ------
    SceneError
        If the file cannot be read (without a location) or holds an error.

    Warns
    -----
    SceneWarning
        Each warning of the scene, once the whole file has been read.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        reason = error.strerror or str(error)
        raise SceneError(f"cannot read scene file {str(path)!r}: {reason}") from None
    scene = _parse(decode(data), path, time)
    for message in scene.warnings:
        warnings.warn(message, SceneWarning, stacklevel=2)
    return scene

"""Read ``.scd`` files into a :class:`~raytracer.scene.model.Scene` (docs/contract.md section 1).

Reading happens in three passes, none of them recursive, so that no input can
exhaust Python's stack:

1. :func:`_build_tree` turns the tokens into a tree of parenthesised lists,
   checking that the parentheses balance.
2. :func:`_detect_dialect` looks at every ``Material`` for the Berkeley keywords
   (``ka kd ks ...``), because they change how the light types are numbered and
   lights may come before materials.
3. :class:`CommandReader` interprets the top-level commands in file order, so
   that a name can only be used after its definition. This module holds its
   generic part (sub-commands, numbers, names, file names, warnings); each
   command is read by a function ``read(reader, node, name)`` (no name for
   ``Render``, ``Mtllib``, ``MatMesh``) through the reader's public methods:
   ``Material`` in :mod:`raytracer.scene.materials`; ``Light``,
   ``Camera``, ``G`` (with its instances, transforms and ``TRI``) and
   ``Render`` in :mod:`raytracer.scene.commands`; ``Mtllib`` and ``MatMesh``
   in :mod:`raytracer.scene.mtl`; the commands of primitive kinds (``Sphere``,
   ``Include`` and any registered plugin's) by the kinds themselves
   (:mod:`raytracer.shapes.registry`).

Errors stop the read with a :class:`~raytracer.core.errors.SceneError` naming file,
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

import functools
import math
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.core.limits import MAX_MAGNITUDE, MAX_SCENE_BYTES, check_magnitude
from raytracer.core.settings import SceneOptions
from raytracer.io.files import FileAccess, read_regular
from raytracer.scene import light_names, two_d
from raytracer.scene.expressions import evaluate
from raytracer.scene.lexer import Token, TokenKind, decode, iter_tokens
from raytracer.scene.model import (
    Camera,
    Definition,
    Group,
    Light,
    Material,
    Scene,
)
from raytracer.scene.syntax import Arity, Sub
from raytracer.scene.syntax import Item as _Item
from raytracer.scene.syntax import Node as _List
from raytracer.scene.syntax import where as _where

__all__ = ["load_scene", "parse_scene"]

_NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_NAME = re.compile(r"[A-Za-z0-9_]+")

# The format's own commands; the primitive kinds add theirs (registry.commands()).
_OWN_COMMANDS = ("Material", "Light", "Camera", "G", "Render", "Mtllib", "MatMesh")


def _commands() -> tuple[str, ...]:
    from raytracer.shapes import registry

    return (*_OWN_COMMANDS[:1], *registry.commands(), *_OWN_COMMANDS[1:])


def _is_command(word: str) -> bool:
    """Whether a word is a top-level command (a kind's found by the registry's naming rule)."""
    from raytracer.shapes import registry

    return word in _OWN_COMMANDS or registry.for_command(word) is not None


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
    known = functools.cache(_is_command)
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
            if nested and token.kind is TokenKind.WORD and known(token.text):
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


DIALECTS = ("auto", "stanford", "berkeley")
# How --dialect stanford would read the light types instead, for the messages.
_OVERRIDE = (
    "--dialect stanford (dialect='stanford') reads the types as 0 ambient, 1 directional,"
    " 2 point, 3 area"
)


def _light_type(command: _List) -> list[tuple[str, float, Location]]:
    """``[(name, k, where)]`` of a ``(Light name (type k) ...)`` with a plain number k."""
    if len(command.items) < 2 or not isinstance(command.items[1], Token):
        return []
    for item in command.items[2:]:
        if isinstance(item, _List) and _head(item) == "type" and len(item.items) == 2:
            value = item.items[1]
            try:
                return [(command.items[1].text, float(value.text), value.where)]
            except (AttributeError, ValueError):
                return []
    return []


# Berkeley files of the earlier raycaster assignment had no reflections, but mr
# defaults to ks (as ms): they come out mirror-like unless bounces are off.
_RAYCASTER = (
    "a file written for the raycaster assignment, which had no reflections, renders as"
    " meant with --depth 0 (mr defaults to ks)"
)


def _detect_dialect(
    commands: list[_List], warn: Callable[[str, Location], None]
) -> tuple[str, str]:
    """The dialect by the rule (any ``k`` keyword in a material: "berkeley"), and a note.

    The note says why the Berkeley numbering was chosen and how to override it,
    ``"file:line:col: ..."`` at the first ``k`` keyword; it is empty for
    "stanford", and when the materials mix both dialects' keywords (then a
    warning says so instead).
    """
    first: dict[str, tuple[Location, str]] = {}
    lights: list[tuple[str, float, Location]] = []  # (name, type, where), for light_names
    for command in commands:
        if _head(command) == "Light":
            lights.extend(_light_type(command))
        if _head(command) != "Material":
            continue
        for item in command.items[2:]:
            if not isinstance(item, _List):
                continue
            key = _head(item)
            family = "berkeley" if key in _BERKELEY else "stanford" if key in _STANFORD else None
            if family is not None and family not in first:
                first[family] = (item.open, key)
    if "berkeley" not in first:
        found = light_names.contradiction(lights, "stanford")
        if found is not None:
            warn(*found)
        return "stanford", ""
    if "stanford" in first:
        later = max((where for where, _ in first.values()), key=lambda w: (w.line, w.col))
        warn(
            "materials mix the keywords of both dialects (ma ml ms ... and ka kd ks ...);"
            " reading the file as berkeley, whose light types are 0 directional, 1 point,"
            f" 2 spot, 3 ambient; {_OVERRIDE}",
            later,
        )
        return "berkeley", ""
    where, key = first["berkeley"]
    found = light_names.contradiction(lights, "berkeley")
    if found is not None:  # the names say the numbering is wrong: a warning instead
        warn(*found)
        return "berkeley", ""
    note = (
        f"{where}: reading (type k) of lights in the Berkeley numbering (0 directional,"
        " 1 point, 2 spot, 3 ambient), the rule for files whose materials use the Berkeley"
        f" keywords ka kd ks ... (here {key!r}); {_OVERRIDE}; {_RAYCASTER}"
    )
    return "berkeley", note


# --------------------------------------------------------------------------
# Pass 3: the commands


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

    def __init__(
        self, folder: Path, time: float, dialect: str, *, skip_unknown: bool = False
    ) -> None:
        self.folder = folder
        self.time = time
        self.dialect = dialect
        # Unknown top-level commands: skipped with a warning, not an error.
        self.skip_unknown = skip_unknown
        self.definitions: dict[str, Definition] = {}
        self.warnings: list[str] = []
        self.render: tuple[str, Location] | None = None
        # Unrendered features already warned about (once per file each).
        self.noted: set[str] = set()
        # Where names of files are looked up, and how they are checked.
        self.files = FileAccess(folder)
        # Where the last quoted file name was read: resolve() reports there.
        self.file_where: Location | None = None

    def warn(self, message: str, where: Location) -> None:
        self.warnings.append(f"{where}: {message}")

    # Values

    def number(self, item: _Item, *, bounded: bool = True) -> float:
        """A number or ``{expression}``; with ``bounded``, one in the supported range.

        The range is :data:`raytracer.core.limits.MAX_MAGNITUDE` (docs/robustness.md).
        """
        if isinstance(item, Token) and item.kind is TokenKind.EXPR:
            value = evaluate(item.text, item.inner_start, time=self.time)
        elif (
            isinstance(item, Token) and item.kind is TokenKind.WORD and _NUMBER.fullmatch(item.text)
        ):
            value = float(item.text)
            if not math.isfinite(value):
                raise SceneError(f"number out of range: {item.text!r}", item.where)
        else:
            raise SceneError(f"expected a number, got {_describe(item)}", _where(item))
        if bounded and not -MAX_MAGNITUDE <= value <= MAX_MAGNITUDE:
            check_magnitude(value, _where(item))  # raises, saying where
        return value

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
        if not arity.bounded:

            def read(item: _Item) -> float:
                return self.number(item, bounded=False)

        if arity.file:

            def read(item: _Item) -> str:
                return self.file_name(item, example=arity.args.strip('"'))

        if arity.malformed is not None:

            def read(item: _Item) -> float:
                return self.lenient_number(item, key, arity)

        return Sub(node, key, tuple(read(item) for item in given), tuple(given))

    def lenient_number(self, item: _Item, key: str, arity: Arity) -> float:
        """A number, or ``arity.malformed`` with a warning for a word that is none."""
        if isinstance(item, Token) and item.kind is TokenKind.WORD:
            if not _NUMBER.fullmatch(item.text):
                self.warn(
                    f"malformed value {_describe(item)} in {arity.usage(key)}: expected a"
                    f" number; read as {arity.malformed:g}",
                    item.where,
                )
                return float(arity.malformed)
        return self.number(item)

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
                # ml then md, say: name the first as written, they look unrelated.
                was = found[key].key
                written_as = f" as {was!r}" if was != written else ""
                self.warn(
                    f"repeated sub-command {written!r} in {command}"
                    f" (first at {first.line}:{first.col}{written_as}); the last one wins",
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
            from raytracer.scene.commands import read_render

            read_render(self, node)
            return
        if keyword in ("Mtllib", "MatMesh"):
            # Commands without a name of their own (docs/textures.md).
            from raytracer.scene import mtl

            mtl.COMMANDS[keyword](self, node)
            return
        reader = _readers().get(keyword)
        if reader is None:
            from raytracer.shapes import registry

            kind = registry.for_command(keyword)
            if kind is not None:
                reader = kind.read
        if reader is None:
            commands = _commands()
            hint = next((c for c in commands if c.lower() == keyword.lower()), None)
            extra = f" (did you mean {hint!r}? commands are case-sensitive)" if hint else ""
            if self.skip_unknown:
                self.warn(
                    f"unknown command {keyword!r}{extra}; skipped with all it holds"
                    " (--skip-unknown)",
                    node.items[0].where,
                )
                return
            raise SceneError(
                f"unknown command {keyword!r}{extra}; the commands are {', '.join(commands)};"
                " --skip-unknown (skip_unknown=True) renders the rest without it",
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

    def file_name(self, item: _Item, *, example: str) -> str:
        """The text of a quoted file name such as ``"mesh.obj"`` (``example``)."""
        if not (isinstance(item, Token) and item.kind is TokenKind.STRING):
            raise SceneError(
                f'expected a file name in double quotes, e.g. "{example}", got {_describe(item)}',
                _where(item),
            )
        if not item.text.strip():
            raise SceneError("empty file name", item.where)
        self.file_where = item.where
        return item.text

    def resolve(
        self,
        text: str,
        where: Location | None = None,
        *,
        what: str = "file",
        first: Path | None = None,
    ) -> Path:
        """The file a quoted name in the scene means: the one place names become paths.

        Looked up in the scene's folder, then in each ``--include-path`` folder
        (:class:`raytracer.io.files.FileAccess`, :attr:`files`); it must be a regular
        file within the size limit (and, with ``--safe``, inside those folders).

        Parameters
        ----------
        text : str
            The name, as :meth:`file_name` read it.
        where : Location or None
            Where the name is written; by default where :meth:`file_name` last
            read one.
        what : str
            How messages name the file ("mesh file", "texture", ...).
        first : Path or None
            A folder to look in before the others (the folder of an MTL file for
            the textures it names).

        Raises
        ------
        SceneError
            At ``where``: found in no folder (the message lists those tried), not
            a regular file, too large, or outside what ``--safe`` allows.
        """
        return self.files.resolve(text, where or self.file_where, what=what, first=first)


@functools.cache
def _readers() -> dict[str, Callable[[CommandReader, _List, str], Definition]]:
    """The readers of the format's own named commands, ``read(reader, node, name)``.

    Imported on first use: their modules import this one.
    """
    from raytracer.scene import commands, materials

    return {
        "Material": materials.read_material,
        "Light": commands.read_light,
        "Camera": commands.read_camera,
        "G": commands.read_group,
    }


# --------------------------------------------------------------------------
# Entry points


def _end_of_file(text: str, file: str) -> Location:
    """Column 1 of the last line (a final line break does not start a new line)."""
    breaks = len(re.findall(r"\r\n|\r|\n", text))
    ends_with_break = text.endswith(("\n", "\r"))
    line = max(1, breaks if ends_with_break else breaks + 1)
    return Location(file, line, 1)


def _parse(
    text: str,
    path: str | Path,
    time: float,
    dialect: str = "auto",
    skip_unknown: bool = False,
    files: FileAccess | None = None,
) -> Scene:
    file = str(path)
    time = float(time)
    if not math.isfinite(time):
        raise ValueError(f"time must be finite, got {time}")
    if dialect not in DIALECTS:
        raise ValueError(f"dialect must be one of {', '.join(DIALECTS)}, got {dialect!r}")
    commands = _build_tree(iter_tokens(text, file))
    flat = two_d.looks_2d(commands)
    if flat is not None:  # before any command is read: the first error says so
        raise SceneError(two_d.MESSAGE, flat)
    pending: list[str] = []

    def warn(message: str, where: Location) -> None:
        pending.append(f"{where}: {message}")

    note = ""
    if dialect == "auto":
        dialect, note = _detect_dialect(commands, warn)
    reader = CommandReader(Path(path).parent, time, dialect, skip_unknown=skip_unknown)
    if files is not None:
        reader.files = files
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
        dialect_note=note,
        inputs=tuple(reader.files.inputs),
    )


def parse_scene(
    text: str,
    options: SceneOptions | None = None,
    *,
    path: str | Path = "<string>",
    time: float = 0.0,
    dialect: str = "auto",
    skip_unknown: bool = False,
    include_path: Sequence[str | Path] = (),
    safe: bool = False,
) -> Scene:
    """Read a scene from its text.

    Parameters
    ----------
    text : str
        The contents of a ``.scd`` file.
    options : SceneOptions or None
        The reading options as one value (:class:`raytracer.SceneOptions`); when
        given, its fields replace the keyword arguments below.
    path : str or Path
        The file name to report in errors and warnings; meshes (``Include``) are
        found relative to its folder.
    time : float
        The value of the expression variable ``t``.
    dialect : {"auto", "stanford", "berkeley"}
        How ``(type k)`` numbers lights: "stanford" 0 ambient, 1 directional,
        2 point, 3 area; "berkeley" 0 directional, 1 point, 2 spot, 3 ambient;
        "auto" (default) Berkeley where the materials use the ``k`` keywords
        (``ka kd ks ...``), and ``Scene.dialect_note`` then says so. Both
        dialects' material keywords are read either way.
    skip_unknown : bool
        Skip unknown top-level commands with a warning each, instead of stopping
        at the first with an error.
    include_path : sequence of str or Path
        Folders where the files the scene names (meshes, textures) are looked
        for after the scene's own folder, in order (``--include-path``).
    safe : bool
        Read only regular files inside the scene's folder and ``include_path``
        (no absolute names, no ``..``, no links out of them; docs/security.md).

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
    if options is not None:  # the options as one value: its fields win
        time, dialect, skip_unknown = options.time, options.dialect, options.skip_unknown
        include_path, safe = options.include_path, options.safe
    files = FileAccess(Path(path).parent, tuple(map(Path, include_path)), safe)
    scene = _parse(text, path, time, dialect, skip_unknown, files)
    for message in scene.warnings:
        warnings.warn(message, SceneWarning, stacklevel=2)
    return scene


def load_scene(
    path: str | Path,
    options: SceneOptions | None = None,
    *,
    time: float = 0.0,
    dialect: str = "auto",
    skip_unknown: bool = False,
    include_path: Sequence[str | Path] = (),
    safe: bool = False,
) -> Scene:
    """Read a scene file.

    Parameters
    ----------
    path : str or Path
        The ``.scd`` file; it must be a regular file of UTF-8 text (CRLF or LF
        line breaks), of at most :data:`raytracer.core.limits.MAX_SCENE_BYTES`.
    options : SceneOptions or None
        The reading options as one value; when given, its fields replace the
        keyword arguments below.
    time : float
        The value of the expression variable ``t``.
    dialect : {"auto", "stanford", "berkeley"}
        The light numbering, as in :func:`parse_scene`.
    skip_unknown : bool
        Skip unknown top-level commands with a warning each (see :func:`parse_scene`).
    include_path : sequence of str or Path
        More folders for the files the scene names (see :func:`parse_scene`).
    safe : bool
        Read only files inside the allowed folders (see :func:`parse_scene`).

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
    if options is not None:  # the options as one value: its fields win
        time, dialect, skip_unknown = options.time, options.dialect, options.skip_unknown
        include_path, safe = options.include_path, options.safe
    data = read_regular(path, limit=MAX_SCENE_BYTES, what="scene file")
    files = FileAccess(Path(path).parent, tuple(map(Path, include_path)), safe)
    scene = _parse(decode(data), path, time, dialect, skip_unknown, files)
    for message in scene.warnings:
        warnings.warn(message, SceneWarning, stacklevel=2)
    return scene

"""The reader toolkit every command uses: the tree's lists and the sub-command tables.

A scene file is read in three passes (:mod:`raytracer.scene.parser`); the third
interprets each top-level list with a command's reader. What those readers
share, the format's own commands (:mod:`raytracer.scene.commands`,
:mod:`raytracer.scene.materials`) and the primitive kinds
(:mod:`raytracer.shapes`) alike, lives here, below the parser, so a kind can
read its command without importing the parser:

* :class:`Node`, a parenthesised list of the tree, and :data:`Item`, what it holds;
* :class:`Arity`, what a sub-command takes, with the common tables :data:`ONE`,
  :data:`RGB` and :data:`MATERIAL`;
* :class:`Sub`, a sub-command as read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from raytracer.core.errors import Location
from raytracer.scene.lexer import Token

__all__ = ["MATERIAL", "ONE", "RGB", "Arity", "Item", "Node", "Sub", "where"]


@dataclass(slots=True, eq=False)
class Node:
    """A parenthesised list: its items are tokens (never parentheses) and lists."""

    open: Location
    items: list[Item] = field(default_factory=list)
    close: Location | None = None
    # Whether a top-level command keyword starts one of its sub-lists, as in
    # "(Material m (color 1 0 0)" followed by "(Sphere ...": a forgotten ')'.
    holds_command: bool = False


Item = Token | Node


def where(item: Item) -> Location:
    """Where a token or a list starts."""
    return item.where if isinstance(item, Token) else item.open


@dataclass(frozen=True, slots=True)
class Arity:
    """What a sub-command takes: ``low`` to ``high`` numbers, or one name.

    ``args`` names the values for messages, as in ``(color r g b)``.
    """

    args: str
    low: int
    high: int
    name: bool = False
    # A value that is no number at all (a lone '.') warns and reads as this,
    # instead of being an error; None: an error.
    malformed: float | None = None
    # One quoted file name, as in (texture "file.png"), instead of numbers.
    file: bool = False
    # Numbers must lie in the supported range (raytracer.core.limits); False for the
    # values of (R deg ax ay az), whose matrix is bounded whatever they are.
    bounded: bool = True

    def usage(self, key: str) -> str:
        """How the sub-command is written, for messages: ``(color r g b)``."""
        return f"({key} {self.args})"


ONE = Arity("x", 1, 1)
RGB = Arity("r g b", 3, 3)
# The (material m) sub-command every primitive kind takes.
MATERIAL = {"material": Arity("m", 1, 1, name=True)}


@dataclass(frozen=True, slots=True)
class Sub:
    """A sub-command that was read: its list, and its values with their tokens."""

    node: Node
    key: str  # as written (ka, not ma)
    values: tuple[float | str, ...]
    tokens: tuple[Item, ...]

    @property
    def where(self) -> Location:
        """Where its first value is, for messages about it."""
        return where(self.tokens[0]) if self.tokens else self.node.open

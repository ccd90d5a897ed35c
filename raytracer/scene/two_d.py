"""Files of the Berkeley 2D scene-graph assignment, told apart from 3D scenes.

That assignment's scene files look like this format (groups, instances,
``(T x y)``, ``(S x y)``) but draw flat polygons whose vertices have two
coordinates, with no camera. Read as 3D scenes they fail on whatever comes
first (a polygon command, a missing material, no camera), which tells the
student nothing. :func:`looks_2d` recognises them before any command is read,
so that the first error says what the file is: a 2D scene, and this renderer
renders 3D ones.

It works on the parser's tree by duck typing: a list has ``items`` (and
``open``, its location), a token has ``kind`` and ``text``.
"""

from __future__ import annotations

from typing import Any

from raytracer.core.errors import Location

__all__ = ["MESSAGE", "looks_2d"]

# Command names of 2D drawings (lower case); none is a command of this format.
FLAT_COMMANDS = frozenset(
    {"polygon", "poly", "polyline", "line", "circle", "rect", "rectangle", "square", "point2d"}
)
# A command holding this many two-number lists (vertices (x y)) is a 2D shape.
MIN_VERTICES = 2

MESSAGE = (
    "this file looks like a 2D scene (a polygon whose vertices have two coordinates, and"
    " no Camera): this renderer renders 3D scenes (spheres, meshes and the other"
    " primitives of docs/contract.md, seen by a Camera), so it cannot draw it"
)


def _head(node: Any) -> str | None:
    items = getattr(node, "items", None)
    if items and getattr(items[0], "text", None) is not None and not hasattr(items[0], "items"):
        return items[0].text
    return None


def _is_number(item: Any) -> bool:
    if hasattr(item, "items"):
        return False
    try:
        float(item.text)
    except (AttributeError, ValueError):
        return False
    return True


def _pairs(node: Any) -> int:
    """How many of a list's sub-lists are ``(x y)``: exactly two plain numbers."""
    return sum(
        1
        for item in node.items
        if hasattr(item, "items") and len(item.items) == 2 and all(map(_is_number, item.items))
    )


def looks_2d(commands: list[Any]) -> Location | None:
    """Where a file shows it is a 2D scene, or None.

    A file is taken for one when it has no ``Camera`` command and some top-level
    command is a 2D drawing: named like one (``Polygon``, ``Circle``, ...) or
    holding two or more vertex lists of two numbers ``(x y)``, directly or in a
    sub-command such as ``(vertices (0 0) (1 0) (1 1))``.

    Examples
    --------
    >>> from raytracer.scene.parser import parse_scene
    >>> parse_scene("(Polygon sq (0 0) (1 0) (1 1)) (G g (I s sq)) (Render g)", path="h.scd")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    raytracer.core.errors.SceneError: h.scd:1:1: this file looks like a 2D scene (a polygon ...
    """
    if any(_head(command) == "Camera" for command in commands):
        return None
    for command in commands:
        head = _head(command)
        if head is None:
            continue
        lists = [command, *(item for item in command.items if hasattr(item, "items"))]
        if head.lower() in FLAT_COMMANDS or any(_pairs(node) >= MIN_VERTICES for node in lists):
            return command.open
    return None

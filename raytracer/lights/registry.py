"""The registry of light kinds: how a kind joins the scene format and the world.

A kind is registered once, with :func:`register`, as a :class:`LightKind`:

* its ``(type k)`` number in each dialect (docs/contract.md section 1: the
  Stanford files number 0 ambient, 1 directional, 2 point, 3 area; the
  Berkeley ones 0 directional, 1 point, 2 spot, 3 ambient), and none in a
  dialect that does not have it;
* the ``(Light ...)`` sub-commands it reads beyond the ones every light has
  (``type``, ``color``, ``falloff``, ``deaddistance``), and its reader of them,
  whose values the scene model keeps in :attr:`raytracer.scene.model.Light.params`;
* a ``collector``: during flattening it receives every instance of a light of
  the kind with its world matrix, and at the end returns the kind's light set
  (:class:`raytracer.lights.base.LightArrays`).

Kinds are kept in registration order, which is the order the integrator adds
their light in: the built-in ones (:data:`raytracer.lights.BUILT_IN`: ambient,
directional, point, spot, area; imported on first use) first, then kinds
registered from outside the package. Nothing else in the renderer names a
kind: ``tests/test_plugin_light.py`` registers a segment light from outside and
renders it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import NDArray

if TYPE_CHECKING:
    from raytracer.lights.base import LightArrays
    from raytracer.scene.model import Instance, Light
    from raytracer.scene.parser import CommandReader
    from raytracer.scene.syntax import Arity, Sub

DIALECTS = ("stanford", "berkeley")


class LightCollector(Protocol):
    """Gathers one kind's light instances during a walk of the instance graph."""

    def add(self, light: Light, matrix: NDArray, instance: Instance) -> None:
        """One instance of ``light`` placed by the ``(4, 4)`` world ``matrix``."""
        ...

    def finish(self) -> LightArrays:
        """Every instance added so far, as the kind's light set."""
        ...


# read(reader, subs, name) -> the kind's values, in the order Light.params keeps them.
Reader = Callable[["CommandReader", "dict[str, Sub]", str], "tuple[tuple[str, Any], ...]"]
# stray(reader, subs, name, kind): the kind's sub-commands given to a light of `kind`.
Stray = Callable[["CommandReader", "dict[str, Sub]", str, str], None]


def _no_params(reader: CommandReader, subs: dict[str, Sub], name: str) -> tuple:
    return ()


@dataclass(frozen=True)
class LightKind:
    """A light kind, as the scene reader and the flattener see it.

    Attributes
    ----------
    name : str
        Short name, used in the scene model, statistics and messages (``"point"``).
    types : mapping of str to int
        Its ``(type k)`` in each dialect that has it (``{"stanford": 2, "berkeley": 1}``).
    collector : callable
        ``collector() -> LightCollector``.
    keys : mapping of str to Arity
        The sub-commands only this kind reads.
    read : callable
        ``read(reader, subs, name) -> params``: its values from the sub-commands,
        as ``((key, value), ...)``.
    stray : callable or None
        ``stray(reader, subs, name, kind)``: what its sub-commands do on a light of
        another kind (warn, check); None: nothing.
    """

    name: str
    types: Mapping[str, int]
    collector: Callable[[], LightCollector]
    keys: Mapping[str, Arity] = field(default_factory=dict)
    read: Reader = _no_params
    stray: Stray | None = None


_KINDS: dict[str, LightKind] = {}
_LOADED = False


def register(kind: LightKind) -> LightKind:
    """Add a kind (or replace the kind of the same name); returns it.

    The built-in kinds are registered first, so that they keep their place ahead
    of any other kind.

    Raises
    ------
    ValueError
        A dialect it names is unknown, or its type number is another kind's there.
    """
    _load_built_in()
    return _add(kind)


def _add(kind: LightKind) -> LightKind:
    for dialect, number in kind.types.items():
        if dialect not in DIALECTS:
            raise ValueError(f"unknown dialect {dialect!r} (expected one of {DIALECTS})")
        for other in _KINDS.values():
            if other.name != kind.name and other.types.get(dialect) == number:
                raise ValueError(
                    f"(type {number}) of the {dialect} dialect is taken by the kind {other.name!r}"
                )
    _KINDS[kind.name] = kind
    return kind


def _load_built_in() -> None:
    """Register the built-in kinds, once (imported on first use: start-up stays light)."""
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    from raytracer.lights import built_in_kinds

    for kind in built_in_kinds():
        _add(kind)


def unregister(name: str) -> None:
    """Remove a kind registered from outside the package (a test's plugin, say)."""
    _KINDS.pop(name, None)


def kinds() -> tuple[LightKind, ...]:
    """Every registered kind, in registration order (the built-in ones first)."""
    _load_built_in()
    return tuple(_KINDS.values())


def names() -> tuple[str, ...]:
    """The names of :func:`kinds`, in the same order."""
    return tuple(kind.name for kind in kinds())


def numbering(dialect: str) -> dict[int, LightKind]:
    """``(type k)`` to kind in a dialect, by increasing ``k``."""
    table = {kind.types[dialect]: kind for kind in kinds() if dialect in kind.types}
    return dict(sorted(table.items()))


def keys() -> dict[str, Arity]:
    """Every kind's own sub-commands, for reading any ``(Light ...)``."""
    out: dict[str, Arity] = {}
    for kind in kinds():
        out.update(kind.keys)
    return out

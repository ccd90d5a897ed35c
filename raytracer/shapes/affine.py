"""One base for the affine kinds: a canonical solid under one affine map per primitive.

Spheres (as ellipsoids), cylinders, cones, lenses, quadrics, tori and
superquadrics are each a solid defined once in its own object space and placed
by an affine map ``x -> L x + c`` per primitive (the instance's matrix times the
definition's own frame). What they share lives here, once:

* the scene command: a kind declares its sub-commands with their defaults
  (:class:`Param`) and a ``check`` for their ranges, and :meth:`AffineKind.read`
  reads the command into the kind's definition (one frozen dataclass);
* the flattener: :class:`AffineCollector` keeps every instance's ``(3, 4)`` map
  and the kind's per-primitive values (:meth:`AffineKind.prepare`, worked out
  once per definition) and builds the kind's :class:`AffineSet`;
* the world's arrays: :class:`AffineSet`, subclassed by each kind with its
  per-primitive fields (declared once, with :func:`column` metadata);
* the form rays use: :class:`AffineShapes`, which keeps the maps component-major,
  ``(3, 4, P)``, so gathering those of N rays' primitives is twelve 1-D takes,
  and hands the kind's :class:`AffineKernel` the gathered maps and per-primitive
  columns, and the rays carried into the primitives' frames once
  (:class:`ObjectRays`). Only the kernel knows the solid's math.

A new affine kind is then one module: its definition, its :class:`AffineSet`
subclass, its :class:`AffineKernel` and one :func:`register` call (with a kernel
module beside it if the math is long). ``tests/test_plugin_shape.py`` shows one
from outside the package.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from typing import Any, ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core import vecmath
from raytracer.core.errors import Location
from raytracer.scene.syntax import MATERIAL, Arity, Sub
from raytracer.shapes import registry
from raytracer.shapes.base import Surface, affine_inverses, box_extent, box_spheres, cast_floats

__all__ = [
    "AffineCollector",
    "AffineKernel",
    "AffineKind",
    "AffineSet",
    "AffineShapes",
    "Given",
    "ObjectRays",
    "Param",
    "column",
    "register",
    "shape_kind",
]

Columns = Mapping[str, NDArray]


# --------------------------------------------------------------------------------------
# The kernel: a kind's math in its object space


class ObjectRays:
    """Rays and the maps into their primitives' frames; the mapped rays made once, on demand.

    Attributes
    ----------
    object_from_world : (P, 1, 3, 4) or (M, 3, 4) float
        The maps, in the kernel's precision.
    origins, directions : (3, N) or (3, M) float
        The world-space rays, as given (a ``(3, 1)`` origin is shared by every ray).
    dtype : dtype
        The world rays' dtype: that of the distances and surfaces a kernel returns.
    """

    def __init__(self, object_from_world, origins, directions, precision=None) -> None:
        if precision is not None:
            object_from_world = np.asarray(object_from_world, dtype=precision)
        self.object_from_world = object_from_world
        self.origins = origins
        self.directions = directions
        self.precision = precision

    @functools.cached_property
    def dtype(self) -> np.dtype:
        """The world rays' dtype."""
        return np.result_type(self.origins, self.directions)

    def _world(self, v: NDArray) -> NDArray:
        return v if self.precision is None else np.asarray(v, dtype=self.precision)

    @functools.cached_property
    def o(self) -> list[NDArray]:
        """The origins in object space, three rows (:func:`~raytracer.core.vecmath.affine_rows`)."""
        return vecmath.affine_rows(
            self.object_from_world, self._world(self.origins), translate=True
        )

    @functools.cached_property
    def d(self) -> list[NDArray]:
        """The directions in object space, three rows (not unit length)."""
        return vecmath.affine_rows(
            self.object_from_world, self._world(self.directions), translate=False
        )


class AffineKernel(abc.ABC):
    """What a kind computes in its object space; one instance per kind (or variant).

    The base carries the rays into the primitives' frames (:class:`ObjectRays`);
    the kernel solves them there, and maps its hit points and normals back with
    the maps it is given. Columns are per-primitive arrays with the primitive axis
    last, ``(P,)`` or ``(K, P)``; the base hands the kernel those of the primitives
    in play, gathered as the maps are (``(..., P, 1)`` against every ray, ``(..., M)``
    per pair).

    Attributes
    ----------
    chunk_elements : int
        See :class:`~raytracer.shapes.base.Shape`.
    exact_spheres : bool
        See :class:`~raytracer.shapes.base.Shape` (False for every affine kind).
    precision : dtype or None
        The dtype the kernel solves in (the rays are mapped in it); None for the
        world's own.
    """

    chunk_elements: ClassVar[int] = 1 << 14
    exact_spheres: ClassVar[bool] = False
    precision: ClassVar[DTypeLike | None] = None

    @abc.abstractmethod
    def intersect(self, rays: ObjectRays, columns: Columns, t_min, t_max) -> NDArray:
        """Hit distances of rays on primitives.

        ``rays.object_from_world`` is ``(P, 1, 3, 4)`` against ``(3, N)`` rays for
        every primitive against every ray (result ``(P, N)``), or ``(M, 3, 4)``
        against ``(3, M)`` for M pairs (result ``(M,)``); ``inf`` where a ray misses.
        """

    @abc.abstractmethod
    def surface(self, rays: ObjectRays, world_from_object: NDArray, columns: Columns, t) -> Surface:
        """Hit points, normals and bands of N rays, given the ``(N, 3, 4)`` maps of their hits."""

    @abc.abstractmethod
    def bounds(self, world_from_object: NDArray, columns: Columns) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``, of primitives under ``(P, 3, 4)`` maps."""

    def bounding_spheres(
        self, world_from_object: NDArray, columns: Columns
    ) -> tuple[NDArray, NDArray]:
        """``(3, P)`` centres and ``(P,)`` radii of spheres holding the primitives: their boxes'."""
        return box_spheres(*self.bounds(world_from_object, columns))

    def derived(self, world_from_object: NDArray, object_from_world: NDArray) -> dict[str, NDArray]:
        """Columns worked out from the ``(P, 3, 4)`` maps once per shape (none by default)."""
        return {}


# --------------------------------------------------------------------------------------
# The form rays use


def _gathered(cm: NDArray, prims) -> NDArray:
    """``(N, 3, 4)`` views of the component-major ``(3, 4, P)`` maps of primitives ``prims``."""
    return cm.take(prims, axis=2).transpose(2, 0, 1)


@dataclass(frozen=True)
class AffineShapes:
    """Primitives of one affine kind (and variant) in the form ray queries use.

    Attributes
    ----------
    kernel : AffineKernel
    ids : (P,) intp
        Global primitive ids.
    world_cm, object_cm : (3, 4, P) float
        ``world_from_object`` and ``object_from_world``, component-major.
    material : (P,) intp
    columns : mapping of str to (..., P) arrays
        The kernel's per-primitive parameters, primitive axis last.
    convex : bool or (P,) bool
        See :class:`~raytracer.shapes.base.Shape`.
    """

    kernel: AffineKernel
    ids: NDArray
    world_cm: NDArray
    object_cm: NDArray
    material: NDArray
    columns: Columns = field(default_factory=dict)
    convex: bool | NDArray = True
    # The kernel's derived columns (AffineKernel.derived), worked out once here.
    derived: Columns = field(init=False)

    def __post_init__(self) -> None:
        maps = self.world_cm.transpose(2, 0, 1), self.object_cm.transpose(2, 0, 1)
        derived = {k: np.ascontiguousarray(v) for k, v in self.kernel.derived(*maps).items()}
        object.__setattr__(self, "derived", derived)

    @classmethod
    def of(
        cls, kernel, ids, world_from_object, object_from_world, material, columns=None, convex=True
    ) -> AffineShapes:
        """From ``(P, 3, 4)`` maps."""
        return cls(
            kernel,
            ids,
            np.ascontiguousarray(world_from_object.transpose(1, 2, 0)),
            np.ascontiguousarray(object_from_world.transpose(1, 2, 0)),
            material,
            dict(columns or {}),
            convex,
        )

    def __getattr__(self, name: str) -> NDArray:
        # A kind's columns read as attributes (``shape.k``), for tests and studies.
        if name in ("columns", "derived") or name.startswith("__"):
            raise AttributeError(name)
        for table in (self.columns, self.derived):
            if name in table:
                return table[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute or column {name!r}")

    @property
    def chunk_elements(self) -> int:
        """The kernel's chunk size."""
        return self.kernel.chunk_elements

    @property
    def exact_spheres(self) -> bool:
        """False: the bounding spheres are not the primitives."""
        return self.kernel.exact_spheres

    def _columns(self, pick) -> dict[str, NDArray]:
        return {k: pick(v) for table in (self.columns, self.derived) for k, v in table.items()}

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``."""
        return self.kernel.bounds(self.world_cm.transpose(2, 0, 1), self.columns)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """``(3, P)`` centres and ``(P,)`` radii of spheres holding the primitives."""
        return self.kernel.bounding_spheres(self.world_cm.transpose(2, 0, 1), self.columns)

    def _rays(self, maps: NDArray, origins, directions) -> ObjectRays:
        return ObjectRays(maps, origins, directions, self.kernel.precision)

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every primitive."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        columns = self._columns(lambda v: v[..., :, None])
        return self.kernel.intersect(self._rays(maps, origins, directions), columns, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (primitive, ray) pairs."""
        rays = self._rays(_gathered(self.object_cm, prims), origins, directions)
        columns = self._columns(lambda v: v.take(prims, axis=-1))
        return self.kernel.intersect(rays, columns, t_min, t_max)

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the primitive each hit."""
        rays = self._rays(_gathered(self.object_cm, prims), origins, directions)
        columns = self._columns(lambda v: v.take(prims, axis=-1))
        return self.kernel.surface(rays, _gathered(self.world_cm, prims), columns, t)

    def select(self, which: NDArray) -> AffineShapes:
        """The primitives at local indices ``which`` as a set of their own."""
        convex = self.convex if isinstance(self.convex, bool) else self.convex[which]
        return type(self)(
            self.kernel,
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.material[which],
            {k: v.take(which, axis=-1) for k, v in self.columns.items()},
            convex,
        )


# --------------------------------------------------------------------------------------
# The world's arrays


def column(*shape: int, dtype: DTypeLike = np.float64) -> dict[str, Any]:
    """The metadata of a per-primitive field of an :class:`AffineSet`, ``(P, *shape)`` of ``dtype``.

    Examples
    --------
    ``k: NDArray = field(metadata=column())``, ``box: NDArray = field(metadata=column(6))``.
    """
    return {"column": (shape, np.dtype(dtype))}


@dataclass(frozen=True)
class AffineSet:
    """Every instance of one affine kind in a world; a kind subclasses it.

    The subclass adds its per-primitive fields, each declared as
    ``field(metadata=column(...))``, and sets ``kind``, ``kernel`` and (for a named
    class in reprs and tests) ``shape_type``; it may override :meth:`columns` (the
    form its kernel wants them in), :meth:`convexity`, :meth:`shapes` (to split its
    primitives) and :meth:`smallest_feature`.

    Attributes
    ----------
    world_from_object : (P, 3, 4) float
        Top rows of the map of the canonical solid to each instance.
    object_from_world : (P, 3, 4) float
        Their inverses (top rows).
    material : (P,) intp
        Material id of each primitive.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    material: NDArray
    kind: ClassVar[str] = "affine"
    kernel: ClassVar[AffineKernel]
    shape_type: ClassVar[type[AffineShapes]] = AffineShapes

    @classmethod
    def column_fields(cls) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        """The per-primitive fields: name to ``(trailing shape, dtype)``."""
        return {
            f.name: f.metadata["column"] for f in dataclasses.fields(cls) if "column" in f.metadata
        }

    @property
    def count(self) -> int:
        """Number of primitives."""
        return len(self.material)

    def columns(self) -> dict[str, NDArray]:
        """The kernel's per-primitive parameters, primitive axis last (by default the fields)."""
        return {name: getattr(self, name).T for name in self.column_fields()}

    def convexity(self) -> bool | NDArray:
        """Whether each primitive is convex (see :class:`~raytracer.shapes.base.Shape`)."""
        return True

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes ``(lo, hi)``, each ``(P, 3)``."""
        return self.kernel.bounds(self.world_from_object, self.columns())

    def astype(self, dtype: DTypeLike) -> AffineSet:
        """The same primitives in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any primitive's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The smallest semi-axis of any primitive's map."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        return float(np.linalg.svd(linear, compute_uv=False)[:, -1].min(initial=np.inf))

    def shapes(self, first_id: int) -> list:
        """One :class:`AffineShapes` with global ids ``first_id + i``."""
        ids = first_id + np.arange(self.count)
        return [
            self.shape_type.of(
                self.kernel,
                ids,
                self.world_from_object,
                self.object_from_world,
                self.material,
                self.columns(),
                self.convexity(),
            )
        ]


# --------------------------------------------------------------------------------------
# The scene command


@dataclass(frozen=True)
class Param:
    """One sub-command of a kind's command, ``(radius r)``: its values' names and default.

    ``label`` names the values (``"x y z"``: three); one value reads as a float,
    several as a tuple of floats.
    """

    label: str
    default: float | tuple[float, ...]

    @property
    def arity(self) -> int:
        """How many values the sub-command takes."""
        return len(self.label.split())


@dataclass(frozen=True)
class Given:
    """One command as read, for a kind's range checks.

    Attributes
    ----------
    values : dict
        Each sub-command's value(s), the default where it was not given.
    subs : mapping of str to Sub
        The sub-commands given.
    command : Location
        Where the command opens.
    name : str
        The definition's name.
    reader : CommandReader
    """

    values: dict[str, Any]
    subs: Mapping[str, Sub]
    command: Location
    name: str
    reader: Any

    def given(self, key: str) -> bool:
        """Whether the sub-command ``key`` was given."""
        return key in self.subs

    def where(self, *keys: str) -> Location:
        """Where the first of ``keys`` given is, else where the command opens."""
        return next((self.subs[k].where for k in keys if k in self.subs), self.command)

    def value_where(self, key: str, i: int) -> Location:
        """Where value ``i`` of the given sub-command ``key`` is (the sub-command's if unknown)."""
        sub = self.subs[key]
        return getattr(sub.tokens[i], "where", sub.where)

    def warn(self, message: str, where: Location) -> None:
        """A located warning."""
        self.reader.warn(message, where)


@dataclass(frozen=True)
class AffineKind:
    """An affine kind's declaration: its command, its arrays, its placement.

    Attributes
    ----------
    name : str
        Short name (``"lens"``), the set's ``kind``.
    command : str
        The scene command (``"Lens"``).
    noun : str
        How messages name one (``"a lens"``).
    definition : type
        The frozen dataclass the command reads into: ``name``, the fields ``check``
        returns, ``material`` and ``where``.
    params : mapping of str to Param
        The sub-commands besides ``(material m)``.
    set_type : type
        The kind's :class:`AffineSet`.
    prepare : callable
        ``prepare(definition) -> (frame, row)``: the ``(4, 4)`` map of the canonical
        solid onto the definition (None for none) and the definition's value of each
        column field of ``set_type``; called once per definition.
    check : callable or None
        ``check(given: Given) -> dict``: raises a located SceneError (or warns) for
        values out of range, and returns the definition's fields; None takes the
        values as they are.
    order : int
        Where the kind's primitive ids come in the world (lower first); see
        :mod:`raytracer.shapes.registry`.
    """

    name: str
    command: str
    noun: str
    definition: type
    params: Mapping[str, Param]
    set_type: type
    prepare: Callable[[Any], tuple[NDArray | None, Mapping[str, Any]]]
    check: Callable[[Given], dict[str, Any]] | None = None
    order: int = registry.PLUGIN_ORDER

    def read(self, reader, node, name: str) -> Any:
        """Read one command into the kind's definition (see :class:`Given`)."""
        table = {key: Arity(p.label, p.arity, p.arity) for key, p in self.params.items()}
        subs = reader.subcommands(node.items[2:], self.command, {**table, **MATERIAL})
        values: dict[str, Any] = {}
        for key, p in self.params.items():
            if key not in subs:
                values[key] = p.default
            elif p.arity == 1:
                values[key] = float(subs[key].values[0])
            else:
                values[key] = tuple(float(v) for v in subs[key].values)
        given = Given(values, subs, node.open, name, reader)
        fields = values if self.check is None else self.check(given)
        material = reader.material_ref(subs, self.noun.split(" ", 1)[-1], name, node)
        return self.definition(name=name, **fields, material=material, where=node.open)


# --------------------------------------------------------------------------------------
# The flattener and the registration


class AffineCollector:
    """Instances of one affine kind in world order, as maps and per-primitive values."""

    def __init__(self, kind: AffineKind, options: registry.FlattenOptions) -> None:
        self.kind = kind
        self.fields = kind.set_type.column_fields()
        self.world: list[NDArray] = []
        self.rows: dict[str, list] = {name: [] for name in self.fields}
        self.material: list[int] = []
        self.prepared: dict[int, tuple[NDArray | None, Mapping[str, Any]]] = {}

    def add(self, definition: Any, matrix: NDArray, material: int, instance) -> None:
        """One instance of ``definition`` placed by the ``(4, 4)`` world ``matrix``."""
        key = id(definition)  # definitions live as long as the scene being flattened
        if key not in self.prepared:
            self.prepared[key] = self.kind.prepare(definition)
        frame, row = self.prepared[key]
        if frame is None:
            self.world.append(np.array(matrix[:3], dtype=np.float64))
        else:
            self.world.append(matrix[:3] @ frame)
        for name in self.fields:
            self.rows[name].append(row[name])
        self.material.append(material)

    def finish(self) -> AffineSet:
        """Every instance added so far."""
        world = np.array(self.world, dtype=np.float64).reshape(-1, 3, 4)
        inverse = affine_inverses(world) if len(world) else world.copy()
        columns = {
            name: np.array(self.rows[name], dtype=dtype).reshape(-1, *shape)
            for name, (shape, dtype) in self.fields.items()
        }
        material = np.array(self.material, dtype=np.intp)
        return self.kind.set_type(world, inverse, material, **columns)


def shape_kind(kind: AffineKind) -> registry.ShapeKind:
    """The registry's :class:`~raytracer.shapes.registry.ShapeKind` of an affine kind."""
    if kind.set_type.kind != kind.name:
        raise ValueError(f"{kind.set_type.__name__}.kind is not {kind.name!r}")
    return registry.ShapeKind(
        name=kind.name,
        command=kind.command,
        definition=kind.definition,
        read=kind.read,
        collector=partial(AffineCollector, kind),
        noun=kind.noun,
        order=kind.order,
    )


def register(kind: AffineKind) -> registry.ShapeKind:
    """Register an affine kind with the shape registry; returns its :class:`ShapeKind`."""
    return registry.register(shape_kind(kind))

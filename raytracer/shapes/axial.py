"""What the ``Cylinder`` and ``Cone`` kinds share: solids about a segment, folded to one frame.

Both commands (docs/contract.md section 9) name a radius r and a segment from
``bottom`` to ``top`` (height ``h = |top - bottom|``, unit axis ``a``). The
definition's frame ``F`` maps the canonical solid of the kind onto it,

    F (x, y, z) = bottom + r x e1 + r y e2 + h z a,

with ``e1, e2, a`` a right-handed orthonormal basis (:func:`frame`), and an
instance's matrix M places it, so every primitive is the canonical solid under
the affine map ``W = M F`` (as a sphere is the unit sphere under ``M S(r)``).
The kernel (:mod:`.axial_kernel`) only ever sees the canonical solid, in object
space.

Here: the frame, the world's arrays (:class:`AxialSet`, subclassed by each kind
with its name and profile), the form rays use (:class:`AxialShapes`: closed and
open primitives are two shapes, so the kernel never branches on it per
primitive), the shared reader of the two commands and the collector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import SceneError
from raytracer.shapes import registry
from raytracer.shapes.axial_kernel import (
    Profile,
    end_disc_bounds,
    intersect,
    inverse_mismatch,
    press_roots,
    surface,
)
from raytracer.shapes.base import Surface, affine_inverses, box_extent, box_spheres, cast_floats
from raytracer.shapes.ranges import check_length

__all__ = [
    "AxialCollector",
    "AxialSet",
    "AxialShapes",
    "Profile",
    "end_disc_bounds",
    "frame",
    "press_roots",
    "read_axial",
]

# A definition whose radius and height differ by more than this factor is a
# needle or a pancake: its frame is as good as singular (the flattener's bar).
_MAX_ASPECT = 1.0 / (64 * np.finfo(np.float64).eps / 2)


# --------------------------------------------------------------------------------------
# The frame of a definition


def frame(bottom, top, radius: float) -> NDArray:
    """The ``(4, 4)`` map of the canonical solid onto a definition's segment and radius.

    Parameters
    ----------
    bottom, top : (3,) float
        The segment's ends (different points).
    radius : float
        Positive.

    Returns
    -------
    (4, 4) float64
        Columns ``r e1``, ``r e2``, ``top - bottom``, ``bottom``: the canonical
        ``z`` runs from bottom (0) to top (1), and ``e1, e2, a`` is right-handed.

    Examples
    --------
    >>> frame((0, 0, 0), (0, 2, 0), 3.0)[:3].round(12).tolist()
    [[0.0, -3.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0], [-3.0, 0.0, 0.0, 0.0]]
    """
    bottom, top = np.asarray(bottom, float), np.asarray(top, float)
    axis = top - bottom
    a = axis / np.linalg.norm(axis)
    # e1: across the axis, from the coordinate axis least parallel to it (a
    # deterministic choice, so one definition always gets the same frame).
    e1 = np.cross(a, np.eye(3)[np.argmin(np.abs(a))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = radius * e1, radius * e2, axis, bottom
    return m


# --------------------------------------------------------------------------------------
# The world's arrays and the form rays use


@dataclass(frozen=True)
class AxialSet:
    """Every instance of one axial kind: the canonical solid under ``(P, 3, 4)`` maps.

    A kind subclasses it with its ``kind`` name and ``profile``.

    Attributes
    ----------
    world_from_object : (P, 3, 4) float
        Top rows of ``M F``: the canonical solid to the instance.
    object_from_world : (P, 3, 4) float
        Its inverse (top rows).
    material : (P,) intp
        Material id of each primitive.
    open : (P,) bool
        Whether each one is open (no caps).
    """

    world_from_object: NDArray
    object_from_world: NDArray
    material: NDArray
    open: NDArray
    kind: ClassVar[str] = "axial"
    profile: ClassVar[Any] = None

    @property
    def count(self) -> int:
        """Number of primitives."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes ``(lo, hi)``, each ``(P, 3)``: see :func:`end_disc_bounds`."""
        return end_disc_bounds(self.world_from_object, self.profile.top_radius)

    def astype(self, dtype: DTypeLike) -> AxialSet:
        """The same primitives in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any primitive's box."""
        return box_extent(*self.bounds())

    def smallest_feature(self) -> float:
        """The smallest semi-axis of any primitive's frame (radius or height, as placed)."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        return float(np.linalg.svd(linear, compute_uv=False)[:, -1].min(initial=np.inf))

    def shapes(self, first_id: int) -> list:
        """Closed and open primitives as two shapes, with global ids ``first_id + i``."""
        ids = first_id + np.arange(self.count)
        out = []
        for closed, which in ((True, ~self.open), (False, self.open)):
            if which.any():
                out.append(
                    AxialShapes.of(
                        self.profile,
                        closed,
                        ids[which],
                        self.world_from_object[which],
                        self.object_from_world[which],
                        self.material[which],
                    )
                )
        return out


@dataclass(frozen=True)
class AxialShapes:
    """Canonical solids of one kind, all closed or all open, for ray queries.

    The maps are stored component-major, ``(3, 4, P)``, as :class:`Ellipsoids`
    stores them, so that gathering the maps of N rays' primitives is twelve 1-D
    takes.
    """

    ids: NDArray
    world_cm: NDArray  # (3, 4, P) world_from_object
    object_cm: NDArray  # (3, 4, P) object_from_world
    material: NDArray
    profile: Any
    closed: bool
    # (3, 4, P): inverse_mismatch of each primitive's maps, worked out once here.
    mismatch_cm: NDArray = field(init=False)
    chunk_elements: ClassVar[int] = 1 << 14
    exact_spheres: ClassVar[bool] = False
    # Convex even when open: a line meets the side at most twice, and a shadow ray
    # leaving the outside of the side outwards never comes back to it (from the
    # inside of an open one the hit is not "outside", so it is not left out).
    convex: ClassVar[bool] = True

    def __post_init__(self) -> None:
        mismatch = inverse_mismatch(
            self.world_cm.transpose(2, 0, 1), self.object_cm.transpose(2, 0, 1)
        )
        object.__setattr__(self, "mismatch_cm", np.ascontiguousarray(mismatch.transpose(1, 2, 0)))

    @classmethod
    def of(cls, profile, closed, ids, world_from_object, object_from_world, material):
        """From ``(P, 3, 4)`` maps."""
        return cls(
            ids,
            np.ascontiguousarray(world_from_object.transpose(1, 2, 0)),
            np.ascontiguousarray(object_from_world.transpose(1, 2, 0)),
            material,
            profile,
            closed,
        )

    def _maps(self, cm: NDArray, prims) -> NDArray:
        return cm.take(prims, axis=2).transpose(2, 0, 1)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(P, 3)``."""
        return end_disc_bounds(self.world_cm.transpose(2, 0, 1), self.profile.top_radius)

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the boxes: ``(3, P)`` centres, ``(P,)`` radii."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(P, N)`` of N rays on every primitive."""
        maps = self.object_cm.transpose(2, 0, 1)[:, None]  # (P, 1, 3, 4)
        return intersect(self.profile, self.closed, maps, origins, directions, t_min, t_max)

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (primitive, ray) pairs."""
        maps = self._maps(self.object_cm, prims)
        return intersect(self.profile, self.closed, maps, origins, directions, t_min, t_max)

    def select(self, which: NDArray) -> AxialShapes:
        """The primitives at local indices ``which`` as a set of their own."""
        return AxialShapes(
            self.ids[which],
            self.world_cm.take(which, axis=2),
            self.object_cm.take(which, axis=2),
            self.material[which],
            self.profile,
            self.closed,
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the primitive each hit."""
        return surface(
            self.profile,
            self.closed,
            self._maps(self.world_cm, prims),
            self._maps(self.object_cm, prims),
            origins,
            directions,
            t,
            self._maps(self.mismatch_cm, prims),
        )


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_axial(reader, node, name: str, command: str, definition: type) -> Any:
    """Read ``(Command name (radius r) (top x y z) (bottom x y z) (material m) (open k))``.

    Defaults (docs/contract.md section 9): radius 1, bottom ``(0, 0, 0)``, top
    ``(0, 1, 0)``, closed. ``definition`` is the kind's frozen dataclass, built
    with the fields ``name, radius, bottom, top, open, material, where``.

    Raises
    ------
    SceneError
        A radius that is not positive, a top equal to the bottom, a radius or
        height below the supported size (:mod:`raytracer.shapes.ranges`), or a
        radius and height so unlike that the solid is flat; located at the
        sub-command.
    """
    from raytracer.scene.parser import MATERIAL, Arity

    point = Arity("x y z", 3, 3)
    table = {"radius": Arity("r", 1, 1), "top": point, "bottom": point, "open": Arity("k", 1, 1)}
    subs = reader.subcommands(node.items[2:], command, {**table, **MATERIAL})
    noun = command.lower()

    def where(*keys: str):
        return next((subs[k].where for k in keys if k in subs), node.open)

    radius = float(subs["radius"].values[0]) if "radius" in subs else 1.0
    if not radius > 0:
        raise SceneError(f"a {noun}'s radius must be positive, got {radius:g}", where("radius"))
    check_length(radius, f"a {noun}'s radius", where("radius"))
    bottom = tuple(float(v) for v in subs["bottom"].values) if "bottom" in subs else (0.0, 0.0, 0.0)
    top = tuple(float(v) for v in subs["top"].values) if "top" in subs else (0.0, 1.0, 0.0)
    height = math.dist(bottom, top)
    if not height > 0:
        raise SceneError(
            f"a {noun}'s top and bottom are the same point {top}: it has no height",
            where("top", "bottom"),
        )
    check_length(height, f"a {noun}'s height (from bottom to top)", where("top", "bottom"))
    if not math.isfinite(height) or max(radius / height, height / radius) > _MAX_ASPECT:
        raise SceneError(
            f"a {noun} of radius {radius:g} and height {height:g} is too flat or too thin to place",
            where("radius", "top", "bottom"),
        )
    is_open = False
    if "open" in subs:
        k = float(subs["open"].values[0])
        is_open = k == 1.0
        if k not in (0.0, 1.0):
            reader.warn(f"(open k) takes 0 or 1, got {k:g}: the {noun} stays closed", where("open"))
    material = reader.material_ref(subs, noun, name, node)
    return definition(
        name=name,
        radius=radius,
        bottom=bottom,
        top=top,
        open=is_open,
        material=material,
        where=node.open,
    )


class AxialCollector:
    """Instances of one axial kind in world order, as maps of the canonical solid.

    A kind subclasses it with ``set_type``, its :class:`AxialSet`.
    """

    set_type: ClassVar[type] = AxialSet

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.world: list[NDArray] = []
        self.material: list[int] = []
        self.open: list[bool] = []
        self.frames: dict[str, NDArray] = {}  # each definition's frame, once

    def add(self, definition: Any, matrix: NDArray, material: int, instance) -> None:
        """One instance of ``definition`` placed by the ``(4, 4)`` world ``matrix``."""
        if definition.name not in self.frames:
            self.frames[definition.name] = frame(
                definition.bottom, definition.top, definition.radius
            )
        self.world.append(matrix[:3] @ self.frames[definition.name])
        self.material.append(material)
        self.open.append(definition.open)

    def finish(self) -> AxialSet:
        """Every instance added so far."""
        if not self.world:
            empty = np.zeros((0, 3, 4))
            return self.set_type(
                empty, empty.copy(), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool)
            )
        world = np.array(self.world)
        return self.set_type(
            world_from_object=world,
            object_from_world=affine_inverses(world),
            material=np.array(self.material, dtype=np.intp),
            open=np.array(self.open, dtype=bool),
        )

"""Flatten a scene model into world arrays: the only thing the renderer sees.

The instance graph is walked once (depth first, in file order) with the composed
matrix of every instance. What comes out is structure-of-arrays:

* one :class:`~raytracer.shapes.base.ShapeSet` per primitive kind that the scene
  uses, built by the kind's own collector (:mod:`raytracer.shapes.registry`):
  the world never names a kind;
* materials as columns indexed by material id;
* lights per kind; the camera's eye and viewport corners.

Matrices are composed in full 4x4 form (parent x child, as docs/contract.md says) and then
used as affine maps: only their top three rows act on points and vectors.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer import transforms
from raytracer.errors import Location, SceneError, SceneWarning
from raytracer.scene import model
from raytracer.shapes import registry
from raytracer.shapes.base import ShapeSet

# The largest number of primitives a scene may expand to. Nested groups multiply
# (ten instances of a group of ten instances of ...), so a short hostile file could
# otherwise ask for more memory than any machine has.
MAX_PRIMITIVES = 20_000_000

# Condition numbers of an instance's linear part above which it is refused, or
# warned about: beyond ~1/(64 u) an inverse keeps no correct digits (u = 2^-53);
# beyond ~1e-6 / u object-space points keep fewer than ~6 (docs/robustness.md HC10).
_SINGULAR_CONDITION = 1.0 / (64 * np.finfo(np.float64).eps / 2)
_WARN_CONDITION = 1e-6 / (np.finfo(np.float64).eps / 2)


@dataclass(frozen=True)
class MaterialTable:
    """Materials as columns, indexed by material id (docs/contract.md section 3)."""

    names: tuple[str, ...]
    color: NDArray  # (M, 3)
    ma: NDArray  # (M,) ambient
    ml: NDArray  # (M,) Lambertian
    ms: NDArray  # (M,) specular
    msp: NDArray  # (M,) specular exponent
    msm: NDArray  # (M,) metalness: how much the highlight takes the object colour
    mr: NDArray  # (M,) mirror reflectance
    mt: NDArray  # (M,) transmission (read, not rendered)
    mtn: NDArray  # (M,) index of refraction (read, not rendered)


@dataclass(frozen=True)
class LightSet:
    """Placed lights, per kind.

    Attributes
    ----------
    ambient : (3,) float
        Sum of all ambient light colours (docs/contract.md: they add up to A).
    directional_direction : (D, 3) float
        Unit direction each directional light travels in.
    directional_color : (D, 3) float
    point_position : (P, 3) float
    point_color : (P, 3) float
    point_falloff : (P,) float
    point_deaddistance : (P,) float
    area_position : (A,) float
        The centre of each area light's square.
    area_u, area_v : (A, 3) float
        The square's edges: the instance matrix applied to ``(s, 0, 0)`` and
        ``(0, 0, s)``, s the side (docs/contract.md section 8). Zero for a side 0.
    area_color : (A, 3) float
    area_falloff : (A,) float
    area_deaddistance : (A,) float
    """

    ambient: NDArray
    directional_direction: NDArray
    directional_color: NDArray
    point_position: NDArray
    point_color: NDArray
    point_falloff: NDArray
    point_deaddistance: NDArray
    area_position: NDArray = field(default_factory=lambda: np.zeros((0, 3)))
    area_u: NDArray = field(default_factory=lambda: np.zeros((0, 3)))
    area_v: NDArray = field(default_factory=lambda: np.zeros((0, 3)))
    area_color: NDArray = field(default_factory=lambda: np.zeros((0, 3)))
    area_falloff: NDArray = field(default_factory=lambda: np.zeros(0))
    area_deaddistance: NDArray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class CameraRig:
    """The eye and the four viewport corners, in world space, each ``(3,)``."""

    eye: NDArray
    lower_left: NDArray
    lower_right: NDArray
    upper_left: NDArray
    upper_right: NDArray


@dataclass(frozen=True)
class World:
    """A scene as arrays: what every stage after flattening works on.

    Attributes
    ----------
    shapes : tuple of ShapeSet
        The primitives of each kind the scene uses (an empty set may be left
        out), in registration order; global primitive ids number them in that
        order (the first set's primitives get ids ``0 .. count - 1``, the next
        set's follow).
    materials : MaterialTable
    lights : LightSet
    camera : CameraRig
    source : str
        The scene file, for messages.
    """

    shapes: tuple[ShapeSet, ...]
    materials: MaterialTable
    lights: LightSet
    camera: CameraRig
    source: str = "<scene>"

    @property
    def dtype(self) -> np.dtype:
        """The floating-point type of the geometry."""
        return self.camera.eye.dtype

    @property
    def primitive_count(self) -> int:
        """Primitives of every kind."""
        return sum(s.count for s in self.shapes)

    def primitive_counts(self) -> dict[str, int]:
        """Primitives per kind name, e.g. ``{"sphere": 5, "triangle": 6320}``."""
        return {s.kind: s.count for s in self.shapes}

    def of_kind(self, kind: str) -> ShapeSet | None:
        """The set of primitives of kind ``kind`` (``"sphere"``, ...), None if there are none."""
        return next((s for s in self.shapes if s.kind == kind), None)

    def first_ids(self) -> list[int]:
        """The global id of each set's first primitive."""
        return [int(v) for v in np.cumsum([0] + [s.count for s in self.shapes])[:-1]]

    def material_ids(self) -> NDArray:
        """``(P,)`` material id of every primitive, by global id."""
        parts = [s.material for s in self.shapes]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.intp)

    def astype(self, dtype: DTypeLike) -> World:
        """The same world with every float array in ``dtype``."""
        dtype = np.dtype(dtype)

        def cast(obj):
            changes = {}
            for name, value in vars(obj).items():
                if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                    changes[name] = value.astype(dtype)
            return replace(obj, **changes)

        return replace(
            self,
            shapes=tuple(s.astype(dtype) for s in self.shapes),
            materials=cast(self.materials),
            lights=cast(self.lights),
            camera=cast(self.camera),
        )

    def coordinate_scale(self) -> float:
        """The largest absolute world coordinate of any geometry, light or the eye."""
        parts = [np.abs(self.camera.eye).max(initial=0.0)]
        parts.extend(s.extent() for s in self.shapes)
        if len(self.lights.point_position):
            parts.append(np.abs(self.lights.point_position).max())
        if len(self.lights.area_position):
            reach = np.abs(self.lights.area_u) + np.abs(self.lights.area_v)
            parts.append((np.abs(self.lights.area_position) + reach).max())
        return float(max(parts))

    def smallest_feature(self) -> float:
        """The size of the smallest detail of any primitive (0 with none)."""
        return float(min((s.smallest_feature() for s in self.shapes), default=0.0))


# --------------------------------------------------------------------------------------
# Flattening


@dataclass
class _Collector:
    """Mutable state of one walk over the instance graph."""

    scene: model.Scene
    material_ids: dict[str, int]
    # One collector per registered primitive kind, by kind name.
    collectors: dict[str, Any]
    ambient: NDArray = field(default_factory=lambda: np.zeros(3))
    directional: list = field(default_factory=list)
    point: list = field(default_factory=list)
    area: list = field(default_factory=list)
    camera: CameraRig | None = None
    warned: set = field(default_factory=set)


def flatten(scene: model.Scene, *, smooth: bool = False) -> World:
    """Walk the rendered group and build the world arrays.

    Parameters
    ----------
    scene : Scene
        A parsed scene.
    smooth : bool
        Keep averaged vertex normals of meshes for smooth shading.

    Returns
    -------
    World
        In float64.

    Raises
    ------
    SceneError
        No camera in the rendered group, a singular or overflowing transform on a
        sphere, mesh or camera, a directional light without a direction, a scene
        too large to expand, or a mesh that cannot be read.
    """
    defs = scene.definitions
    materials = [d for d in defs.values() if isinstance(d, model.Material)]
    table = _material_table(materials)
    ids = {m.name: i for i, m in enumerate(materials)}
    root = defs[scene.render]
    _check_size(scene, root)

    options = registry.FlattenOptions(smooth=smooth)
    kinds = registry.kinds()
    out = _Collector(scene, ids, {kind.name: kind.collector(options) for kind in kinds})
    _walk(out, root, np.eye(4))
    if out.camera is None:
        raise SceneError(
            f"no camera is instanced in the rendered group '{root.name}'", scene.render_where
        )
    sets = (out.collectors[kind.name].finish() for kind in kinds)
    return World(
        shapes=tuple(s for s in sets if s.count),
        materials=table,
        lights=_light_set(out),
        camera=out.camera,
        source=str(scene.path),
    )


def _check_size(scene: model.Scene, root: model.Group) -> None:
    """Refuse scenes whose instance graph expands beyond :data:`MAX_PRIMITIVES`."""
    sizes: dict[str, int] = {}

    def size(name: str) -> int:
        if name not in sizes:
            d = scene.definitions[name]
            if isinstance(d, model.Group):
                sizes[name] = sum(size(i.target) for i in d.instances)
            else:
                sizes[name] = 1
        return sizes[name]

    # Groups can only hold what was defined before them, so definition order is a
    # topological order: sizing in that order never recurses deeply.
    for name, d in scene.definitions.items():
        if isinstance(d, model.Group):
            size(name)
            if sizes[name] > MAX_PRIMITIVES:
                raise SceneError(
                    f"group '{name}' expands to {sizes[name]:.3g} objects, more than the "
                    f"limit of {MAX_PRIMITIVES:,}",
                    d.where,
                )
    size(root.name)


def _walk(out: _Collector, group: model.Group, parent: NDArray) -> None:
    """Visit every instance below ``group`` depth first, in file order.

    An explicit stack instead of recursion: a hostile file may nest groups
    thousands deep.
    """
    defs = out.scene.definitions
    stack = [(inst, parent) for inst in reversed(group.instances)]
    while stack:
        inst, outer = stack.pop()
        target = defs[inst.target]
        m = outer @ transforms.compose(inst.transforms)
        if not np.isfinite(m).all():
            raise SceneError(f"the transform of instance '{inst.name}' overflows", inst.where)
        kind = registry.for_definition(target)
        if isinstance(target, model.Group):
            stack.extend((child, m) for child in reversed(target.instances))
        elif kind is not None:
            _check_invertible(inst, m, kind.noun.split(" ", 1)[-1])
            out.collectors[kind.name].add(target, m, out.material_ids[target.material], inst)
        elif isinstance(target, model.Light):
            _add_light(out, target, inst, m)
        elif isinstance(target, model.Camera):
            _check_invertible(inst, m, "camera")
            out.camera = _place_camera(target, m)


def _check_invertible(inst: model.Instance, m: NDArray, what: str) -> None:
    """Refuse singular maps (they flatten the object), warn about near-singular ones."""
    singular = np.linalg.svd(m[:3, :3], compute_uv=False)
    smallest, largest = singular[-1], singular[0]
    where = _blame(inst, m)
    if not smallest > 0 or largest / smallest > _SINGULAR_CONDITION:
        raise SceneError(
            f"singular transform: instance '{inst.name}' flattens its {what} "
            f"(condition number {_condition_text(largest, smallest)})",
            where,
        )
    if largest / smallest > _WARN_CONDITION:
        warnings.warn(
            f"{where}: nearly singular transform on instance '{inst.name}' "
            f"(condition number {largest / smallest:.3g}): its {what} may render "
            "with visible rounding error",
            SceneWarning,
            stacklevel=4,
        )


def _blame(inst: model.Instance, m: NDArray) -> Location:
    """The location of the transform that makes ``m`` singular, else the instance."""
    for t in inst.transforms:
        if np.linalg.svd(transforms.matrix(t)[:3, :3], compute_uv=False)[-1] == 0:
            return t.where
    return inst.where


def _condition_text(largest: float, smallest: float) -> str:
    return "infinite" if not smallest > 0 else f"{largest / smallest:.3g}"


def _add_light(out: _Collector, light: model.Light, inst: model.Instance, m: NDArray) -> None:
    color = np.asarray(light.color, dtype=np.float64)
    if light.kind == model.LightKind.AMBIENT:
        out.ambient = out.ambient + color
    elif light.kind == model.LightKind.DIRECTIONAL:
        direction = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
        length = np.linalg.norm(direction)
        if not (length > 0 and np.isfinite(length)):
            raise SceneError(
                f"directional light instance '{inst.name}' has no direction: its transform "
                "maps (0, 0, -1) to zero",
                inst.where,
            )
        out.directional.append((direction / length, color))
    elif light.kind == model.LightKind.POINT:
        out.point.append((m[:3, 3].copy(), color, light.falloff, light.deaddistance))
    elif light.kind == model.LightKind.AREA:
        # The square of side s in the light's own x-z plane, placed by M.
        u = m[:3, :3] @ np.array([light.size, 0.0, 0.0])
        v = m[:3, :3] @ np.array([0.0, 0.0, light.size])
        out.area.append((m[:3, 3].copy(), u, v, color, light.falloff, light.deaddistance))
    else:
        if light.name not in out.warned:
            out.warned.add(light.name)
            warnings.warn(
                f"{light.where}: light '{light.name}' is a spot light (the Berkeley dialect's "
                "type 2), which is not rendered yet; it is ignored",
                SceneWarning,
                stacklevel=4,
            )


def _place_camera(camera: model.Camera, m: NDArray) -> CameraRig:
    def point(x: float, y: float, z: float) -> NDArray:
        return m[:3, :3] @ np.array([x, y, z]) + m[:3, 3]

    z = -camera.n
    return CameraRig(
        eye=m[:3, 3].copy(),
        lower_left=point(camera.l, camera.b, z),
        lower_right=point(camera.r, camera.b, z),
        upper_left=point(camera.l, camera.t, z),
        upper_right=point(camera.r, camera.t, z),
    )


def _material_table(materials: list[model.Material]) -> MaterialTable:
    def column(attr: str) -> NDArray:
        return np.array([getattr(m, attr) for m in materials], dtype=np.float64)

    return MaterialTable(
        names=tuple(m.name for m in materials),
        color=np.array([m.color for m in materials], dtype=np.float64).reshape(-1, 3),
        ma=column("ma"),
        ml=column("ml"),
        ms=column("ms"),
        msp=column("msp"),
        msm=column("msm"),
        mr=column("mr"),
        mt=column("mt"),
        mtn=column("mtn"),
    )


def _light_set(out: _Collector) -> LightSet:
    d_dir = np.array([d for d, _ in out.directional]).reshape(-1, 3)
    d_col = np.array([c for _, c in out.directional]).reshape(-1, 3)
    p = out.point
    return LightSet(
        ambient=out.ambient,
        directional_direction=d_dir,
        directional_color=d_col,
        point_position=np.array([x[0] for x in p]).reshape(-1, 3),
        point_color=np.array([x[1] for x in p]).reshape(-1, 3),
        point_falloff=np.array([x[2] for x in p], dtype=np.float64),
        point_deaddistance=np.array([x[3] for x in p], dtype=np.float64),
        area_position=np.array([x[0] for x in out.area]).reshape(-1, 3),
        area_u=np.array([x[1] for x in out.area]).reshape(-1, 3),
        area_v=np.array([x[2] for x in out.area]).reshape(-1, 3),
        area_color=np.array([x[3] for x in out.area]).reshape(-1, 3),
        area_falloff=np.array([x[4] for x in out.area], dtype=np.float64),
        area_deaddistance=np.array([x[5] for x in out.area], dtype=np.float64),
    )


def load_world(path: str | Path, *, time: float = 0.0, smooth: bool = False) -> World:
    """Parse a scene file and flatten it: ``flatten(load_scene(path, time=time))``."""
    from raytracer.scene import load_scene

    return flatten(load_scene(path, time=time), smooth=smooth)

"""Flatten a scene model into world arrays: the only thing the renderer sees.

The instance graph is walked once (depth first, in file order) with the composed
matrix of every instance. What comes out is structure-of-arrays:

* one :class:`~raytracer.shapes.base.ShapeSet` per primitive kind that the scene
  uses, built by the kind's own collector (:mod:`raytracer.shapes.registry`):
  the world never names a kind;
* materials as columns indexed by material id;
* lights per kind, each kind's set built by its collector
  (:mod:`raytracer.lights.registry`); the camera's eye and viewport corners.

Matrices are composed in full 4x4 form (parent x child, as docs/contract.md says) and then
used as affine maps: only their top three rows act on points and vectors.
"""

from __future__ import annotations

import bisect
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.core.limits import DEFAULT_MAX_PRIMITIVES, MAX_MAGNITUDE, MIN_SIZE
from raytracer.core.settings import SceneOptions
from raytracer.lights import registry as light_kinds
from raytracer.lights.base import check_reach as _check_reach
from raytracer.scene import model, transforms
from raytracer.shapes import ranges, registry
from raytracer.shapes.base import ShapeSet
from raytracer.world.placement import Placement

if TYPE_CHECKING:
    from raytracer.lights.base import LightArrays
    from raytracer.world.textures import TextureTable

# The most objects a scene may expand to unless flatten() is told otherwise
# (--max-primitives): every primitive (each triangle of a mesh), light and camera
# after instancing. Nested groups multiply (ten instances of a group of ten
# instances of ...), so a short hostile file could otherwise ask for more memory
# than any machine has; the count is known before anything is built.
MAX_PRIMITIVES = DEFAULT_MAX_PRIMITIVES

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
    kinds : tuple of LightArrays
        The lights of each kind the scene has that shine directly, each kind's set
        (:class:`raytracer.lights.base.LightArrays`) with its own columns, in the
        light registry's order (the order the integrator adds their light in).
    """

    ambient: NDArray = field(default_factory=lambda: np.zeros(3))
    kinds: tuple[LightArrays, ...] = ()

    def of_kind(self, kind: str) -> LightArrays | None:
        """The set of lights of kind ``kind`` (``"point"``, ...), None if there are none."""
        return next((s for s in self.kinds if s.kind == kind), None)

    def astype(self, dtype: DTypeLike) -> LightSet:
        """The same lights with every float array in ``dtype``."""
        return LightSet(self.ambient.astype(dtype), tuple(s.astype(dtype) for s in self.kinds))

    def sampled_count(self) -> int:
        """Lights sampled by ``--light-samples`` points (area lights)."""
        return sum(s.count for s in self.kinds if s.sampled)

    def colors(self) -> NDArray:
        """``(K, 3)``: the colour of every light that shines directly, kind by kind."""
        return np.concatenate([np.zeros((0, 3))] + [s.colors() for s in self.kinds])

    def positions(self) -> NDArray:
        """``(K, 3)``: the points lights sit at (for the wall test), kind by kind."""
        return np.concatenate([np.zeros((0, 3))] + [s.positions() for s in self.kinds])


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
    textures : TextureTable or None
        The images of textured materials (:mod:`raytracer.world.textures`); None when
        no material has one.
    placement : Placement or None
        Which instance of the scene file placed each primitive and light
        (:mod:`raytracer.world.placement`), for naming them; None when not known.
    """

    shapes: tuple[ShapeSet, ...]
    materials: MaterialTable
    lights: LightSet
    camera: CameraRig
    source: str = "<scene>"
    textures: TextureTable | None = None
    placement: Placement | None = None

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
            lights=self.lights.astype(dtype),
            camera=cast(self.camera),
        )

    def coordinate_scale(self) -> float:
        """The largest absolute world coordinate of any geometry, light or the eye."""
        parts = [np.abs(self.camera.eye).max(initial=0.0)]
        parts.extend(s.extent() for s in self.shapes)
        parts.extend(s.extent() for s in self.lights.kinds)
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
    # One collector per registered light kind, by kind name.
    lights: dict[str, Any] = field(default_factory=dict)
    camera: CameraRig | None = None
    # Objects one instance of each definition adds (from _check_size).
    sizes: dict[str, int] = field(default_factory=dict)
    # Per primitive kind: the instances placed, in order, and the number of
    # primitives placed up to and including each (to name the instance that
    # put a given primitive out of range).
    placed: dict[str, tuple[list[int], list[model.Instance]]] = field(default_factory=dict)
    # The instance of each light, per kind, in the order of the LightSet's rows.
    lights_placed: dict[str, list[model.Instance]] = field(default_factory=dict)


def _texture_table(materials: list) -> TextureTable | None:
    """The materials' texture images (:func:`raytracer.world.textures.table`), None without any.

    The texture module (and imageio behind it) is imported only for a scene that has one.
    """
    if all(getattr(m, "texture", None) is None for m in materials):
        return None
    from raytracer.world import textures

    return textures.table(materials)


def flatten(
    scene: model.Scene,
    options: SceneOptions | None = None,
    *,
    smooth: bool = False,
    max_primitives: int | None = None,
) -> World:
    """Walk the rendered group and build the world arrays.

    Parameters
    ----------
    scene : Scene
        A parsed scene.
    options : SceneOptions or None
        The reading options as one value; when given, its ``smooth`` and
        ``max_primitives`` replace the keyword arguments below.
    smooth : bool
        Keep averaged vertex normals of meshes for smooth shading.
    max_primitives : int or None
        The most objects (primitives, each triangle of a mesh counting, lights and
        cameras) the rendered group may expand to; None: :data:`MAX_PRIMITIVES`.
        The count is made, reading the meshes, before anything is placed.

    Returns
    -------
    World
        In float64.

    Raises
    ------
    SceneError
        No camera in the rendered group, a singular or overflowing transform on a
        sphere, mesh or camera, a directional light without a direction, a scene
        that expands to more than ``max_primitives`` objects, a mesh or texture
        file that cannot be read, or geometry beyond the supported range
        (:mod:`raytracer.core.limits`: world coordinates up to 1e50, spheres and the
        camera's viewport at least 1e-50 across).
    """
    if options is not None:  # the options as one value: its fields win
        smooth, max_primitives = options.smooth, options.max_primitives
    defs = scene.definitions
    materials = [d for d in defs.values() if isinstance(d, model.Material)]
    table = _material_table(materials)
    ids = {m.name: i for i, m in enumerate(materials)}
    root = defs[scene.render]

    options = registry.FlattenOptions(smooth=smooth, material_ids=ids)
    kinds = registry.kinds()
    out = _Collector(scene, ids, {kind.name: kind.collector(options) for kind in kinds})
    out.lights = {kind.name: kind.collector() for kind in light_kinds.kinds()}
    limit = MAX_PRIMITIVES if max_primitives is None else max_primitives
    out.sizes = _check_size(scene, root, out.collectors, limit)
    _walk(out, root, np.eye(4))
    if out.camera is None:
        raise SceneError(
            f"no camera is instanced in the rendered group '{root.name}'", scene.render_where
        )
    sets = [out.collectors[kind.name].finish() for kind in kinds]
    _check_extents(sets, out.placed, scene.render_where)
    return World(
        shapes=tuple(s for s in sets if s.count),
        materials=table,
        lights=_light_set(out),
        camera=out.camera,
        source=str(scene.path),
        textures=_texture_table(materials),
        placement=Placement.of(out.placed, out.lights_placed),
    )


def _check_size(
    scene: model.Scene, root: model.Group, collectors: dict[str, Any], limit: int
) -> dict[str, int]:
    """Count what the rendered group expands to, and refuse it beyond ``limit`` objects.

    Nothing is placed yet: a kind's collector may say how many primitives one
    instance of a definition adds (``count(definition)``; the mesh kind reads the
    OBJ file to tell), and every other instanced object counts 1.

    Returns
    -------
    dict of str to int
        The objects one instance of each definition the rendered group reaches adds.
    """
    defs = scene.definitions
    # What the rendered group reaches: nothing else is read or counted.
    reached = {root.name}
    pending = [root]
    while pending:  # an explicit stack: groups may nest thousands deep
        for inst in pending.pop().instances:
            if inst.target not in reached:
                reached.add(inst.target)
                if isinstance(defs[inst.target], model.Group):
                    pending.append(defs[inst.target])
    sizes: dict[str, int] = {}
    # Groups can only hold what was defined before them, so definition order is a
    # topological order: every group's parts are counted before it.
    for name, d in defs.items():
        if name not in reached:
            continue
        if isinstance(d, model.Group):
            sizes[name] = sum(sizes[i.target] for i in d.instances)
            if sizes[name] > limit:
                raise SceneError(
                    f"group '{name}' expands to {sizes[name]:,} objects after instancing"
                    " (primitives, each triangle of a mesh counting, lights and cameras),"
                    f" more than the limit of {limit:,}; --max-primitives sets the limit",
                    d.where,
                )
            continue
        kind = registry.for_definition(d)
        count = getattr(collectors[kind.name], "count", None) if kind is not None else None
        sizes[name] = int(count(d)) if count is not None else 1
    return sizes


def _walk(out: _Collector, group: model.Group, parent: NDArray) -> None:
    """Visit every instance below ``group`` depth first, in file order.

    An explicit stack instead of recursion: a hostile file may nest groups
    thousands deep.
    """
    defs = out.scene.definitions
    kinds: dict[type, registry.ShapeKind | None] = {}  # for_definition, once per type
    # Each instance's own matrix, once: a group placed many times repeats its instances.
    local: dict[int, NDArray] = {}
    stack = [(inst, parent) for inst in reversed(group.instances)]
    while stack:
        inst, outer = stack.pop()
        target = defs[inst.target]
        if id(inst) not in local:
            local[id(inst)] = transforms.compose(inst.transforms)
        m = outer @ local[id(inst)]
        if not np.isfinite(m).all():
            raise SceneError(f"the transform of instance '{inst.name}' overflows", inst.where)
        if isinstance(target, model.Group):
            stack.extend((child, m) for child in reversed(target.instances))
            continue
        if type(target) not in kinds:
            kinds[type(target)] = registry.for_definition(target)
        kind = kinds[type(target)]
        if kind is not None:
            what = kind.noun.split(" ", 1)[-1]
            _check_in_range(inst, m, what)
            smallest = _check_invertible(inst, m, what)
            thinnest = ranges.thinnest(target)  # None: meshes, plug-ins
            if thinnest is not None:
                _check_size_of(inst, smallest * thinnest, what, "at its thinnest")
            out.collectors[kind.name].add(target, m, out.material_ids[target.material], inst)
            ends, placed = out.placed.setdefault(kind.name, ([], []))
            ends.append((ends[-1] if ends else 0) + out.sizes.get(inst.target, 1))
            placed.append(inst)
        elif isinstance(target, model.Light):
            _check_in_range(inst, m, "light")
            out.lights[target.kind].add(target, m, inst)
            out.lights_placed.setdefault(target.kind, []).append(inst)
        elif isinstance(target, model.Camera):
            _check_in_range(inst, m, "camera")
            _check_invertible(inst, m, "camera")
            out.camera = _place_camera(target, m)
            _check_viewport(inst, out.camera)


def _check_in_range(inst: model.Instance, m: NDArray, what: str) -> None:
    """Refuse a composed transform with entries beyond the supported range.

    Object-space values are at most :data:`MAX_MAGNITUDE` too (the parser and
    the OBJ reader check them), so what the collectors compute from the two
    stays finite; the world positions themselves are checked once placed.
    """
    largest = float(np.abs(m[:3]).max())
    if largest > MAX_MAGNITUDE:
        raise SceneError(
            f"instance '{inst.name}' places its {what} beyond the supported range: its"
            f" transform, composed with its groups', has entries up to {largest:.3g}"
            f" (magnitudes up to {MAX_MAGNITUDE:g}, docs/robustness.md)",
            inst.where,
        )


def _check_size_of(inst: model.Instance, size: float, what: str, how: str) -> None:
    if not size >= MIN_SIZE:
        raise SceneError(
            f"instance '{inst.name}' makes its {what} {size:.3g} across {how}, smaller than"
            f" the supported {MIN_SIZE:g} (docs/robustness.md)",
            inst.where,
        )


def _check_viewport(inst: model.Instance, rig: CameraRig) -> None:
    """Refuse a placed viewport outside the supported range, or too small to aim rays by."""
    corners = (rig.eye, rig.lower_left, rig.lower_right, rig.upper_left, rig.upper_right)
    _check_reach(inst, float(max(np.abs(c).max() for c in corners)), "camera's viewport")
    across = rig.lower_right - rig.lower_left
    up = rig.upper_left - rig.lower_left
    _check_size_of(inst, float(np.linalg.norm(across)), "camera's viewport", "(l to r)")
    _check_size_of(inst, float(np.linalg.norm(up)), "camera's viewport", "(b to t)")
    normal = np.cross(across, up)
    length = float(np.linalg.norm(normal))  # 0 only for a viewport with parallel sides
    depth = abs(float(np.dot(rig.lower_left - rig.eye, normal))) / length if length > 0 else 0.0
    _check_size_of(inst, depth, "camera's viewport", "from the eye (n)")


def _check_extents(
    sets: list[ShapeSet],
    placed: dict[str, tuple[list[int], list[model.Instance]]],
    fallback: Location,
) -> None:
    """Refuse primitives placed beyond the supported range, naming the instance that put them there.

    One pass over each set's extent (O(primitives)); the culprit is looked for
    only when there is one.
    """
    for s in sets:
        if not s.count or s.extent() <= MAX_MAGNITUDE:
            continue
        first = None
        # Only on the way to an error: the shapes' own set-up may overflow on such
        # coordinates, which would say nothing the error does not.
        with np.errstate(all="ignore"):
            if hasattr(s, "bounds"):  # the built-in sets give their boxes directly
                boxes = [(np.arange(s.count), *s.bounds())]
            else:
                boxes = [(shape.ids, *shape.bounds()) for shape in s.shapes(0)]
        for ids, lo, hi in boxes:
            out = ((np.abs(lo) > MAX_MAGNITUDE) | (np.abs(hi) > MAX_MAGNITUDE)).any(axis=1)
            if out.any():
                index = int(ids[out].min())
                first = index if first is None else min(first, index)
        ends, insts = placed.get(s.kind, ([], []))
        at = bisect.bisect_right(ends, first) if first is not None else len(insts)
        what = next(
            (k.noun.split(" ", 1)[-1] for k in registry.kinds() if k.name == s.kind), s.kind
        )
        if at < len(insts):
            _check_reach(insts[at], s.extent(), what)
        raise SceneError(
            f"a {what} is placed beyond the supported range: world coordinates reach"
            f" {s.extent():.3g} (magnitudes up to {MAX_MAGNITUDE:g}, docs/robustness.md)",
            fallback,
        )


def _check_invertible(inst: model.Instance, m: NDArray, what: str) -> float:
    """Refuse singular maps (they flatten the object), warn about near-singular ones.

    Returns the smallest singular value of the linear part: how much the map
    shrinks the object at most.
    """
    singular = np.linalg.svd(m[:3, :3], compute_uv=False)
    smallest, largest = singular[-1], singular[0]
    # Compared as a product: a subnormal stretch would overflow the quotient.
    if not smallest > 0 or largest > _SINGULAR_CONDITION * smallest:
        raise SceneError(
            f"singular transform: instance '{inst.name}' flattens its {what} "
            f"(condition number {_condition_text(largest, smallest)})",
            _blame(inst, m),
        )
    if largest / smallest > _WARN_CONDITION:
        warnings.warn(
            f"{_blame(inst, m)}: nearly singular transform on instance '{inst.name}' "
            f"(condition number {largest / smallest:.3g}): its {what} may render "
            "with visible rounding error",
            SceneWarning,
            stacklevel=4,
        )
    return float(smallest)


def _blame(inst: model.Instance, m: NDArray) -> Location:
    """The location of the transform that makes ``m`` singular, else the instance."""
    for t in inst.transforms:
        if np.linalg.svd(transforms.matrix(t)[:3, :3], compute_uv=False)[-1] == 0:
            return t.where
    return inst.where


def _condition_text(largest: float, smallest: float) -> str:
    if not smallest > 0 or largest > smallest * 1e300:  # the quotient would overflow
        return "infinite" if not smallest > 0 else "beyond 1e+300"
    return f"{largest / smallest:.3g}"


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
    sets = [collector.finish() for collector in out.lights.values()]
    ambient = np.zeros(3)
    for s in sets:
        if s.ambient is not None:
            ambient = ambient + s.ambient
    return LightSet(ambient=ambient, kinds=tuple(s for s in sets if s.count))


def load_world(path: str | Path, *, time: float = 0.0, smooth: bool = False) -> World:
    """Parse a scene file and flatten it: ``flatten(load_scene(path, time=time))``."""
    from raytracer.scene import load_scene

    return flatten(load_scene(path, time=time), smooth=smooth)

"""Flatten a scene model into world arrays: the only thing the renderer sees.

The instance graph is walked once (depth first, in file order) with the composed
matrix of every instance. What comes out is structure-of-arrays per kind:

* spheres: ``world_from_object (S, 3, 4)`` and ``object_from_world (S, 3, 4)``
  for the unit sphere (the radius is folded into the matrix), ``material (S,)``;
* triangles: world-space vertices ``(T, 3, 3)`` (see :mod:`raytracer.shapes.triangles`);
* materials as columns indexed by material id;
* lights per kind; the camera's eye and viewport corners.

Matrices are composed in full 4x4 form (parent x child, as SPEC.md says) and then
used as affine maps: only their top three rows act on points and vectors.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer import transforms
from raytracer.errors import Location, SceneError, SceneWarning
from raytracer.scene import model

# The largest number of primitives a scene may expand to. Nested groups multiply
# (ten instances of a group of ten instances of ...), so a short hostile file could
# otherwise ask for more memory than any machine has.
MAX_PRIMITIVES = 20_000_000

# Condition numbers of an instance's linear part above which it is refused, or
# warned about: beyond ~1/(64 u) an inverse keeps no correct digits (u = 2^-53);
# beyond ~1e-6 / u object-space points keep fewer than ~6 (ROBUSTNESS.md HC10).
_SINGULAR_CONDITION = 1.0 / (64 * np.finfo(np.float64).eps / 2)
_WARN_CONDITION = 1e-6 / (np.finfo(np.float64).eps / 2)


@dataclass(frozen=True)
class SphereSet:
    """Every sphere instance, as a unit sphere under an affine map.

    Attributes
    ----------
    world_from_object : (S, 3, 4) float
        Top rows of the matrix taking the unit sphere to the instance.
    object_from_world : (S, 3, 4) float
        Its inverse (top rows).
    material : (S,) intp
        Material id of each sphere.
    """

    world_from_object: NDArray
    object_from_world: NDArray
    material: NDArray

    @property
    def count(self) -> int:
        """Number of spheres."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Tight axis-aligned boxes, ``(lo, hi)``, each ``(S, 3)``.

        Notes
        -----
        The image of the unit sphere under ``x -> L x + c`` has half extent
        ``|row_i(L)|`` along axis i: the support function of an ellipsoid.
        """
        centre = self.world_from_object[:, :, 3]
        half = np.sqrt(np.sum(self.world_from_object[:, :, :3] ** 2, axis=2))
        return centre - half, centre + half


@dataclass(frozen=True)
class TriangleSet:
    """Every triangle of every mesh instance, in world space.

    Attributes
    ----------
    vertices : (T, 3, 3) float
        ``vertices[i, k]`` is corner k of triangle i.
    material : (T,) intp
        Material id of each triangle.
    vertex_normals : (T, 3, 3) float or None
        Averaged normals at the corners, for smooth shading; None for flat.
    """

    vertices: NDArray
    material: NDArray
    vertex_normals: NDArray | None = None

    @property
    def count(self) -> int:
        """Number of triangles."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes, ``(lo, hi)``, each ``(T, 3)``."""
        return self.vertices.min(axis=1), self.vertices.max(axis=1)


@dataclass(frozen=True)
class MaterialTable:
    """Materials as columns, indexed by material id (SPEC.md section 3)."""

    names: tuple[str, ...]
    color: NDArray  # (M, 3)
    ma: NDArray  # (M,) ambient
    ml: NDArray  # (M,) Lambertian
    ms: NDArray  # (M,) specular
    msp: NDArray  # (M,) specular exponent
    msm: NDArray  # (M,) metalness: how much the highlight takes the object colour
    mr: NDArray  # (M,) mirror reflectance
    mt: NDArray  # (M,) transmission (read, not rendered)


@dataclass(frozen=True)
class LightSet:
    """Placed lights, per kind.

    Attributes
    ----------
    ambient : (3,) float
        Sum of all ambient light colours (SPEC.md: they add up to A).
    directional_direction : (D, 3) float
        Unit direction each directional light travels in.
    directional_color : (D, 3) float
    point_position : (P, 3) float
    point_color : (P, 3) float
    point_falloff : (P,) float
    point_deaddistance : (P,) float
    """

    ambient: NDArray
    directional_direction: NDArray
    directional_color: NDArray
    point_position: NDArray
    point_color: NDArray
    point_falloff: NDArray
    point_deaddistance: NDArray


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
    """A scene as arrays: what every stage after flattening works on."""

    spheres: SphereSet
    triangles: TriangleSet
    materials: MaterialTable
    lights: LightSet
    camera: CameraRig
    source: str = "<scene>"

    @property
    def dtype(self) -> np.dtype:
        """The floating-point type of the geometry."""
        return self.spheres.world_from_object.dtype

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
            spheres=cast(self.spheres),
            triangles=cast(self.triangles),
            materials=cast(self.materials),
            lights=cast(self.lights),
            camera=cast(self.camera),
        )

    def coordinate_scale(self) -> float:
        """The largest absolute world coordinate of any geometry, light or the eye."""
        parts = [np.abs(self.camera.eye).max(initial=0.0)]
        if self.spheres.count:
            lo, hi = self.spheres.bounds()
            parts.append(max(np.abs(lo).max(), np.abs(hi).max()))
        if self.triangles.count:
            parts.append(np.abs(self.triangles.vertices).max())
        if len(self.lights.point_position):
            parts.append(np.abs(self.lights.point_position).max())
        return float(max(parts))


# --------------------------------------------------------------------------------------
# Flattening


@dataclass
class _Collector:
    """Mutable state of one walk over the instance graph."""

    scene: model.Scene
    material_ids: dict[str, int]
    sphere_world: list = field(default_factory=list)
    sphere_material: list = field(default_factory=list)
    triangle_vertices: list = field(default_factory=list)
    triangle_material: list = field(default_factory=list)
    triangle_normals: list = field(default_factory=list)
    ambient: NDArray = field(default_factory=lambda: np.zeros(3))
    directional: list = field(default_factory=list)
    point: list = field(default_factory=list)
    camera: CameraRig | None = None
    meshes: dict = field(default_factory=dict)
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

    out = _Collector(scene, ids)
    _walk(out, root, np.eye(4), smooth)
    if out.camera is None:
        raise SceneError(
            f"no camera is instanced in the rendered group '{root.name}'", scene.render_where
        )
    return World(
        spheres=_sphere_set(out),
        triangles=_triangle_set(out, smooth),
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


def _walk(out: _Collector, group: model.Group, parent: NDArray, smooth: bool) -> None:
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
        if isinstance(target, model.Group):
            stack.extend((child, m) for child in reversed(target.instances))
        elif isinstance(target, model.Sphere):
            _check_invertible(inst, m, "sphere")
            out.sphere_world.append(m[:3] @ transforms.scale(*[target.radius] * 3))
            out.sphere_material.append(out.material_ids[target.material])
        elif isinstance(target, model.Mesh):
            _check_invertible(inst, m, "mesh")
            _add_mesh(out, target, inst, m, smooth)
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
    else:
        if light.name not in out.warned:
            out.warned.add(light.name)
            warnings.warn(
                f"{light.where}: light '{light.name}' is of type 3 (a spot or area light), "
                "which the course never defined; it is ignored",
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


def _add_mesh(
    out: _Collector, mesh: model.Mesh, inst: model.Instance, m: NDArray, smooth: bool
) -> None:
    from raytracer.scene.obj import read_obj  # meshes are optional work; import late

    if mesh.name not in out.meshes:
        out.meshes[mesh.name] = read_obj(mesh.path, where=mesh.where)
    obj = out.meshes[mesh.name]
    # Transform each vertex once and index it by face: triangles that share a
    # corner then share its bits, which watertight intersection relies on.
    vertices = obj.vertices @ m[:3, :3].T + m[:3, 3]
    out.triangle_vertices.append(vertices[obj.faces])
    out.triangle_material.append(
        np.full(len(obj.faces), out.material_ids[mesh.material], dtype=np.intp)
    )
    if smooth:
        # Normals are covectors: they map by the inverse transpose, then are made
        # unit again, so a non-uniform scale does not skew the interpolation.
        normals = obj.vertex_normals() @ np.linalg.inv(m[:3, :3])
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
        out.triangle_normals.append(normals[obj.faces])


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
    )


def _sphere_set(out: _Collector) -> SphereSet:
    if not out.sphere_world:
        empty = np.zeros((0, 3, 4))
        return SphereSet(empty, empty.copy(), np.zeros(0, dtype=np.intp))
    world = np.array(out.sphere_world)
    linear_inv = np.linalg.inv(world[:, :, :3])
    # x_obj = L^-1 (x - c) = L^-1 x - L^-1 c
    offset = -np.einsum("sij,sj->si", linear_inv, world[:, :, 3])
    return SphereSet(
        world_from_object=world,
        object_from_world=np.concatenate([linear_inv, offset[:, :, None]], axis=2),
        material=np.array(out.sphere_material, dtype=np.intp),
    )


def _triangle_set(out: _Collector, smooth: bool) -> TriangleSet:
    if not out.triangle_vertices:
        return TriangleSet(np.zeros((0, 3, 3)), np.zeros(0, dtype=np.intp))
    normals = np.concatenate(out.triangle_normals) if smooth else None
    return TriangleSet(
        vertices=np.concatenate(out.triangle_vertices),
        material=np.concatenate(out.triangle_material),
        vertex_normals=normals,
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
    )


def load_world(path: str | Path, *, time: float = 0.0, smooth: bool = False) -> World:
    """Parse a scene file and flatten it: ``flatten(load_scene(path, time=time))``."""
    from raytracer.scene import load_scene

    return flatten(load_scene(path, time=time), smooth=smooth)

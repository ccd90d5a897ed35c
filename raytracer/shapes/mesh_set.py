"""The mesh kind: triangles of OBJ files placed by ``Include`` (docs/contract.md section 6).

``(Include name "mesh.obj" (material m))`` defines a mesh; each instance puts
every triangle of it in world space with the instance's matrix (vertices are
transformed once and indexed by face, so triangles that share a corner share its
bits, which watertight intersection relies on). For rays the triangles are one
:class:`TriangleShapes` (the kernel: :mod:`raytracer.shapes.triangles`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import SceneError, SceneWarning
from raytracer.scene import model
from raytracer.scene.syntax import MATERIAL
from raytracer.shapes import registry, triangles
from raytracer.shapes.base import Surface, box_spheres, cast_floats

__all__ = ["TriangleSet", "TriangleShapes"]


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
    uv : (T, 3, 2) float or None
        The OBJ's texture coordinates ``(u, v)`` at the corners, NaN for
        triangles without; None when no textured mesh is placed (docs/textures.md).
    """

    vertices: NDArray
    material: NDArray
    vertex_normals: NDArray | None = None
    uv: NDArray | None = None
    kind: ClassVar[str] = "triangle"

    @property
    def count(self) -> int:
        """Number of triangles."""
        return len(self.material)

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes, ``(lo, hi)``, each ``(T, 3)``."""
        return self.vertices.min(axis=1), self.vertices.max(axis=1)

    def astype(self, dtype: DTypeLike) -> TriangleSet:
        """The same triangles in ``dtype``."""
        return cast_floats(self, dtype)

    def extent(self) -> float:
        """The largest absolute coordinate of any corner."""
        return float(np.abs(self.vertices).max(initial=0.0))

    def smallest_feature(self) -> float:
        """The shortest longest-edge of any triangle of non-zero size."""
        v = self.vertices.astype(np.float64)
        edges = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2).max(axis=1)
        return float(edges[edges > 0].min(initial=np.inf))

    def texcoords(self, prims: NDArray, points: NDArray) -> NDArray:
        """The corners' ``vt`` coordinates interpolated at points on triangles, ``(2, N)``.

        Parameters
        ----------
        prims : (N,) intp
            Indices of the triangles.
        points : (3, N) float
            World-space hit points on them.

        Returns
        -------
        (2, N) float
            ``b0 uv0 + b1 uv1 + b2 uv2`` with the point's barycentric
            coordinates; NaN where the triangle has no texture coordinates.

        Examples
        --------
        >>> corners = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
        >>> uv = np.array([[[0.0, 0], [1, 0], [0, 1]]])
        >>> t = TriangleSet(corners, np.zeros(1, np.intp), uv=uv)
        >>> t.texcoords(np.zeros(1, np.intp), np.array([[0.25], [0.5], [0.0]])).ravel().tolist()
        [0.25, 0.5]
        """
        if self.uv is None:
            return np.full((2, len(prims)), np.nan)
        v = self.vertices[prims]  # (N, 3 corners, 3)
        b = triangles.point_barycentrics(v[:, 0].T, v[:, 1].T, v[:, 2].T, points)
        uv = self.uv[prims]  # (N, 3 corners, 2)
        return (b[0] * uv[:, 0].T) + (b[1] * uv[:, 1].T) + (b[2] * uv[:, 2].T)

    def shapes(self, first_id: int) -> list:
        """One :class:`TriangleShapes`."""
        return [TriangleShapes.from_world(self, first_id=first_id)]


# --------------------------------------------------------------------------------------
# The form rays use


@dataclass(frozen=True)
class TriangleShapes:
    """World-space triangles as a :class:`~raytracer.shapes.base.Shape`.

    Attributes
    ----------
    ids : (T,) intp
        Global primitive ids.
    material : (T,) intp
        Material id of each triangle.
    vertices : (3, 3, T) float
        ``vertices[k]`` is corner k of every triangle, component-major
        ``(3, T)``; C-contiguous, so a (component, triangle) gather is one flat
        ``take``.
    degenerate : (T,) bool
        Triangles that are never hit (:func:`~raytracer.shapes.triangles.degenerate`).
    normals : (3, 3, T) float or None
        Corner normals in the same layout, for smooth shading; None for flat.
    """

    ids: NDArray
    material: NDArray
    vertices: NDArray
    degenerate: NDArray
    normals: NDArray | None = None
    # Smaller chunks than the round spheres': the watertight test's sheared
    # coordinates and edge functions keep more temporaries alive per element.
    chunk_elements: ClassVar[int] = 1 << 14
    exact_spheres: ClassVar[bool] = False
    convex: ClassVar[bool] = True

    @classmethod
    def from_world(cls, mesh: TriangleSet, first_id: int) -> TriangleShapes:
        """The shape of a world's :class:`TriangleSet`.

        Parameters
        ----------
        mesh : TriangleSet
            Corners ``(T, 3, 3)`` (triangle, corner, component), materials and
            optional corner normals.
        first_id : int
            Global id of the first triangle.
        """
        vertices = np.ascontiguousarray(mesh.vertices.transpose(1, 2, 0))
        normals = mesh.vertex_normals
        if normals is not None:
            normals = np.ascontiguousarray(normals.transpose(1, 2, 0))
        return cls(
            ids=first_id + np.arange(mesh.count, dtype=np.intp),
            material=np.asarray(mesh.material),
            vertices=vertices,
            degenerate=triangles.degenerate(*vertices),
            normals=normals,
        )

    @property
    def smooth(self) -> bool:
        """Whether the triangles shade with interpolated corner normals."""
        return self.normals is not None

    @property
    def v0(self) -> NDArray:
        """Corner 0 of every triangle, ``(3, T)``."""
        return self.vertices[0]

    @property
    def v1(self) -> NDArray:
        """Corner 1 of every triangle, ``(3, T)``."""
        return self.vertices[1]

    @property
    def v2(self) -> NDArray:
        """Corner 2 of every triangle, ``(3, T)``."""
        return self.vertices[2]

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(T, 3)``: exact, as corners are exact floats."""
        return self.vertices.min(axis=0).T, self.vertices.max(axis=0).T

    def bounding_spheres(self) -> tuple[NDArray, NDArray]:
        """The spheres round the triangles' boxes."""
        return box_spheres(*self.bounds())

    def intersect_all(self, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(T, N)`` of N rays on every triangle."""
        return triangles.intersect_all(
            self.vertices, self.degenerate, origins, directions, t_min, t_max
        )

    def intersect_pairs(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(M,)`` of M (triangle, ray) pairs."""
        return triangles.intersect_pairs(
            self.vertices, self.degenerate, prims, origins, directions, t_min, t_max
        )

    def select(self, which: NDArray) -> TriangleShapes:
        """The triangles at local indices ``which`` as a kind of their own."""
        normals = None if self.normals is None else np.ascontiguousarray(self.normals[:, :, which])
        return TriangleShapes(
            ids=self.ids[which],
            material=self.material[which],
            vertices=np.ascontiguousarray(self.vertices[:, :, which]),
            degenerate=self.degenerate[which],
            normals=normals,
        )

    def surface(self, prims, origins, directions, t) -> Surface:
        """Hit points, normals and bands of rays on the triangle each hit."""
        v = self.vertices[:, :, prims]
        normals = None if self.normals is None else self.normals[:, :, prims]
        return triangles.surface(v[0], v[1], v[2], origins, directions, t, normals)


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_include(reader, node, name: str) -> model.Mesh:
    """Read ``(Include name "mesh.obj" (material m))``; the path is resolved here."""
    if len(node.items) < 3:
        raise SceneError(
            'expected a file name in double quotes after the name, e.g. "mesh.obj"',
            node.close or node.open,
        )
    path = reader.file_name(node.items[2], example="mesh.obj")
    subs = reader.subcommands(node.items[3:], "Include", MATERIAL)
    material = reader.material_ref(subs, "include", name, node)
    # A textured material needs the OBJ's vt coordinates (docs/textures.md).
    textured = getattr(reader.definitions[material], "texture", None) is not None
    return model.Mesh(
        name=name,
        path=reader.resolve(path, what="mesh file"),
        material=material,
        where=node.open,
        texcoords=textured,
    )


def written_mesh(mesh: model.Mesh):
    """The :class:`~raytracer.scene.obj.ObjMesh` of a mesh the scene wrote (``corners``)."""
    from raytracer.scene.obj import ObjMesh

    vertices = np.array(mesh.corners, dtype=np.float64).reshape(-1, 3)
    return ObjMesh(vertices, np.arange(len(vertices), dtype=np.intp).reshape(-1, 3))


class _Collector:
    """Mesh instances in world order: their triangles, corners in world space."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.smooth = options.smooth
        self.material_ids = options.material_ids  # for MatMesh's per-face materials
        self.meshes: dict = {}  # each OBJ is read once, however often it is placed
        self.vertices: list[NDArray] = []
        self.material: list[NDArray] = []
        self.normals: list[NDArray] = []
        self.uv: list[NDArray | None] = []  # per instance; None: no vt asked for

    def count(self, mesh: model.Mesh) -> int:
        """Triangles one instance of ``mesh`` adds; the flattener asks before placing any.

        The mesh is read here (once: :meth:`add` finds it read), so that a scene's
        size after instancing is known before anything is built.
        """
        return len(self._mesh(mesh).faces)

    def _mesh(self, mesh: model.Mesh):
        """The :class:`~raytracer.scene.obj.ObjMesh` of a mesh definition, read once."""
        from raytracer.scene.obj import read_obj  # meshes are optional work; import late

        if mesh.name not in self.meshes:
            if mesh.source is not None:  # a group of a MatMesh OBJ, read with the scene
                self.meshes[mesh.name] = mesh.source
            elif mesh.corners is not None:  # written in the scene: (TRI ...)
                self.meshes[mesh.name] = written_mesh(mesh)
            else:
                self.meshes[mesh.name] = read_obj(
                    mesh.path, where=mesh.where, texcoords=mesh.texcoords
                )
                if mesh.texcoords:
                    _warn_without_texcoords(mesh, self.meshes[mesh.name])
        return self.meshes[mesh.name]

    def add(self, mesh: model.Mesh, m: NDArray, material: int, instance) -> None:
        obj = self._mesh(mesh)
        # Transform each vertex once and index it by face: triangles that share a
        # corner then share its bits, which watertight intersection relies on.
        vertices = obj.vertices @ m[:3, :3].T + m[:3, 3]
        self.vertices.append(vertices[obj.faces])
        if mesh.palette:
            ids = np.array([self.material_ids[key] for key in mesh.palette], dtype=np.intp)
            self.material.append(ids[obj.face_material])
        else:
            self.material.append(np.full(len(obj.faces), material, dtype=np.intp))
        textured = mesh.texcoords or bool(mesh.palette)
        self.uv.append(obj.corner_texcoords() if textured else None)
        if self.smooth:
            # Normals are covectors: they map by the inverse transpose, then are
            # made unit again, so a non-uniform scale does not skew the interpolation.
            normals = obj.vertex_normals() @ np.linalg.inv(m[:3, :3])
            length = np.linalg.norm(normals, axis=1, keepdims=True)
            normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
            self.normals.append(normals[obj.faces])

    def finish(self) -> TriangleSet:
        if not self.vertices:
            return TriangleSet(np.zeros((0, 3, 3)), np.zeros(0, dtype=np.intp))
        uv = None
        if any(corners is not None for corners in self.uv):
            uv = np.concatenate(
                [
                    np.full((len(v), 3, 2), np.nan) if corners is None else corners
                    for v, corners in zip(self.vertices, self.uv, strict=True)
                ]
            )
        return TriangleSet(
            vertices=np.concatenate(self.vertices),
            material=np.concatenate(self.material),
            vertex_normals=np.concatenate(self.normals) if self.smooth else None,
            uv=uv,
        )


def _warn_without_texcoords(mesh: model.Mesh, obj) -> None:
    """Warn once per mesh when a textured mesh's OBJ leaves triangles without ``vt``."""
    missing = int((obj.face_texcoords < 0).any(axis=1).sum())
    if missing:
        warnings.warn(
            f"{mesh.where}: {missing} of the {len(obj.faces)} triangles of mesh "
            f"'{mesh.name}' have no texture coordinates (vt) in '{mesh.path}'; they "
            "take the texture's mean colour",
            SceneWarning,
            stacklevel=5,
        )


KIND = registry.register(
    registry.ShapeKind(
        name="triangle",
        command="Include",
        definition=model.Mesh,
        read=read_include,
        collector=_Collector,
        noun="a mesh",
        order=10,
    )
)

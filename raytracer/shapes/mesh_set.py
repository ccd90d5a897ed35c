"""The mesh kind: triangles of OBJ files placed by ``Include`` (docs/contract.md section 6).

``(Include name "mesh.obj" (material m))`` defines a mesh; each instance puts
every triangle of it in world space with the instance's matrix (vertices are
transformed once and indexed by face, so triangles that share a corner share its
bits, which watertight intersection relies on). For rays the triangles are one
:class:`~raytracer.shapes.triangles.TriangleShapes`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import SceneError, SceneWarning
from raytracer.scene import model
from raytracer.shapes import registry
from raytracer.shapes.base import cast_floats

__all__ = ["TriangleSet"]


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
        from raytracer.shapes.triangles import point_barycentrics

        if self.uv is None:
            return np.full((2, len(prims)), np.nan)
        v = self.vertices[prims]  # (N, 3 corners, 3)
        b = point_barycentrics(v[:, 0].T, v[:, 1].T, v[:, 2].T, points)
        uv = self.uv[prims]  # (N, 3 corners, 2)
        return (b[0] * uv[:, 0].T) + (b[1] * uv[:, 1].T) + (b[2] * uv[:, 2].T)

    def shapes(self, first_id: int) -> list:
        """One :class:`~raytracer.shapes.triangles.TriangleShapes`."""
        from raytracer.shapes.triangles import TriangleShapes

        return [TriangleShapes.from_world(self, first_id=first_id)]


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def read_include(reader, node, name: str) -> model.Mesh:
    """Read ``(Include name "mesh.obj" (material m))``; the path is resolved here."""
    from raytracer.scene.parser import MATERIAL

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
    )
)

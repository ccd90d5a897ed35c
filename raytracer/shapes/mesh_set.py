"""The mesh kind: triangles of OBJ files placed by ``Include`` (docs/contract.md section 6).

``(Include name "mesh.obj" (material m))`` defines a mesh; each instance puts
every triangle of it in world space with the instance's matrix (vertices are
transformed once and indexed by face, so triangles that share a corner share its
bits, which watertight intersection relies on). For rays the triangles are one
:class:`~raytracer.shapes.triangles.TriangleShapes`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.errors import SceneError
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
    """

    vertices: NDArray
    material: NDArray
    vertex_normals: NDArray | None = None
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
    return model.Mesh(name=name, path=reader.resolve(path), material=material, where=node.open)


class _Collector:
    """Mesh instances in world order: their triangles, corners in world space."""

    def __init__(self, options: registry.FlattenOptions) -> None:
        self.smooth = options.smooth
        self.meshes: dict = {}  # each OBJ is read once, however often it is placed
        self.vertices: list[NDArray] = []
        self.material: list[NDArray] = []
        self.normals: list[NDArray] = []

    def add(self, mesh: model.Mesh, m: NDArray, material: int, instance) -> None:
        from raytracer.scene.obj import read_obj  # meshes are optional work; import late

        if mesh.name not in self.meshes:
            self.meshes[mesh.name] = read_obj(mesh.path, where=mesh.where)
        obj = self.meshes[mesh.name]
        # Transform each vertex once and index it by face: triangles that share a
        # corner then share its bits, which watertight intersection relies on.
        vertices = obj.vertices @ m[:3, :3].T + m[:3, 3]
        self.vertices.append(vertices[obj.faces])
        self.material.append(np.full(len(obj.faces), material, dtype=np.intp))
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
        return TriangleSet(
            vertices=np.concatenate(self.vertices),
            material=np.concatenate(self.material),
            vertex_normals=np.concatenate(self.normals) if self.smooth else None,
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

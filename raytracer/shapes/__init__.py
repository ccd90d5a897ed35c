"""Primitive kinds: each one a set of arrays and the math of rays against it.

* :mod:`~raytracer.shapes.base`: the contracts every kind implements
  (:class:`~raytracer.shapes.base.ShapeSet` for the world's arrays,
  :class:`~raytracer.shapes.base.Shape` for ray queries);
* :mod:`~raytracer.shapes.registry`: how a kind joins the scene format and the
  world (built-in kinds register themselves below; plugins call
  :func:`~raytracer.shapes.registry.register`);
* one module per kind: :mod:`~raytracer.shapes.sphere_set` (``Sphere``, with the
  kernels in :mod:`~raytracer.shapes.spheres` and
  :mod:`~raytracer.shapes.ellipsoids`), :mod:`~raytracer.shapes.mesh_set`
  (``Include``, with the kernel in :mod:`~raytracer.shapes.triangles`), and the
  kinds of docs/contract.md section 9: :mod:`~raytracer.shapes.cylinder` and
  :mod:`~raytracer.shapes.cone` (sharing :mod:`~raytracer.shapes.axial`),
  :mod:`~raytracer.shapes.lens`, :mod:`~raytracer.shapes.quadric`,
  :mod:`~raytracer.shapes.torus` and :mod:`~raytracer.shapes.superquadric`,
  each with its kernel in a ``*_kernel`` module. These six are imported the first
  time a scene uses their command (:data:`~raytracer.shapes.registry.LAZY`).

Global primitive ids number the world's kinds in the order of
:data:`~raytracer.shapes.registry.BUILT_IN` (spheres first, in world order, then
triangles, then the section 9 kinds), then any plugin kinds.
"""

from raytracer.shapes import registry  # isort: skip
from raytracer.shapes import sphere_set  # isort: skip
from raytracer.shapes import mesh_set  # isort: skip
from raytracer.shapes.base import Shape, ShapeSet, Surface

__all__ = ["Shape", "ShapeSet", "Surface", "mesh_set", "registry", "sphere_set"]

"""Primitive kinds: each one a set of arrays and the math of rays against it.

* :mod:`~raytracer.shapes.base`: the contracts every kind implements
  (:class:`~raytracer.shapes.base.ShapeSet` for the world's arrays,
  :class:`~raytracer.shapes.base.Shape` for ray queries);
* :mod:`~raytracer.shapes.registry`: how a kind joins the scene format and the
  world (built-in kinds register themselves below; plugins call
  :func:`~raytracer.shapes.registry.register`);
* one module per kind: :mod:`~raytracer.shapes.sphere_set` (``Sphere``, with the
  kernels in :mod:`~raytracer.shapes.spheres` and
  :mod:`~raytracer.shapes.ellipsoids`) and :mod:`~raytracer.shapes.mesh_set`
  (``Include``, with the kernel in :mod:`~raytracer.shapes.triangles`).

Global primitive ids number the world's kinds in registration order: spheres
first (in world order), then triangles, then any plugin kinds.
"""

from raytracer.shapes import registry  # isort: skip
from raytracer.shapes import sphere_set  # isort: skip
from raytracer.shapes import mesh_set  # isort: skip
from raytracer.shapes.base import Shape, ShapeSet, Surface

__all__ = ["Shape", "ShapeSet", "Surface", "mesh_set", "registry", "sphere_set"]

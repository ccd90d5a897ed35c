"""Primitive kinds: each one a set of arrays and the math of rays against it.

* :mod:`~raytracer.shapes.base`: the contracts every kind implements
  (:class:`~raytracer.shapes.base.ShapeSet` for the world's arrays,
  :class:`~raytracer.shapes.base.Shape` for ray queries);
* :mod:`~raytracer.shapes.registry`: how a kind joins the scene format and the
  world, and where each kind's ids come (its ``order``); no kind is imported here:
  each registers when a scene first uses its command, found by the registry's
  naming rule (``Torus`` in :mod:`raytracer.shapes.torus`);
* :mod:`~raytracer.shapes.affine`: the base of the kinds that are a canonical solid
  under an affine map: it reads their commands, collects their instances, keeps
  their arrays and maps, and hands their kernels the rays;
* one module per kind: :mod:`~raytracer.shapes.sphere_set` (``Sphere``, with the
  kernels in :mod:`~raytracer.shapes.spheres` and
  :mod:`~raytracer.shapes.ellipsoids`), :mod:`~raytracer.shapes.mesh_set`
  (``Include``, with the kernel in :mod:`~raytracer.shapes.triangles`), and the
  kinds of docs/contract.md section 9: :mod:`~raytracer.shapes.cylinder` and
  :mod:`~raytracer.shapes.cone` (sharing :mod:`~raytracer.shapes.axial`),
  :mod:`~raytracer.shapes.lens`, :mod:`~raytracer.shapes.quadric`,
  :mod:`~raytracer.shapes.torus` and :mod:`~raytracer.shapes.superquadric`,
  each with its kernel in a ``*_kernel`` module.
"""

from raytracer.shapes import registry
from raytracer.shapes.base import Shape, ShapeSet, Surface

__all__ = ["Shape", "ShapeSet", "Surface", "registry"]

"""Primitive kinds: each one a set of arrays and the math of rays against it.

A kind offers the same four things, so that the acceleration structure and the
tracer can treat spheres and triangles alike:

* ``count`` and ``bounds()`` -> ``(lo, hi)``, ``(P, 3)`` boxes for the BVH;
* ``intersect(prims, origins, directions, t_min, t_max)`` -> ``(L, N)`` hit
  distances of N rays on the L primitives ``prims`` (``inf`` where no hit);
* ``surface(prims, origins, directions, t)`` -> :class:`~raytracer.shapes.spheres.Surface`
  of N rays on the primitive each hit;
* ``material``: ``(P,)`` material ids.
"""

from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import NDArray

from raytracer.shapes import spheres
from raytracer.shapes.spheres import Surface
from raytracer.world import SphereSet

__all__ = ["SphereShapes", "Surface"]


@dataclass(frozen=True)
class SphereShapes:
    """Spheres (ellipsoids) as a primitive kind; see :mod:`raytracer.shapes.spheres`."""

    spheres: SphereSet

    @property
    def count(self) -> int:
        """Number of spheres."""
        return self.spheres.count

    @property
    def material(self) -> NDArray:
        """Material id per sphere, ``(S,)``."""
        return self.spheres.material

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes ``(lo, hi)``, each ``(S, 3)``."""
        return self.spheres.bounds()

    def intersect(self, prims, origins, directions, t_min, t_max) -> NDArray:
        """Hit distances ``(L, N)`` of the rays on spheres ``prims`` (slice or ``(L,)``)."""
        return spheres.intersect(
            self.spheres.object_from_world[prims], origins, directions, t_min, t_max
        )

    def surface(self, prims: NDArray, origins, directions, t: NDArray) -> Surface:
        """Hit points, normals and bands of rays on the sphere each hit."""
        s = self.spheres
        return spheres.surface(
            s.world_from_object[prims], s.object_from_world[prims], origins, directions, t
        )


def kinds_of(world) -> list:
    """The primitive kinds a world holds, spheres first, empty kinds left out."""
    out = []
    if world.spheres.count:
        out.append(SphereShapes(world.spheres))
    if world.triangles.count:
        from raytracer.shapes.triangles import TriangleShapes

        out.append(TriangleShapes(world.triangles))
    return out

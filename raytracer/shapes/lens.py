"""The ``Lens`` kind: biconvex lenses, the intersection of two balls, under affine maps.

The scene command ``(Lens name (radius r) (width w) (material m))`` (docs/contract.md
section 9) defines the intersection of the two balls of radius r centred at
``(0, 0, +(r - w/2))`` and ``(0, 0, -(r - w/2))``: a lens of thickness w along z
whose rim, the circle where its two spherical faces meet, has radius
``sqrt(w (r - w/4))``. Defaults r = 1, w = 0.5; ``0 < w <= 2r`` (w = 2r is the
whole ball). Each face's normal is its own sphere's outward normal.

The flattener keeps every instance as the lens of radius 1 under ``M S(r)``
(:class:`LensSet`: ``(P, 3, 4)`` maps and the balls' offset ``k = 1 - w/(2r)``),
and rays meet it in that frame (:mod:`raytracer.shapes.lens_kernel`: the
intersection of the ray's spans in the two balls, each from the stable sphere
quadratic; error bound there). A lens is convex and closed, so shadow rays
leaving it outwards skip it and refraction sees a solid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.scene import transforms
from raytracer.shapes import lens_kernel
from raytracer.shapes.affine import (
    AffineKernel,
    AffineKind,
    AffineSet,
    AffineShapes,
    Given,
    Param,
    column,
    register,
)
from raytracer.shapes.ranges import check_length

__all__ = ["LENS", "Lens", "LensSet", "Lenses", "lens_bounds"]

DEFAULT_RADIUS = 1.0
DEFAULT_WIDTH = 0.5


@dataclass(frozen=True, slots=True)
class Lens:
    """A biconvex lens of ``radius`` and ``width`` centred at the origin, its axis z."""

    name: str
    radius: float
    width: float
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the solid in its own space: its width (at most 2 r)."""
        return float(self.width)


def _check(given: Given) -> dict:
    """The radius positive, the width in ``(0, 2r]``."""
    radius, width = given.values["radius"], given.values["width"]
    if not radius > 0:
        raise SceneError(f"a lens's radius must be positive, got {radius:g}", given.where("radius"))
    check_length(radius, "a lens's radius", given.where("radius"))
    if not 0 < width <= 2 * radius:
        given_text = "" if given.given("width") else " (the default)"
        raise SceneError(
            f"a lens's width must be in (0, 2 radius] = (0, {2 * radius:g}], got {width:g}"
            f"{given_text}",
            given.where("width", "radius"),
        )
    check_length(width, "a lens's width", given.where("width", "radius"))
    return {"radius": radius, "width": width}


# --------------------------------------------------------------------------------------
# The kernel and the world's arrays


class LensKernel(AffineKernel):
    """The lens of radius 1 in object space; see :mod:`raytracer.shapes.lens_kernel`.

    Its column ``k`` is the balls' offset.
    """

    # Two balls' worth of temporaries per element: half the ellipsoids' chunks.
    chunk_elements: ClassVar[int] = 1 << 13

    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances (:func:`.lens_kernel.intersect`)."""
        return lens_kernel.intersect_object(rays.o, rays.d, columns["k"], t_min, t_max)

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.lens_kernel.surface`)."""
        o, d = np.stack(rays.o), np.stack(rays.d)
        inverse = rays.object_from_world
        return lens_kernel.surface_object(world_from_object, inverse, columns["k"], o, d, t)

    def bounds(self, world_from_object, columns):
        """Tight boxes (:func:`lens_bounds`)."""
        return lens_bounds(world_from_object, columns["k"])


class Lenses(AffineShapes):
    """Lenses in the form ray queries use (:class:`LensKernel`)."""


@dataclass(frozen=True)
class LensSet(AffineSet):
    """Every lens instance of a world: the lens of radius 1 under an affine map.

    Attributes
    ----------
    k : (P,) float
        The balls' centres are at ``z = +-k``, ``k = 1 - w / (2 r)`` in ``[0, 1)``.
    """

    k: NDArray = field(metadata=column())
    kind: ClassVar[str] = "lens"
    kernel: ClassVar[AffineKernel] = LensKernel()
    shape_type: ClassVar[type] = Lenses

    def smallest_feature(self) -> float:
        """The thinnest lens's thickness, at its shortest world scale."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        shortest = np.linalg.svd(linear, compute_uv=False)[:, -1] if len(linear) else np.zeros(0)
        return float((shortest * 2 * (1 - self.k.astype(np.float64))).min(initial=np.inf))


def lens_bounds(world_from_object: NDArray, k: NDArray) -> tuple[NDArray, NDArray]:
    """Boxes ``(lo, hi)``, each ``(P, 3)``, of lenses under ``(P, 3, 4)`` maps.

    The support function of the lens along each axis
    (:func:`~raytracer.shapes.lens_kernel.support`), widened by a few ulps of the
    box so that every point the kernel can report lies inside.
    """
    eps = np.finfo(world_from_object.dtype).eps
    centre = world_from_object[:, :, 3]
    half = lens_kernel.support(world_from_object[:, :, :3], k)
    half = half * (1 + 16 * eps) + 16 * eps * np.abs(centre)
    return centre - half, centre + half


def _prepare(definition: Lens) -> tuple[NDArray, dict]:
    r = definition.radius
    # The balls' offset in units of r: 0 for w = 2r (the same ball twice).
    return transforms.scale(r, r, r), {"k": 1.0 - definition.width / (2.0 * r)}


LENS = AffineKind(
    name="lens",
    command="Lens",
    noun="a lens",
    definition=Lens,
    params={"radius": Param("r", DEFAULT_RADIUS), "width": Param("w", DEFAULT_WIDTH)},
    check=_check,
    set_type=LensSet,
    prepare=_prepare,
    order=40,
)
KIND = register(LENS)

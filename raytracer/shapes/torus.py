"""The ``Torus`` kind: POV-Ray's torus, a ring around the y axis, under affine maps.

``(Torus name (major R) (minor r) (material m))`` (SPEC.md section 9) is the surface

    (x^2 + y^2 + z^2 + R^2 - r^2)^2 = 4 R^2 (x^2 + z^2)

in its own frame: the points at distance r from the circle of radius R in the x-z
plane; defaults R = 1, r = 0.25. An instance places it with its world matrix M, as it
places a sphere (any affine M). The solid is where the left side is smaller, and
normals point out of it.

Radii: ``r <= 0``, ``R <= 0`` are located errors (with ``R = 0`` the equation is a
sphere counted twice, with no inside); a tube thinner than ``1e-5 R`` is a located
warning (below the kernel's resolution, it loses hits). ``R = r`` is the horn torus (the tube
touches itself at the centre). ``0 < R < r`` is a spindle torus, supported as the
equation has it: its surface is the outer "apple" and the inner "lemon" (the part
of the tube that crosses the axis), and its solid is the apple with the lemon
hollowed out, so from outside it looks like the apple, and through glass the lemon
shows as a cavity. The two meet at the apexes ``(0, +-sqrt(r^2 - R^2), 0)``, where
the normal is undefined (each side gets its own sheet's normal).

The flattener keeps every instance as the torus of outer radius 1,
``major = R / (R + r)``, ``minor = r / (R + r)``, under ``M S(R + r)``
(:class:`TorusSet`); rays meet it through :class:`Tori` and the kernel in
:mod:`raytracer.shapes.torus_kernel` (a quartic in closed form, shifted to the
ray's foot point, polished by Newton's method on the surface's product form; its
docstring has the error bound). A torus is not convex: a shadow ray leaving it may
meet it again (its inner side is shadowed by the rest of the ring), so
:attr:`Tori.convex` is False and shadow rays test their own torus too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import Location, SceneError
from raytracer.scene import transforms
from raytracer.shapes import torus_kernel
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

__all__ = ["TORUS", "Tori", "Torus", "TorusSet", "torus_bounds"]

DEFAULT_MAJOR = 1.0
DEFAULT_MINOR = 0.25
# The thinnest tube (minor / major) the kernel resolves: thinner ones lose hits, as
# the quartic's two roots across the tube come closer than its closed form separates
# (torus_kernel's error bound); the reader warns.
THINNEST = 1e-5


@dataclass(frozen=True, slots=True)
class Torus:
    """``(Torus name (major R) (minor r) (material m))``: a torus around its y axis."""

    name: str
    major: float
    minor: float
    material: str
    where: Location

    def thinnest(self) -> float:
        """The smallest extent of the solid in its own space: its tube's radius."""
        return float(self.minor)


def torus_bounds(world_from_object: NDArray, major: NDArray, minor: NDArray):
    """Tight boxes ``(lo, hi)``, each ``(P, 3)``, of tori under ``(P, 3, 4)`` maps.

    Notes
    -----
    The torus is the core circle (radius ``major`` in the x-z plane) swept by a ball
    of radius ``minor``; its image's extent along axis i is the sum of the two
    images' (support functions add under Minkowski sums): ``major |(L_i0, L_i2)|``
    for the ellipse and ``minor |L_i|`` for the ellipsoid. A few ulps are added so
    that rounding never makes the box smaller than the torus.
    """
    linear = world_from_object[:, :, :3]
    centre = world_from_object[:, :, 3]
    half = major[:, None] * np.sqrt(linear[:, :, 0] ** 2 + linear[:, :, 2] ** 2)
    half += minor[:, None] * np.sqrt(np.sum(linear**2, axis=2))
    eps = np.finfo(world_from_object.dtype).eps
    half += 8 * eps * (half + np.abs(centre))
    return centre - half, centre + half


class TorusKernel(AffineKernel):
    """The torus of outer radius 1 in object space; see :mod:`raytracer.shapes.torus_kernel`.

    Its columns ``major`` and ``minor`` are the radii there (``R + r = 1``).
    """

    # The quartic keeps about twenty (4, M) temporaries alive: smaller chunks than
    # the spheres' keep them in cache.
    chunk_elements: ClassVar[int] = 1 << 14
    # The quartic is solved in float64 whatever the world's dtype (torus_kernel).
    precision: ClassVar[type] = np.float64

    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances (:func:`.torus_kernel.intersect`)."""
        major, minor = columns["major"], columns["minor"]
        return torus_kernel.intersect_object(rays.o, rays.d, major, minor, t_min, t_max, rays.dtype)

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.torus_kernel.surface`)."""
        o, d = np.stack(rays.o), np.stack(rays.d)
        major, minor, inverse = columns["major"], columns["minor"], rays.object_from_world
        dtype = np.result_type(rays.dtype, t)
        return torus_kernel.surface_object(world_from_object, inverse, major, minor, o, d, t, dtype)

    def bounds(self, world_from_object, columns):
        """Tight boxes (:func:`torus_bounds`)."""
        return torus_bounds(world_from_object, columns["major"], columns["minor"])

    def bounding_spheres(self, world_from_object, columns):
        """``(3, P)`` centres and ``(P,)`` radii: the outer radius 1 under the largest stretch."""
        linear = world_from_object[:, :, :3].astype(np.float64)
        stretch = np.linalg.svd(linear, compute_uv=False)[:, 0] if len(linear) else np.zeros(0)
        radius = (stretch * (1 + 1e-9)).astype(world_from_object.dtype)
        return np.ascontiguousarray(world_from_object[:, :, 3].T), radius


class Tori(AffineShapes):
    """Tori in the form ray queries use (:class:`TorusKernel`).

    Not convex: a shadow ray leaving a torus may meet it again.
    """


@dataclass(frozen=True)
class TorusSet(AffineSet):
    """Every torus instance of a world, as the torus of outer radius 1 under an affine map.

    Attributes
    ----------
    major, minor : (P,) float
        ``R / (R + r)`` and ``r / (R + r)``: the radii in object space.
    """

    major: NDArray = field(metadata=column())
    minor: NDArray = field(metadata=column())
    kind: ClassVar[str] = "torus"
    kernel: ClassVar[AffineKernel] = TorusKernel()
    shape_type: ClassVar[type] = Tori

    def convexity(self) -> bool:
        """False: the inner side of the ring is shadowed by the rest of it."""
        return False

    def smallest_feature(self) -> float:
        """The thinnest tube: ``minor`` times the map's smallest stretch."""
        linear = self.world_from_object[:, :, :3].astype(np.float64)
        if not len(linear):
            return float(np.inf)
        stretch = np.linalg.svd(linear, compute_uv=False)[:, -1]
        return float((self.minor.astype(np.float64) * stretch).min())


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def _check(given: Given) -> dict:
    """Both radii positive; a warning for a tube below the kernel's resolution."""
    major, minor = given.values["major"], given.values["minor"]
    if not minor > 0:
        raise SceneError(
            f"a torus's minor radius must be positive, got {minor:g}", given.where("minor")
        )
    if not major > 0:
        hint = " (with 0 the torus is a sphere counted twice: use a Sphere)" if major == 0 else ""
        raise SceneError(
            f"a torus's major radius must be positive, got {major:g}{hint}", given.where("major")
        )
    for value, key in ((major, "major"), (minor, "minor")):
        check_length(value, f"a torus's {key} radius", given.where(key))
    if minor < THINNEST * major:
        given.warn(
            f"a torus's tube thinner than {THINNEST:g} of its ring is below the kernel's"
            " resolution: some of its hits will be lost",
            given.where("minor"),
        )
    return {"major": major, "minor": minor}


def _prepare(definition: Torus) -> tuple[NDArray, dict]:
    outer = definition.major + definition.minor
    row = {"major": definition.major / outer, "minor": definition.minor / outer}
    return transforms.scale(outer, outer, outer), row


TORUS = AffineKind(
    name="torus",
    command="Torus",
    noun="a torus",
    definition=Torus,
    params={"major": Param("R", DEFAULT_MAJOR), "minor": Param("r", DEFAULT_MINOR)},
    check=_check,
    set_type=TorusSet,
    prepare=_prepare,
    order=60,
)
KIND = register(TORUS)

"""What the ``Cylinder`` and ``Cone`` kinds share: solids about a segment, folded to one frame.

Both commands (docs/contract.md section 9) name a radius r and a segment from
``bottom`` to ``top`` (height ``h = |top - bottom|``, unit axis ``a``). The
definition's frame ``F`` maps the canonical solid of the kind onto it,

    F (x, y, z) = bottom + r x e1 + r y e2 + h z a,

with ``e1, e2, a`` a right-handed orthonormal basis (:func:`frame`), and an
instance's matrix M places it, so every primitive is the canonical solid under
the affine map ``W = M F`` (as a sphere is the unit sphere under ``M S(r)``).
The kernel (:mod:`.axial_kernel`) only ever sees the canonical solid, in object
space.

Here: the frame, the kernel (:class:`AxialKernel`, one per profile and
closedness: closed and open primitives are two shapes, so the kernel never
branches on it per primitive), the world's arrays (:class:`AxialSet`,
subclassed by each kind with its name and profile), and what the two commands
share: their sub-commands and range checks (:func:`axial_kind` declares a kind
on :mod:`.affine`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from raytracer.core.errors import SceneError
from raytracer.shapes.affine import (
    AffineKernel,
    AffineKind,
    AffineSet,
    AffineShapes,
    Given,
    Param,
    column,
)
from raytracer.shapes.axial_kernel import (
    Profile,
    end_disc_bounds,
    intersect,
    inverse_mismatch,
    press_roots,
    surface,
)
from raytracer.shapes.ranges import check_length

__all__ = [
    "AxialKernel",
    "AxialSet",
    "AxialShapes",
    "Profile",
    "axial_kind",
    "end_disc_bounds",
    "frame",
    "press_roots",
]

# A definition whose radius and height differ by more than this factor is a
# needle or a pancake: its frame is as good as singular (the flattener's bar).
_MAX_ASPECT = 1.0 / (64 * np.finfo(np.float64).eps / 2)


# --------------------------------------------------------------------------------------
# The frame of a definition


def frame(bottom, top, radius: float) -> NDArray:
    """The ``(4, 4)`` map of the canonical solid onto a definition's segment and radius.

    Parameters
    ----------
    bottom, top : (3,) float
        The segment's ends (different points).
    radius : float
        Positive.

    Returns
    -------
    (4, 4) float64
        Columns ``r e1``, ``r e2``, ``top - bottom``, ``bottom``: the canonical
        ``z`` runs from bottom (0) to top (1), and ``e1, e2, a`` is right-handed.

    Examples
    --------
    >>> frame((0, 0, 0), (0, 2, 0), 3.0)[:3].round(12).tolist()
    [[0.0, -3.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0], [-3.0, 0.0, 0.0, 0.0]]
    """
    bottom, top = np.asarray(bottom, float), np.asarray(top, float)
    axis = top - bottom
    a = axis / np.linalg.norm(axis)
    # e1: across the axis, from the coordinate axis least parallel to it (a
    # deterministic choice, so one definition always gets the same frame).
    e1 = np.cross(a, np.eye(3)[np.argmin(np.abs(a))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = radius * e1, radius * e2, axis, bottom
    return m


# --------------------------------------------------------------------------------------
# The world's arrays and the form rays use


class AxialKernel(AffineKernel):
    """The canonical solid of one profile, all closed or all open (:mod:`.axial_kernel`).

    Its derived column ``mismatch (3, 4, P)`` is :func:`.axial_kernel.inverse_mismatch`
    of each primitive's maps, worked out once per shape.
    """

    chunk_elements: ClassVar[int] = 1 << 14

    def __init__(self, profile: Profile, closed: bool) -> None:
        self.profile = profile
        self.closed = closed

    # The kernel (axial_kernel) still maps the world rays itself: it takes the maps.
    def intersect(self, rays, columns, t_min, t_max):
        """Hit distances (:func:`.axial_kernel.intersect`)."""
        inverse = rays.object_from_world
        return intersect(
            self.profile, self.closed, inverse, rays.origins, rays.directions, t_min, t_max
        )

    def surface(self, rays, world_from_object, columns, t):
        """Hit points, normals and bands (:func:`.axial_kernel.surface`)."""
        return surface(
            self.profile,
            self.closed,
            world_from_object,
            rays.object_from_world,
            rays.origins,
            rays.directions,
            t,
            columns["mismatch"].transpose(2, 0, 1),
        )

    def bounds(self, world_from_object, columns):
        """Boxes ``(lo, hi)``, each ``(P, 3)``: see :func:`end_disc_bounds`."""
        return end_disc_bounds(world_from_object, self.profile.top_radius)

    def derived(self, world_from_object, object_from_world):
        """``mismatch``, component-major ``(3, 4, P)``."""
        mismatch = inverse_mismatch(world_from_object, object_from_world)
        return {"mismatch": mismatch.transpose(1, 2, 0)}


class AxialShapes(AffineShapes):
    """Canonical solids of one kind, all closed or all open, for ray queries.

    Convex even when open: a line meets the side at most twice, and a shadow ray
    leaving the outside of the side outwards never comes back to it (from the
    inside of an open one the hit is not "outside", so it is not left out).
    """

    @property
    def profile(self) -> Profile:
        """The kind's lateral surface."""
        return self.kernel.profile

    @property
    def closed(self) -> bool:
        """Whether the solids have their end discs."""
        return self.kernel.closed


@dataclass(frozen=True)
class AxialSet(AffineSet):
    """Every instance of one axial kind: the canonical solid under ``(P, 3, 4)`` maps.

    A kind subclasses it with its ``kind`` name and ``profile``.

    Attributes
    ----------
    open : (P,) bool
        Whether each one is open (no caps).
    """

    open: NDArray = field(metadata=column(dtype=bool))
    kind: ClassVar[str] = "axial"
    profile: ClassVar[Any] = None
    shape_type: ClassVar[type] = AxialShapes

    def bounds(self) -> tuple[NDArray, NDArray]:
        """Axis-aligned boxes ``(lo, hi)``, each ``(P, 3)``: see :func:`end_disc_bounds`."""
        return end_disc_bounds(self.world_from_object, self.profile.top_radius)

    def shapes(self, first_id: int) -> list:
        """Closed and open primitives as two shapes, with global ids ``first_id + i``."""
        ids = first_id + np.arange(self.count)
        out = []
        for closed, which in ((True, ~self.open), (False, self.open)):
            if which.any():
                out.append(
                    AxialShapes.of(
                        AxialKernel(self.profile, closed),
                        ids[which],
                        self.world_from_object[which],
                        self.object_from_world[which],
                        self.material[which],
                    )
                )
        return out


# --------------------------------------------------------------------------------------
# The scene command and the flattener


def _check(noun: str, given: Given) -> dict:
    """A positive radius, a segment of some length, not too flat or thin; ``open`` 0 or 1.

    Raises
    ------
    SceneError
        A radius that is not positive, a top equal to the bottom, a radius or
        height below the supported size (:mod:`raytracer.shapes.ranges`), or a
        radius and height so unlike that the solid is flat; located at the
        sub-command.
    """
    where = given.where
    radius = given.values["radius"]
    if not radius > 0:
        raise SceneError(f"a {noun}'s radius must be positive, got {radius:g}", where("radius"))
    check_length(radius, f"a {noun}'s radius", where("radius"))
    bottom, top = given.values["bottom"], given.values["top"]
    height = math.dist(bottom, top)
    if not height > 0:
        raise SceneError(
            f"a {noun}'s top and bottom are the same point {top}: it has no height",
            where("top", "bottom"),
        )
    check_length(height, f"a {noun}'s height (from bottom to top)", where("top", "bottom"))
    if not math.isfinite(height) or max(radius / height, height / radius) > _MAX_ASPECT:
        raise SceneError(
            f"a {noun} of radius {radius:g} and height {height:g} is too flat or too thin to place",
            where("radius", "top", "bottom"),
        )
    is_open = False
    if given.given("open"):
        k = given.values["open"]
        is_open = k == 1.0
        if k not in (0.0, 1.0):
            given.warn(f"(open k) takes 0 or 1, got {k:g}: the {noun} stays closed", where("open"))
    return {"radius": radius, "bottom": bottom, "top": top, "open": is_open}


def _prepare(definition: Any) -> tuple[NDArray, dict]:
    return frame(definition.bottom, definition.top, definition.radius), {"open": definition.open}


def axial_kind(command: str, definition: type, set_type: type, order: int) -> AffineKind:
    """The declaration of ``(Command name (radius r) (top x y z) (bottom x y z) ...)``.

    The command also takes ``(material m)`` and ``(open k)``. Defaults
    (docs/contract.md section 9): radius 1, bottom ``(0, 0, 0)``, top ``(0, 1, 0)``,
    closed. ``definition`` is the kind's frozen dataclass, built
    with the fields ``name, radius, bottom, top, open, material, where``.
    """
    return AffineKind(
        name=set_type.kind,
        command=command,
        noun=f"a {command.lower()}",
        definition=definition,
        params={
            "radius": Param("r", 1.0),
            "top": Param("x y z", (0.0, 1.0, 0.0)),
            "bottom": Param("x y z", (0.0, 0.0, 0.0)),
            "open": Param("k", 0.0),
        },
        check=partial(_check, command.lower()),
        set_type=set_type,
        prepare=_prepare,
        order=order,
    )

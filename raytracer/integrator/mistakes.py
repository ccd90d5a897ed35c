"""The mistakes catalogue as renders: what each common bug of the assignment draws.

Every entry of the catalogue (``shared/MISTAKES.md``, one deviation from the
contract each, defined exactly) is one small, named deviation here, at one of
four seams that a render passes through once:

* ``world``: a transform of the flattened :class:`~raytracer.world.model.World` before
  the plan is made (a light, a material column, the viewport);
* ``plan``: a field of the :class:`~raytracer.integrator.plan.Plan` the integrator branches
  on (the highlight's formula);
* ``aggregate``: a subclass of :class:`~raytracer.accel.aggregate.Aggregate` whose
  queries answer differently (no shadow rays; hit records without offsets);
* ``image``: post-processing of the averaged float image (its rows, its encoding).

A render without a mistake never reaches this module, so the catalogue costs
ordinary renders nothing: no flag is threaded through the kernels.
:data:`MISTAKES` is the table, one :class:`Mistake` per catalogue name, each
with the function or class that makes it, whose docstring quotes the entry.

Decisions where the catalogue leaves a choice:

* ``no-falloff`` also drops the falloff of area lights' samples: the contract
  (section 8) makes each sample a point light, and the buggy point light is the
  one a student's area light reuses. :func:`no_falloff_except_area` is the other
  reading, which :mod:`raytracer.check` tries too.
* ``normals-not-inverse-transpose`` makes the wrong normal the ellipsoid's only
  one (shading, the side a ray arrives from, where spawned rays leave), as a
  student's renderer has it.
* ``no-ray-offset`` keeps every other rule of the contract's spawned rays: a
  point light's shadow ray still runs from the light to the point (and may
  meet the surface the point is on, which is the acne).
* ``gamma-encoded`` encodes the float image, so a ``.npy`` output holds the
  encoded values (not clipped) and the 8-bit outputs clip and round them as
  usual. Per-term images do not add up to an encoded image:
  :func:`raytracer.render_terms` refuses this mistake.
* ``samples-at-corners`` moves the viewport by half a sub-sample cell, which
  puts the regular grid's samples ``((i + 0.5)/k, (j + 0.5)/k)`` exactly at
  ``(i/k, j/k)`` (the viewport is a parallelogram: ``P`` is affine in ``u`` and
  ``v``); with ``--jitter`` it shifts the jittered cells the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.hits import SurfaceHits
from raytracer.core.rays import Rays, ShadowBatch
from raytracer.core.settings import RenderSettings
from raytracer.integrator.plan import Plan, make_plan
from raytracer.lights.penumbra import Blockers
from raytracer.shapes.base import Surface
from raytracer.shapes.sphere_set import EllipsoidKernel, Ellipsoids, SphereSet
from raytracer.world.model import World

STAGES = ("world", "plan", "aggregate", "image")


@dataclass(frozen=True)
class Mistake:
    """One catalogued bug and the seam that makes it.

    Attributes
    ----------
    name : str
        The catalogue's identifier, e.g. ``"no-ambient"``.
    stage : str
        Which seam (one of :data:`STAGES`).
    make : callable or type
        ``world``: ``f(world, settings) -> World``; ``plan``: ``f(plan) -> Plan``;
        ``aggregate``: an :class:`~raytracer.accel.aggregate.Aggregate` subclass;
        ``image``: ``f(image) -> image`` on the ``(H, W, 3)`` float image.
    """

    name: str
    stage: str
    make: Callable[..., Any]

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"{self.name}: stage {self.stage!r} is not one of {STAGES}")

    @property
    def entry(self) -> str:
        """The catalogue entry, as the docstring of :attr:`make` quotes it."""
        return " ".join((self.make.__doc__ or "").split("\n\n")[0].split())


# --------------------------------------------------------------------------------------
# World transforms


def no_ambient(world: World, settings: RenderSettings) -> World:
    """The ambient term `ma·C·A` is left out.

    Done as ``A = 0``: the ambient lights' sum is black, so the plan drops the
    ambient pass.
    """
    return replace(world, lights=replace(world.lights, ambient=np.zeros_like(world.lights.ambient)))


def no_falloff(world: World, settings: RenderSettings) -> World:
    """Point and spot lights are not attenuated by distance: `I` instead of `I/(dist+deaddistance)^falloff` (the spot's cosine power stays).

    Done as ``falloff = 0`` (``x^0 = 1``), for area lights' samples too (each is
    a point light, contract section 8).
    """  # noqa: E501
    return _without_falloff(world, ("point", "spot", "area"))


def no_falloff_except_area(world: World, settings: RenderSettings) -> World:
    """Point and spot lights are not attenuated by distance; area lights' samples still are.

    The other reading of ``no-falloff`` (the entry names point and spot lights
    only): :mod:`raytracer.check` tries both.
    """
    return _without_falloff(world, ("point", "spot"))


def _without_falloff(world: World, kinds: tuple[str, ...]) -> World:
    """The world with the lights of these kinds at ``falloff = 0`` (their sets' column)."""
    sets = tuple(
        replace(s, falloff=np.zeros_like(s.falloff)) if s.kind in kinds else s
        for s in world.lights.kinds
    )
    return replace(world, lights=replace(world.lights, kinds=sets))


def specular_always_white(world: World, settings: RenderSettings) -> World:
    """The specular colour is white, `S = (1,1,1)`, whatever `msm` says.

    Done as ``msm = 0``: ``S = msm C + (1 - msm)(1,1,1)`` is then white.
    """
    m = world.materials
    return replace(world, materials=replace(m, msm=np.zeros_like(m.msm)))


def no_reflection(world: World, settings: RenderSettings) -> World:
    """The mirror term `mr·trace(reflected)` is left out (refraction stays).

    Done as ``mr = 0``; transmitted rays, and their total internal reflection,
    are the refraction's and stay.
    """
    m = world.materials
    return replace(world, materials=replace(m, mr=np.zeros_like(m.mr)))


def directional_reversed(world: World, settings: RenderSettings) -> World:
    """A directional light's `l` is its travel direction instead of its negation (light comes from the other side).

    Done by reversing each directional light's direction of travel.
    """  # noqa: E501
    sets = tuple(
        replace(s, direction=-s.direction) if s.kind == "directional" else s
        for s in world.lights.kinds
    )
    return replace(world, lights=replace(world.lights, kinds=sets))


def samples_at_corners(world: World, settings: RenderSettings) -> World:
    """The k x k sub-samples sit at the corners of their cells, `(i/k, j/k)`, not at the centres `((i+0.5)/k, (j+0.5)/k)`.

    Done by moving the viewport: ``u`` drops by ``0.5 / (k W)`` and ``v`` (which
    grows upwards) rises by ``0.5 / (k H)``, and ``P(u, v)`` is affine in both on
    the viewport's parallelogram, so every corner moves by the same vector.
    """  # noqa: E501
    rig = world.camera
    k, width, height = settings.samples_per_edge, settings.width, settings.height
    along_u = rig.lower_right - rig.lower_left
    along_v = rig.upper_left - rig.lower_left
    shift = along_v * (0.5 / (k * height)) - along_u * (0.5 / (k * width))
    return replace(
        world,
        camera=replace(
            rig,
            lower_left=rig.lower_left + shift,
            lower_right=rig.lower_right + shift,
            upper_left=rig.upper_left + shift,
            upper_right=rig.upper_right + shift,
        ),
    )


class LinearNormalKernel(EllipsoidKernel):
    """The ellipsoid kernel with the normal ``normalize(M3 n_obj)``, not the inverse transpose.

    It is their only normal, as in a student's renderer: it shades, it tells
    which side a ray arrives from, and spawned rays leave along it (by the
    correct error band, which along a tilted normal may not clear the surface).
    """

    def surface(self, rays, world_from_object, columns, t) -> Surface:
        """The correct hit point and band with the normal ``normalize(M3 n_obj)``."""
        right = super().surface(rays, world_from_object, columns, t)
        # On the unit sphere the object-space normal is the point itself.
        p_obj = vecmath.transform_points(rays.object_from_world, right.point)
        wrong, _ = vecmath.safe_normalize(vecmath.transform_vectors(world_from_object, p_obj))
        return Surface(point=right.point, normal=wrong, band=right.band)


LINEAR_NORMAL = LinearNormalKernel()


@dataclass(frozen=True)
class LinearNormalSphereSet(SphereSet):
    """Sphere instances whose ellipsoids take their normals from :class:`LinearNormalKernel`."""

    def shapes(self, first_id: int) -> list:
        """As :meth:`SphereSet.shapes`; round spheres are unchanged (``M3`` is ``r R``)."""
        return [
            replace(s, kernel=LINEAR_NORMAL) if isinstance(s, Ellipsoids) else s
            for s in super().shapes(first_id)
        ]


def normals_not_inverse_transpose(world: World, settings: RenderSettings) -> World:
    """The normal of a transformed sphere is the transform's linear part applied to the object-space normal, `normalize(M3·n_obj)`, instead of the inverse transpose (meshes and other kinds unchanged).

    Done by swapping the world's sphere set for one whose ellipsoids report
    that normal. For a rotation times a uniform scale both normals are the same
    direction, so only non-uniformly scaled (or sheared) spheres change.
    """  # noqa: E501
    shapes = tuple(
        LinearNormalSphereSet(**{f.name: getattr(s, f.name) for f in fields(s) if f.init})
        if isinstance(s, SphereSet)
        else s
        for s in world.shapes
    )
    return replace(world, shapes=shapes)


# --------------------------------------------------------------------------------------
# Plan changes


def blinn_specular(plan: Plan) -> Plan:
    """The specular factor is Blinn's, `max(n·h, 0)^msp` with `h = normalize(l − u)`, instead of `max(−r·u, 0)^msp` (same gating by `l·n > 0` and shadows).

    Done with the plan's ``blinn`` field: the integrator then calls
    :func:`raytracer.integrator.shading.blinn_specular` and
    :func:`raytracer.integrator.shading.blinn_highlight_of_cosines`.
    """  # noqa: E501
    return replace(plan, blinn=True)


# --------------------------------------------------------------------------------------
# Aggregates whose queries answer differently


class Unshadowed(Aggregate):
    """No shadow rays: every light with `l·n > 0` reaches every point (transparent shadows too: visibility is 1).

    Done by an aggregate whose shadow queries find nothing in the way: no
    segment is blocked, every segment lets all of the light through, and no
    primitive blocks an area light's cone (so every pair sees its sample).
    """  # noqa: E501

    def intersect_any(self, rays: ShadowBatch) -> NDArray:
        """Nothing blocks any shadow ray: ``(N,)`` False."""
        return np.zeros(rays.size, dtype=bool)

    def transmittance(self, rays: ShadowBatch, mt: NDArray, tint=None) -> NDArray:
        """All of the light passes: ``(N,)`` ones, ``(3, N)`` with tinted glass."""
        return np.ones(rays.size if tint is None else (3, rays.size))

    def blockers(self, mt: NDArray | None = None) -> Blockers:
        """No primitive as a blocker (radius -inf: every cone misses every one)."""
        found = super().blockers(mt)
        return replace(
            found,
            radius=np.full_like(found.radius, -np.inf),
            solid=np.zeros_like(found.solid),
        )


class Unoffset(Aggregate):
    """Shadow, mirror and transmitted rays start exactly at the hit point with `t_min = 0` (self-intersection speckle, "acne").

    Done by hit records with a zero error band (the spawned origin is the point,
    the range starts at 0, a shadow ray ends at the point) that no primitive is
    left out of (every primitive counts as not convex, so a shadow ray from a
    light may meet the surface it ends on).
    """  # noqa: E501

    def surface(self, rays: Rays, hits: Any) -> SurfaceHits:
        """The hit record with ``band = 0`` and ``convex = False``."""
        at = super().surface(rays, hits)
        return replace(at, band=np.zeros_like(at.band), convex=np.zeros(at.size, dtype=bool))


# --------------------------------------------------------------------------------------
# Post-processing of the float image


def flipped_vertical(image: NDArray) -> NDArray:
    """Image rows in reverse order (row 0 of the file is the bottom of the viewport)."""
    return image[::-1].copy()


GAMMA = 2.2


def gamma_encoded(image: NDArray) -> NDArray:
    """The averaged, non-negative colour is encoded as `c^(1/2.2)` before clipping and 8-bit rounding.

    Negative values (none in an ordinary render) become 0 first.
    """  # noqa: E501
    return np.power(np.maximum(image, 0.0), 1.0 / GAMMA)


# --------------------------------------------------------------------------------------
# The table

MISTAKES: dict[str, Mistake] = {
    m.name: m
    for m in (
        Mistake("no-ambient", "world", no_ambient),
        Mistake("no-shadows", "aggregate", Unshadowed),
        Mistake("no-falloff", "world", no_falloff),
        Mistake("normals-not-inverse-transpose", "world", normals_not_inverse_transpose),
        Mistake("blinn-specular", "plan", blinn_specular),
        Mistake("no-reflection", "world", no_reflection),
        Mistake("specular-always-white", "world", specular_always_white),
        Mistake("no-ray-offset", "aggregate", Unoffset),
        Mistake("flipped-vertical", "image", flipped_vertical),
        Mistake("samples-at-corners", "world", samples_at_corners),
        Mistake("gamma-encoded", "image", gamma_encoded),
        Mistake("directional-reversed", "world", directional_reversed),
    )
}

NAMES: tuple[str, ...] = tuple(MISTAKES)


def lookup(name: str) -> Mistake:
    """The catalogue entry ``name``.

    Raises
    ------
    ValueError
        ``name`` is not in the catalogue; the message lists the names.

    Examples
    --------
    >>> lookup("no-ambient").stage
    'world'
    >>> lookup("no-ambiance")
    Traceback (most recent call last):
    ...
    ValueError: unknown mistake 'no-ambiance'; the catalogued mistakes are no-ambient, ...
    """
    try:
        return MISTAKES[name]
    except KeyError:
        raise ValueError(
            f"unknown mistake {name!r}; the catalogued mistakes are {', '.join(NAMES)}"
        ) from None


def prepare(
    name: str, world: World, settings: RenderSettings
) -> tuple[World, Plan, type[Aggregate]]:
    """The world, the plan and the aggregate class of a render with mistake ``name``.

    Parameters
    ----------
    name : str
        A name of :data:`MISTAKES`.
    world : World
        The scene's arrays, in the render's precision.
    settings : RenderSettings

    Returns
    -------
    world : World
    plan : Plan
    aggregate : type
        :class:`~raytracer.accel.aggregate.Aggregate` or the mistake's subclass of it.
    """
    mistake = lookup(name)
    if mistake.stage == "world":
        world = mistake.make(world, settings)
    plan = make_plan(world, settings)
    if mistake.stage == "plan":
        plan = mistake.make(plan)
    aggregate = mistake.make if mistake.stage == "aggregate" else Aggregate
    return world, plan, aggregate


def finish(name: str | None, image: NDArray) -> NDArray:
    """The float image of a render with mistake ``name`` (None: ``image`` itself)."""
    if name is None:
        return image
    mistake = lookup(name)
    return mistake.make(image) if mistake.stage == "image" else image

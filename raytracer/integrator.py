"""The wavefront loop: a tile's camera rays, bounce by bounce, as array passes.

No recursion and no loop over rays. The live rays of a tile are held as arrays;
each bounce is the same sequence of passes over all of them:

    intersect_closest -> compact to the hits -> surface (points, normals, bands)
    -> shade (ambient; per light: shadow rays via intersect_any, Phong terms)
    -> accumulate into the samples -> spawn mirror rays for hits with mr > 0

and the loop stops at the depth limit or when no ray is left. The colour a hit
adds is ``throughput x local colour``, where ``throughput`` is the product of the
``mr`` of the mirrors the ray came through (SPEC.md: a bounce adds ``mr`` times
the bounce ray's colour, untinted).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer import film, lights, shading, vecmath
from raytracer.camera import Tile, camera_rays
from raytracer.intersect import Geometry, Hits
from raytracer.plan import Plan
from raytracer.stats import Stats
from raytracer.world import World

_FLOAT64 = np.dtype(np.float64)

# Per-term images, in the order they add up to the beauty image.
TERMS = ("ambient", "diffuse", "specular", "reflection")


@dataclass(frozen=True)
class Settings:
    """What to render, apart from the scene.

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    samples : int
        Samples per pixel edge, k: a k x k grid in every pixel (``spp = k * k``).
    depth : int
        Most mirror bounces a camera ray may take (0: none).
    dtype : numpy dtype
        Precision of the geometry and the rays.
    jitter : bool
        Jitter samples inside their grid cells (default: the regular grid).
    seed : int
        Seed of the jitter.
    """

    width: int = 512
    height: int = 512
    samples: int = 2
    depth: int = 3
    dtype: np.dtype = _FLOAT64
    jitter: bool = False
    seed: int = 0

    @property
    def spp(self) -> int:
        """Samples per pixel."""
        return self.samples * self.samples


@dataclass
class _Rays:
    """The live rays of a tile, component-major.

    origin : (3, N) or (3, 1) -- where each ray starts (shared for camera rays)
    direction : (3, N)          -- unit direction
    t_min : (N,) or float       -- hits nearer than this are the surface it left
    throughput : (N,)           -- product of the mirror coefficients so far
    sample : (N,) intp          -- which sample of the tile the ray belongs to
    """

    origin: NDArray
    direction: NDArray
    t_min: NDArray | float
    throughput: NDArray
    sample: NDArray

    def take(self, keep: NDArray) -> _Rays:
        """The rays at indices ``keep``, in order (compaction)."""
        shared = self.origin.shape[1] == 1
        return _Rays(
            origin=self.origin if shared else _pick(self.origin, keep),
            direction=_pick(self.direction, keep),
            t_min=self.t_min if np.ndim(self.t_min) == 0 else _pick(self.t_min, keep),
            throughput=_pick(self.throughput, keep),
            sample=_pick(self.sample, keep),
        )


@dataclass(frozen=True)
class _HitPoints:
    """Compacted hits of one bounce: everything shading needs, per hit."""

    point: NDArray  # (3, M)
    normal: NDArray  # (3, M) unit shading normal, on the incoming ray's side
    leave: NDArray  # (3, M) unit geometric normal on that side: spawned rays go this way
    band: NDArray  # (M,) error band of the point along `leave`
    view: NDArray  # (3, M) unit incoming direction
    material: NDArray  # (M,) material id
    prim: NDArray  # (M,) global primitive id


def render_tile(
    world: World,
    geometry: Geometry,
    plan: Plan,
    settings: Settings,
    tile: Tile,
    *,
    terms: bool = False,
    stats: Stats | None = None,
) -> dict[str, NDArray]:
    """Render one tile.

    Parameters
    ----------
    world : World
        The scene's arrays (materials and lights are read from here).
    geometry : Geometry
        The world's primitives with their acceleration structure.
    plan : Plan
        Which passes to run.
    settings : Settings
    tile : Tile
    terms : bool
        Also return the per-term images (:data:`TERMS`), which sum to the beauty.
    stats : Stats or None
        Counters to add this tile's rays and times to.

    Returns
    -------
    dict of str to (tile.height, tile.width, 3) float64
        ``"beauty"``, and with ``terms`` each name in :data:`TERMS`.
    """
    stats = stats if stats is not None else Stats()
    k = settings.samples
    n_samples = tile.pixels * k * k
    names = TERMS if terms else ("beauty",)
    buffers = {name: np.zeros((3, n_samples)) for name in names}

    with stats.timer("camera"):
        origin, direction, sample = camera_rays(
            world.camera,
            tile,
            (settings.width, settings.height),
            k,
            dtype=settings.dtype,
            jitter_seed=settings.seed if settings.jitter else None,
        )
    stats.count("camera", n_samples)
    rays = _Rays(origin, direction, 0.0, np.ones(n_samples), sample)
    # A viewport point at the eye gives no direction: such a ray sees nothing.
    pointless = ~direction.any(axis=0)
    if pointless.any():
        rays = rays.take(np.flatnonzero(~pointless))

    for bounce in range(plan.depth + 1):
        with stats.timer("closest"):
            hits = geometry.closest(rays.origin, rays.direction, rays.t_min, np.inf)
            found = np.flatnonzero(hits.prim >= 0)
            rays = rays.take(found)
            hits = Hits(_pick(hits.t, found), _pick(hits.prim, found))
        if not found.size:
            break
        with stats.timer("surface"):
            at = _hit_points(geometry, rays, hits)
        ambient, diffuse, specular = _shade(world, geometry, plan, at, stats)
        with stats.timer("accumulate"):
            weight = rays.throughput
            if terms and bounce == 0:
                parts = {"ambient": ambient, "diffuse": diffuse, "specular": specular}
            else:
                key = "reflection" if terms else "beauty"
                parts = {key: ambient + diffuse + specular}
            for name, value in parts.items():
                vecmath.add_columns(buffers[name], rays.sample, weight * value)
        if bounce == plan.depth:
            break
        with stats.timer("bounce"):
            rays = _spawn_mirror_rays(world, plan, rays, at)
        stats.count("bounce", rays.sample.size)
        if not rays.sample.size:
            break

    with stats.timer("film"):
        images = {name: film.box_reduce(b, tile, k) for name, b in buffers.items()}
        if terms:
            images["beauty"] = sum(images[name] for name in TERMS)
    return images


def _hit_points(geometry: Geometry, rays: _Rays, hits: Hits) -> _HitPoints:
    surface = geometry.surface(rays.origin, rays.direction, hits)
    # Turn normals to face the incoming ray (SPEC.md: flipped when it arrives from
    # inside); every spawned ray then leaves on that side of the surface. The
    # geometric normal decides the side; a smooth shading normal follows it.
    flip = np.where(vecmath.dot(surface.geometric, rays.direction) > 0, -1.0, 1.0).astype(
        surface.normal.dtype
    )
    leave = flip * surface.geometric
    normal = flip * surface.normal
    return _HitPoints(
        point=surface.point,
        normal=normal,
        leave=leave,
        band=surface.band,
        view=rays.direction,
        material=geometry.material[hits.prim],
        prim=hits.prim,
    )


def _shade(
    world: World, geometry: Geometry, plan: Plan, at: _HitPoints, stats: Stats
) -> tuple[NDArray, NDArray, NDArray]:
    """The ambient, Lambertian and specular colour of each hit, each ``(3, M)``."""
    m = world.materials
    mat = at.material
    color = m.color.take(mat, axis=0).T
    zeros = np.zeros_like(at.point, dtype=np.float64)
    ambient, diffuse, specular = zeros, zeros.copy(), zeros.copy()
    if plan.ambient:
        with stats.timer("shade"):
            ambient = shading.ambient(color, m.ma[mat], world.lights.ambient[:, None])
    if not (plan.directional or plan.point):
        return ambient, diffuse, specular

    # Only hits that some light term can brighten get shadow rays.
    shadeable = (m.ml[mat] > 0) | (m.ms[mat] > 0)
    L = world.lights
    samples = [
        lights.directional(L.directional_direction[i], L.directional_color[i])
        for i in plan.directional
    ]
    for i in plan.point:
        with stats.timer("shade"):
            samples.append(
                lights.point(
                    L.point_position[i],
                    L.point_color[i],
                    L.point_falloff[i],
                    L.point_deaddistance[i],
                    at.point,
                )
            )
    for light in samples:
        with stats.timer("shade"):
            cos_nl = vecmath.dot(at.normal, light.to_light)
            contributes = (cos_nl > 0) & shadeable
            # The exhaustive plan (for measuring the plan) traces every shadow ray
            # but adds only what the rule above would have let through.
            lit = np.arange(len(cos_nl)) if plan.exhaustive else np.flatnonzero(contributes)
        if not lit.size:
            continue
        with stats.timer("shadow"):
            visible = lit[~_in_shadow(geometry, at, light, lit)]
        stats.count("shadow", lit.size)
        if plan.exhaustive:
            visible = visible[contributes[visible]]
        if not visible.size:
            continue
        with stats.timer("shade"):
            _add_light(m, mat, color, at, light, cos_nl, visible, plan, diffuse, specular)
    return ambient, diffuse, specular


def _in_shadow(geometry: Geometry, at: _HitPoints, light: lights.LightSample, lit: NDArray):
    """Whether the shadow ray between each hit in ``lit`` and the light is blocked.

    Directional light: from the hit, moved off its surface by its error band,
    towards the light, to any distance. Point light: from the light towards the
    hit (occlusion is symmetric, and a shared origin makes the rays of a tile a
    narrow cone, which the BVH traverses as a few packets), leaving out the
    primitive the hit is on (convex: the segment meets it at the hit alone).
    Either way, hits within the point's error band are the surface it sits on,
    or another surface through the same point (the seams of the course's wall
    spheres), not occluders (SPEC.md section 3).
    """
    band = _pick(at.band, lit)
    if light.position is None:
        origin = lights.offset_origin(_pick(at.point, lit), _pick(at.leave, lit), band)
        return geometry.occluded(origin, _columns(light.to_light, lit), band, np.inf)
    return geometry.occluded(
        light.position,
        -_pick(light.to_light, lit),
        _pick(light.margin, lit),
        _pick(light.distance, lit) - 2 * band,
        exclude=_pick(at.prim, lit),
    )


def _add_light(m, mat, color, at, light, cos_nl, visible, plan, diffuse, specular) -> None:
    """Add one light's Lambertian and specular terms at the visible hits."""
    idx = _pick(mat, visible)
    c = _pick(color, visible)
    intensity = _columns(light.intensity, visible)
    if plan.diffuse:
        _add(diffuse, visible, shading.lambert(c, m.ml[idx], intensity, _pick(cos_nl, visible)))
    if plan.specular:
        term = shading.specular(
            c,
            m.ms[idx],
            m.msm[idx],
            m.msp[idx],
            intensity,
            _pick(at.normal, visible),
            _columns(light.to_light, visible),
            _pick(at.view, visible),
        )
        _add(specular, visible, term)


def _pick(v: NDArray, idx: NDArray) -> NDArray:
    """The entries (last axis) at increasing indices ``idx``; all of them: ``v`` itself.

    Every index set here comes from ``np.flatnonzero`` (or a subset of one), so a
    full-length set is the identity, and the gather (the costliest step of shading
    a batch that is lit throughout) can be skipped.
    """
    if len(idx) == v.shape[-1]:
        return v
    return v.take(idx, axis=-1)


def _add(v: NDArray, idx: NDArray, values: NDArray) -> None:
    """``v[:, idx] += values`` for increasing ``idx`` (in place, all at once when full)."""
    if len(idx) == v.shape[-1]:
        v += values
    else:
        vecmath.add_columns(v, idx, values)


def _columns(v: NDArray, idx: NDArray) -> NDArray:
    """Columns ``idx`` of a ``(3, N)`` array; a shared ``(3, 1)`` column is broadcast."""
    if v.shape[1] == 1:
        return np.broadcast_to(v, (3, len(idx)))
    return _pick(v, idx)


def _spawn_mirror_rays(world: World, plan: Plan, rays: _Rays, at: _HitPoints) -> _Rays:
    """Reflected rays from the hits whose material has ``mr > 0``."""
    mr = world.materials.mr[at.material]
    if plan.exhaustive:  # a weight-0 bounce adds 0, but is traced
        keep = np.arange(len(mr))
    else:
        keep = np.flatnonzero(mr * rays.throughput != 0)
    direction, _ = vecmath.safe_normalize(
        vecmath.reflect(_pick(at.view, keep), _pick(at.normal, keep))
    )
    return _Rays(
        origin=lights.offset_origin(
            _pick(at.point, keep), _pick(at.leave, keep), _pick(at.band, keep)
        ),
        direction=direction,
        t_min=_pick(at.band, keep),
        throughput=_pick(rays.throughput, keep) * _pick(mr, keep),
        sample=_pick(rays.sample, keep),
    )

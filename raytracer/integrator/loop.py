"""The wavefront loop: a tile's camera rays, bounce by bounce, as array passes.

No recursion and no loop over rays. The live rays of a tile are held as arrays;
each bounce is the same sequence of passes over all of them:

    intersect_closest -> compact to the hits -> surface (the hit record)
    -> shade (ambient; per light: shadow rays via intersect_any, or the
       transmittance through transparent surfaces, then the Phong terms)
    -> accumulate into the samples
    -> spawn mirror rays for hits with mr > 0 and transmitted rays for hits with
       mt > 0, one batch for both

and the loop stops at the depth limit or when no ray is left. The colour a hit
adds is ``throughput x local colour``, where ``throughput`` is the product of the
``mr`` of the mirrors and the ``mt`` of the transparent surfaces the ray came
through (docs/contract.md: a bounce adds ``mr`` times the mirror ray's colour and
``mt`` times the transmitted ray's, untinted). With tinted glass (the setting
``tint_glass``, :mod:`raytracer.integrator.tint`) a transparent surface weighs by ``mt * C``
per channel instead, and the throughput is ``(3, N)``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.hits import NO_HIT, SurfaceHits
from raytracer.core.rays import REFLECTION, REFRACTION, RayBatch, pick
from raytracer.core.settings import RenderSettings
from raytracer.core.stats import Stats
from raytracer.integrator import film, shading, tint
from raytracer.integrator.camera import Tile, camera_rays
from raytracer.integrator.plan import Plan
from raytracer.lights import penumbra
from raytracer.world.model import World

if TYPE_CHECKING:
    from raytracer.integrator.recording import PassRecorder

# Per-term images, in the order they add up to the beauty image.
TERMS = ("ambient", "diffuse", "specular", "reflection", "refraction")


def render_tile(
    world: World,
    aggregate: Aggregate,
    plan: Plan,
    settings: RenderSettings,
    tile: Tile,
    *,
    terms: bool = False,
    stats: Stats | None = None,
    recorder: PassRecorder | None = None,
) -> dict[str, NDArray]:
    """Render one tile.

    Parameters
    ----------
    world : World
        The scene's arrays (materials and lights are read from here).
    aggregate : Aggregate
        The world's primitives behind their accelerators.
    plan : Plan
        Which passes to run.
    settings : RenderSettings
    tile : Tile
    terms : bool
        Also return the per-term images (:data:`TERMS`), which sum to the beauty.
    stats : Stats or None
        Counters to add this tile's rays and times to.
    recorder : PassRecorder or None
        Told what every pass finds (:mod:`raytracer.integrator.recording`; the ray tree of a
        pixel: :mod:`raytracer.explain`); None, the default, records nothing. The
        images are the same either way.

    Returns
    -------
    dict of str to (tile.height, tile.width, 3) float64
        ``"beauty"``, and with ``terms`` each name in :data:`TERMS`.
    """
    stats = stats if stats is not None else Stats()
    k = settings.samples_per_edge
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
    # The live rays, compacted after every pass; each carries its sample's index
    # and the product of the mirror and transmission coefficients it came through
    # (per channel with tinted glass: (3, N)).
    throughput = np.ones((3, n_samples) if plan.tint else n_samples)
    rays = RayBatch(origin, direction, 0.0, np.inf, throughput, sample, depth=0)
    if terms:
        rays = replace(rays, branch=np.zeros(n_samples, dtype=np.int8))
    if recorder is not None:
        rays = replace(rays, parent=np.full(n_samples, -1), via=np.zeros(n_samples, np.int8))
    # A viewport point at the eye gives no direction: such a ray sees nothing.
    pointless = ~direction.any(axis=0)
    if pointless.any():
        rays = rays.take(np.flatnonzero(~pointless))

    for bounce in range(plan.depth + 1):
        # ---- Nearest hits; rays that escape are done (black) ----
        with stats.timer("closest"):
            hits = aggregate.intersect_closest(rays)
            if recorder is not None:
                recorder.bounce(rays, hits)
            found = np.flatnonzero(hits.prim >= 0)
            rays, hits = rays.take(found), hits.take(found)
        if not found.size:
            break
        with stats.timer("surface"):
            at = aggregate.surface(rays, hits)
        # ---- Local shading, with a shadow ray per hit and light ----
        ambient, diffuse, specular = _shade(world, aggregate, plan, settings, at, stats, recorder)
        if recorder is not None:
            recorder.shaded(ambient, diffuse, specular)
        with stats.timer("accumulate"):
            weight = rays.throughput
            if not terms:
                vecmath.add_columns(
                    buffers["beauty"], rays.sample, weight * (ambient + diffuse + specular)
                )
            elif bounce == 0:
                for name, value in (
                    ("ambient", ambient),
                    ("diffuse", diffuse),
                    ("specular", specular),
                ):
                    vecmath.add_columns(buffers[name], rays.sample, weight * value)
            else:
                _add_by_branch(buffers, rays, weight * (ambient + diffuse + specular))
        if bounce == plan.depth:
            break
        # ---- Bounces: mirror rays (mr > 0) and transmitted rays (mt > 0) ----
        with stats.timer("bounce"):
            mirror = _spawn_mirror_rays(world, plan, rays, at)
        stats.count("bounce", mirror.size)
        if plan.transmission:
            with stats.timer("refraction"):
                transmitted = _spawn_transmitted_rays(world, plan, rays, at)
            stats.count("refraction", transmitted.size)
            mirror = RayBatch.concatenate(mirror, transmitted)
        rays = mirror
        if not rays.size:
            break

    with stats.timer("film"):
        images = {name: film.box_reduce(b, tile, k) for name, b in buffers.items()}
        if terms:
            images["beauty"] = sum(images[name] for name in TERMS)
    return images


def _shade(
    world: World,
    aggregate: Aggregate,
    plan: Plan,
    settings: RenderSettings,
    at: SurfaceHits,
    stats: Stats,
    recorder: PassRecorder | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """The ambient, Lambertian and specular colour of each hit, each ``(3, M)``."""
    m = world.materials
    mat = at.material
    color = m.color.take(mat, axis=0).T
    if world.textures is not None:
        # Textured materials take C from their image at each hit (docs/textures.md).
        with stats.timer("texture"):
            color = world.textures.colors(world, at, color)
    if recorder is not None:
        recorder.surface(at, color)
    zeros = np.zeros_like(at.point, dtype=np.float64)
    ambient, diffuse, specular = zeros, zeros.copy(), zeros.copy()
    if plan.ambient:
        with stats.timer("shade"):
            light = world.lights.ambient[:, None]
            ambient = shading.ambient(color, ma=m.ma[mat], ambient_light=light)
    if not plan.shines:
        return ambient, diffuse, specular

    # Only hits that some light term can brighten get shadow rays.
    shadeable = (m.ml[mat] > 0) | (m.ms[mat] > 0)
    terms = (diffuse, specular)
    tinted = tint.crossing_tint(world) if plan.tint else None
    for kind, index, light in _lights_seen_from(world, plan, settings, at, stats):
        # Each entry of ``light`` is a hit, or for a light sampled by several points
        # a (sample, hit) pair of a block of hits: every sample seen from every hit
        # of the block.
        block = light.block
        with stats.timer("shade"):
            if block is None:
                cos_nl = vecmath.dot(at.normal, light.to_light)
                contributes = (cos_nl > 0) & shadeable
            else:
                n = light.samples
                normal = at.normal[:, block][:, None, :]  # (3, 1, M)
                cos_nl = vecmath.dot(normal, light.to_light.reshape(3, n, -1)).ravel()
                contributes = (cos_nl > 0) & np.tile(shadeable[block], n)
            # The exhaustive plan (for measuring the plan) traces every shadow ray
            # but adds only what the rule above would have let through.
            lit = np.arange(len(cos_nl)) if plan.exhaustive else np.flatnonzero(contributes)
        if recorder is not None:
            recorder.light(kind, index, light, cos_nl)
        if not lit.size:
            continue
        with stats.timer("shadow"):
            traced, seen = lit, None
            if block is not None and not plan.exhaustive:
                traced, seen = _penumbra(aggregate, plan, m, at, light, lit)
            visible, passed = _trace_shadows(
                aggregate, plan, m, at, light, traced, tinted, recorder
            )
            if seen is not None and seen.size:
                # Pairs are shaded by index (_add_sampled_light): no need to sort.
                visible = np.concatenate([seen, visible])
                if passed is not None:
                    ones = np.ones(passed.shape[:-1] + seen.shape, passed.dtype)
                    passed = np.concatenate([ones, passed], axis=-1)
        stats.count("shadow", traced.size, light=kind)
        if traced.size < lit.size:
            stats.decided(lit.size - traced.size, light=kind)
        if plan.exhaustive:
            keep = contributes[visible]
            visible = visible[keep]
            passed = None if passed is None else passed[..., keep]
        if recorder is not None:
            recorder.visible(visible, passed)
        if not visible.size:
            continue
        with stats.timer("shade"):
            # A recorder takes this light's terms apart, then adds them to the sums
            # (x + 0 = x: the sums come out the same).
            into = terms if recorder is None else recorder.fresh(terms)
            if block is not None:
                _add_sampled_light(m, mat, color, at, light, cos_nl, visible, passed, plan, into)
            else:
                intensity = _columns(light.intensity, visible)
                if passed is not None:
                    intensity = intensity * passed
                _add_light(m, mat, color, at, light, intensity, cos_nl, visible, plan, into)
            if recorder is not None:
                recorder.terms(into, terms)
    return ambient, diffuse, specular


def _lights_seen_from(world, plan, settings, at, stats):
    """Each light of the plan as ``(kind, index in the kind's set, LightSample)``.

    Kind by kind in the plan's order, light by light: each kind's set says what
    its light gives the shading points (a light sampled by several points comes
    in blocks of (hit, sample) pairs).
    """
    for kind, indices in plan.lights:
        lights = world.lights.of_kind(kind)
        for i in indices:
            for light in lights.samples(i, at, settings, stats):
                yield kind, i, light


def _trace_shadows(aggregate, plan, m, at, light, lit: NDArray, tinted=None, recorder=None):
    """Which entries ``lit`` of a light see it, and how much of it passes (None: all).

    ``tinted``: tinted glass's factor per crossing, or None
    (:func:`raytracer.integrator.tint.crossing_tint`).

    Returns
    -------
    visible : (V,) intp
        The entries whose shadow ray reaches the light.
    passed : (V,) float, (3, V) with ``tinted``, or None
        The share of the light that reaches them through transparent surfaces
        (None with opaque shadows).
    """
    if not lit.size:
        empty = np.ones((3, 0) if tinted is not None else 0)
        return lit, None if not plan.transparent_shadows else empty
    shadow = light.shadow_rays(at, lit)
    if recorder is not None:
        recorder.shadow_rays(shadow, lit)
    if plan.transparent_shadows:
        passed = aggregate.transmittance(shadow, m.mt, tinted)
        through = passed > 0 if tinted is None else passed.any(axis=0)
        return lit[through], passed[..., through]
    return lit[~aggregate.intersect_any(shadow)], None


def _penumbra(aggregate, plan, m, at, light, lit: NDArray) -> tuple[NDArray, NDArray]:
    """A sampled light's (sample, hit) pairs split by :func:`raytracer.lights.penumbra.classify`.

    Returns
    -------
    traced : (T,) intp
        The pairs of ``lit`` at hits in a penumbra, whose shadow rays are traced.
    seen : (S,) intp
        The pairs at hits that see the whole light (those in its umbra are
        dropped: they see none of it).
    """
    block = light.block
    blockers = aggregate.blockers(m.mt if plan.transparent_shadows else None)
    exclude = np.where(at.alone()[block], at.prim[block], NO_HIT)
    whole, none = penumbra.classify(
        blockers, at.point[:, block], at.band[block], exclude, light.center, light.reach
    )
    hit = lit % (block.stop - block.start)
    return lit[~(whole[hit] | none[hit])], lit[whole[hit]]


def _add_light(m, mat, color, at, light, intensity, cos_nl, visible, plan, terms) -> None:
    """Add one light's Lambertian and specular terms, of ``intensity``, at the visible hits."""
    diffuse, specular = terms
    idx = pick(mat, visible)
    c = pick(color, visible)
    if plan.diffuse:
        term = shading.lambert(c, pick(cos_nl, visible), ml=m.ml[idx], intensity=intensity)
        _add(diffuse, visible, term)
    if plan.specular:
        specular_term = shading.blinn_specular if plan.blinn else shading.specular
        term = specular_term(
            c,
            pick(at.normal, visible),
            _columns(light.to_light, visible),
            pick(at.view, visible),
            ms=m.ms[idx],
            msm=m.msm[idx],
            msp=m.msp[idx],
            intensity=intensity,
        )
        _add(specular, visible, term)


def _add_sampled_light(m, mat, color, at, light, cos_nl, visible, passed, plan, terms) -> None:
    """Add a sampled light's terms, summed over its samples, at a block of hits.

    Every sample has the same colour, so each term is that colour times a sum
    over the samples of scalars (falloff, shadow, cosine), worked out for every
    (sample, hit) pair of the block as ``(N, M)`` arrays with the hit's material
    and geometry broadcast along the samples: no gathers and no scatter-adds
    per pair, and the colour channels enter once per hit, not once per pair.
    """
    diffuse, specular = terms
    block, n = light.block, light.samples
    # Tinted glass passes (3, V) shares: the weights are then per channel, (3, N, M).
    channels = () if passed is None else passed.shape[:-1]
    weight = np.zeros(channels + cos_nl.shape, dtype=light.distance.dtype)
    weight[..., visible] = 1.0 if passed is None else passed
    if light.attenuation is not None:
        weight *= light.attenuation
    weight = weight.reshape((*channels, n, -1))
    cos_nl = cos_nl.reshape(n, -1)
    idx = mat[block]
    c = color[:, block]
    if plan.diffuse:
        lambertian = (weight * np.clip(cos_nl, 0.0, 1.0)).sum(axis=-2)
        diffuse[:, block] += shading.lambert(c, 1.0, ml=m.ml[idx], intensity=light.intensity) * (
            lambertian
        )
    if plan.specular:
        normal, view = at.normal[:, block], at.view[:, block]
        to_view = vecmath.dot(light.to_light.reshape(3, n, -1), view[:, None, :])
        shape_of = (
            shading.blinn_highlight_of_cosines if plan.blinn else shading.highlight_of_cosines
        )
        shape = shape_of(cos_nl, to_view, vecmath.dot(normal, view), msp=m.msp[idx])
        highlight = (weight * shape).sum(axis=-2)
        term = shading.specular_color(c, msm=m.msm[idx]) * light.intensity
        specular[:, block] += m.ms[idx] * term * highlight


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
    return pick(v, idx)


def _spawn_mirror_rays(world: World, plan: Plan, rays: RayBatch, at: SurfaceHits) -> RayBatch:
    """Reflected rays from the hits whose material has ``mr > 0``."""
    mr = world.materials.mr[at.material]
    if plan.exhaustive:  # a weight-0 bounce adds 0, but is traced
        keep = np.arange(len(mr))
    else:
        keep = _carrying(mr * rays.throughput)
    direction, _ = vecmath.safe_normalize(
        vecmath.reflect(pick(at.view, keep), pick(at.normal, keep))
    )
    return _children(rays, at, keep, direction, pick(mr, keep), REFLECTION, same_side=True)


def _spawn_transmitted_rays(world: World, plan: Plan, rays: RayBatch, at: SurfaceHits) -> RayBatch:
    """Transmitted rays from the hits whose material has ``mt > 0`` (docs/contract.md section 7).

    Snell's law with ``mtn`` (``<= 0`` reads as 1): the ray enters where it
    arrived on the outward side of the surface (``eta = 1 / mtn``) and leaves
    where it arrived from inside (``eta = mtn``). Under total internal reflection
    the transmitted share goes along the mirror direction instead, from the near
    side; a refracted ray leaves from the far side (``SurfaceHits.spawn`` picks
    each by the sign of the new direction).
    """
    m = world.materials
    mt = m.mt[at.material]
    if plan.exhaustive:  # as for mirrors: weight-0 rays are traced too
        keep = np.arange(len(mt))
    else:
        keep = _carrying(mt * rays.throughput)
    weight = pick(mt, keep)
    if plan.tint:
        weight = tint.transmitted_weights(world, at, keep, weight)
    mtn = m.mtn[pick(at.material, keep)]
    index = np.where(mtn > 0, mtn, 1.0)
    eta = np.where(pick(at.outward, keep) > 0, 1.0 / index, index)
    direction, _ = vecmath.refract(pick(at.view, keep), pick(at.normal, keep), eta)
    direction, _ = vecmath.safe_normalize(direction)
    return _children(rays, at, keep, direction, weight, REFRACTION, same_side=False)


def _carrying(weight: NDArray) -> NDArray:
    """The rays whose weight, ``(N,)`` or per channel ``(3, N)``, is not zero."""
    return np.flatnonzero(weight != 0 if weight.ndim == 1 else weight.any(axis=0))


def _children(rays, at, keep, direction, weight, kind, *, same_side: bool) -> RayBatch:
    """The bounce rays of hits ``keep`` along unit ``direction``, of ``weight`` each.

    They leave from the hit points off the surface (``SurfaceHits.spawn``: on the
    incoming side when ``same_side``, else by each direction's side), carry their
    parents' throughput times ``weight`` and their samples, one bounce deeper.
    """
    return RayBatch(
        origin=at.spawn(direction, keep, same_side=same_side),
        direction=direction,
        t_min=pick(at.band, keep),
        t_max=np.inf,
        throughput=pick(rays.throughput, keep) * weight,
        sample=pick(rays.sample, keep),
        depth=rays.depth + 1,
        branch=_branch(rays, keep, kind),
        parent=None if rays.parent is None else keep,
        via=None if rays.parent is None else np.full(len(keep), kind, dtype=np.int8),
    )


def _branch(rays: RayBatch, keep: NDArray, kind: int) -> NDArray | None:
    """The term bounce rays from hits ``keep`` add to: their parents', or ``kind`` at first."""
    if rays.branch is None:
        return None
    parent = pick(rays.branch, keep)
    return np.where(parent == 0, np.int8(kind), parent) if rays.depth == 0 else parent


def _add_by_branch(buffers: dict, rays: RayBatch, values: NDArray) -> None:
    """Add what bounce rays found to the reflection or the refraction image."""
    for name, kind in (("reflection", REFLECTION), ("refraction", REFRACTION)):
        mine = np.flatnonzero(rays.branch == kind)
        if mine.size:
            vecmath.add_columns(buffers[name], rays.sample[mine], values[:, mine])

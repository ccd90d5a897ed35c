"""The effects plan: simulate only what a scene calls for.

Computed once from the world arrays and the settings, before any ray is traced,
the plan names the passes a render runs. Each rule drops work whose result is
exactly zero, so skipping never changes the image:

* ``ambient``: some material has ``ma > 0`` and the ambient light is not black;
* ``diffuse`` / ``specular``: some material has ``ml > 0`` / ``ms > 0`` and there
  is a directional or point light that is not black;
* ``directional`` / ``point`` / ``area`` / ``spot`` light passes (with their
  shadow rays): lights of that kind that are not black exist, and some material
  has ``ml > 0`` or ``ms > 0``; a spot light's cone factor is worked out in its
  own pass only, so a scene without spot lights never computes one;
* ``transmission``: a pass of transmitted rays, where some material has
  ``mt > 0`` (and the settings do not turn transmission off);
* ``transparent_shadows``: shadow rays measure what transparent surfaces let
  through, where some material has ``mt > 0``; else any hit blocks (the
  any-hit query, cheaper);
* ``depth``: the bounce limit, 0 (no bounce pass) unless the settings allow
  bounces and some material has ``mr > 0``, or ``mt > 0`` with transmission.

The same rule applies ray by ray inside the passes (no shadow ray where
``n.l <= 0`` or for a material with ``ml = ms = 0``; a bounce only from hits with
``mr > 0``, a transmitted ray only from hits with ``mt > 0``). The setting
``exhaustive`` turns every pass on and every ray-level rule off, for measuring
what the plan saves; the image is the same.

Every field is a branch the integrator takes; nothing here is only a label.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from raytracer.settings import RenderSettings
from raytracer.world import World


@dataclass(frozen=True)
class Plan:
    """Which passes a render runs, and for which lights.

    Attributes
    ----------
    ambient, diffuse, specular : bool
        Whether the term is computed at all (see the module docstring).
    directional, point, area, spot : tuple of int
        The lights of each kind that get a pass (black lights are dropped).
    depth : int
        Bounce limit in effect (0: no bounce pass).
    exhaustive : bool
        Also skip nothing ray by ray: shadow rays from every hit to every light,
        bounces from every hit (with weight 0 where ``mr = 0``).
    blinn : bool
        Draw highlights with Blinn's half vector instead of the contract's
        mirror vector: only the catalogued mistake ``blinn-specular`` sets it
        (:mod:`raytracer.mistakes`).
    """

    ambient: bool
    diffuse: bool
    specular: bool
    directional: tuple[int, ...]
    point: tuple[int, ...]
    depth: int
    area: tuple[int, ...] = ()
    spot: tuple[int, ...] = ()
    transmission: bool = False
    transparent_shadows: bool = False
    exhaustive: bool = False
    blinn: bool = False

    @property
    def effects(self) -> list[str]:
        """Names of the passes that run, in a fixed order."""
        names = ["camera"]
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("depth", "exhaustive", "blinn"):
                continue
            if f.name in ("directional", "point", "area", "spot"):
                if value:
                    names.append(f"{f.name}_lights")
                    names.append(f"{f.name}_shadows")
            elif value:
                names.append(f.name)
        if self.depth:
            names.append("bounce")
        return names

    def __str__(self) -> str:
        lights = (
            f"{len(self.directional)} directional, {len(self.point)} point, {len(self.area)} area"
        )
        if self.spot:  # the kind only students' Berkeley files have: named when there
            lights += f", {len(self.spot)} spot"
        return f"passes: {', '.join(self.effects)} ({lights} light(s), depth {self.depth})"


def make_plan(world: World, settings: RenderSettings) -> Plan:
    """Decide the passes for a world and the render settings.

    Parameters
    ----------
    world : World
    settings : RenderSettings
        Its ``depth`` is the bounce limit; with ``exhaustive`` every pass and every
        light run whatever the scene (the benchmark's baseline); the image is the
        same.

    Examples
    --------
    >>> from raytracer.scene import parse_scene
    >>> from raytracer.world import flatten
    >>> from raytracer.settings import RenderSettings
    >>> w = flatten(parse_scene('''(Material m (color 1 1 1) (ma 1))
    ...   (Sphere s (material m)) (Light a (type 0) (color 1 1 1)) (Camera c)
    ...   (G g (I c1 c) (I a1 a) (I s1 s (T 0 0 5))) (Render g)'''))
    >>> make_plan(w, RenderSettings()).effects
    ['camera', 'ambient']
    """
    m, lights = world.materials, world.lights
    depth = settings.depth
    has_geometry = world.primitive_count > 0
    used = _used_materials(world)

    def some(column: NDArray) -> bool:
        return bool(np.any(column[used] != 0))

    directional = tuple(
        int(i) for i in np.flatnonzero(np.any(lights.directional_color != 0, axis=1))
    )
    point = tuple(int(i) for i in np.flatnonzero(np.any(lights.point_color != 0, axis=1)))
    area = tuple(int(i) for i in np.flatnonzero(np.any(lights.area_color != 0, axis=1)))
    spot = tuple(int(i) for i in np.flatnonzero(np.any(lights.spot_color != 0, axis=1)))
    transparent = settings.transmission and has_geometry and some(m.mt)
    if settings.exhaustive:
        return Plan(
            ambient=True,
            diffuse=True,
            specular=True,
            directional=tuple(range(len(lights.directional_color))),
            point=tuple(range(len(lights.point_color))),
            area=tuple(range(len(lights.area_color))),
            spot=tuple(range(len(lights.spot_color))),
            depth=depth,
            transmission=settings.transmission and depth > 0,
            transparent_shadows=transparent,
            exhaustive=True,
        )
    diffuse = some(m.ml) and bool(directional or point or area or spot)
    specular = some(m.ms) and bool(directional or point or area or spot)
    lit = has_geometry and (diffuse or specular)
    point = point if lit else ()
    area = area if lit else ()
    spot = spot if lit else ()
    transmission = transparent and depth > 0
    bounce = has_geometry and depth > 0 and (some(m.mr) or transmission)
    return Plan(
        ambient=has_geometry and some(m.ma) and bool(np.any(lights.ambient != 0)),
        diffuse=has_geometry and diffuse,
        specular=has_geometry and specular,
        directional=directional if lit else (),
        point=point,
        area=area,
        spot=spot,
        depth=depth if bounce else 0,
        transmission=transmission,
        transparent_shadows=transparent and lit,
    )


def _used_materials(world: World) -> NDArray:
    """Ids of the materials some primitive actually uses."""
    ids = np.concatenate([shapes.material for shapes in world.shapes] or [np.zeros(0, np.intp)])
    return np.unique(ids).astype(np.intp)

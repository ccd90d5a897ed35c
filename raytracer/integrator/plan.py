"""The effects plan: simulate only what a scene calls for.

Computed once from the world arrays and the settings, before any ray is traced,
the plan names the passes a render runs. Each rule drops work whose result is
exactly zero, so skipping never changes the image:

* ``ambient``: some material has ``ma > 0`` and the ambient light is not black;
* ``diffuse`` / ``specular``: some material has ``ml > 0`` / ``ms > 0`` and there
  is a light that shines directly and is not black;
* ``lights``: per light kind, the lights that get a pass (with their shadow
  rays): those that are not black, when some material has ``ml > 0`` or
  ``ms > 0``; a kind's own work (a spot light's cone factor, say) is done in its
  lights' passes only, so a scene without lights of the kind never does it;
* ``transmission``: a pass of transmitted rays, where some material has
  ``mt > 0`` (and the settings do not turn transmission off);
* ``transparent_shadows``: shadow rays measure what transparent surfaces let
  through, where some material has ``mt > 0``; else any hit blocks (the
  any-hit query, cheaper);
* ``tint``: with the setting ``tint_glass`` and a transparent pass, the
  transmitted rays and the transparent shadows are tinted by the colour of the
  surfaces they cross, and a ray's throughput is per channel (else one scalar);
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

from raytracer.core.settings import RenderSettings
from raytracer.world.model import World


@dataclass(frozen=True)
class Plan:
    """Which passes a render runs, and for which lights.

    Attributes
    ----------
    ambient, diffuse, specular : bool
        Whether the term is computed at all (see the module docstring).
    depth : int
        Bounce limit in effect (0: no bounce pass).
    exhaustive : bool
        Also skip nothing ray by ray: shadow rays from every hit to every light,
        bounces from every hit (with weight 0 where ``mr = 0``).
    lights : tuple of (str, tuple of int)
        For each light kind the world has (in the order of
        :attr:`raytracer.world.model.LightSet.kinds`), the lights of the kind that
        get a pass (black lights are dropped), by their index in the kind's set.
    tint : bool
        Tinted glass: throughputs and transparent shadows are per channel.
    blinn : bool
        Draw highlights with Blinn's half vector instead of the contract's
        mirror vector: only the catalogued mistake ``blinn-specular`` sets it
        (:mod:`raytracer.integrator.mistakes`).
    """

    ambient: bool
    diffuse: bool
    specular: bool
    depth: int
    lights: tuple[tuple[str, tuple[int, ...]], ...] = ()
    transmission: bool = False
    transparent_shadows: bool = False
    exhaustive: bool = False
    tint: bool = False
    blinn: bool = False

    @property
    def effects(self) -> list[str]:
        """Names of the passes that run, in a fixed order."""
        names = ["camera"]
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("depth", "exhaustive", "tint", "blinn"):
                continue
            if f.name == "lights":
                for kind, indices in value:
                    if indices:
                        names.append(f"{kind}_lights")
                        names.append(f"{kind}_shadows")
            elif value:
                names.append(f.name)
        if self.depth:
            names.append("bounce")
        return names

    def of_kind(self, kind: str) -> tuple[int, ...]:
        """The lights of kind ``kind`` that get a pass (``()`` with none)."""
        return next((indices for name, indices in self.lights if name == kind), ())

    @property
    def shines(self) -> bool:
        """Whether some light gets a pass."""
        return any(indices for _, indices in self.lights)

    def __str__(self) -> str:
        lights = ", ".join(f"{len(indices)} {kind}" for kind, indices in self.lights) or "no"
        tinted = ", tinted glass" if self.tint else ""
        return f"passes: {', '.join(self.effects)} ({lights} light(s), depth {self.depth}{tinted})"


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
    >>> from raytracer.world.model import flatten
    >>> from raytracer.core.settings import RenderSettings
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

    shining = tuple((s.kind, tuple(int(i) for i in np.flatnonzero(s.lit()))) for s in lights.kinds)
    transparent = settings.transmission and has_geometry and some(m.mt)
    if settings.exhaustive:
        return Plan(
            ambient=True,
            diffuse=True,
            specular=True,
            depth=depth,
            lights=tuple((s.kind, tuple(range(s.count))) for s in lights.kinds),
            transmission=settings.transmission and depth > 0,
            transparent_shadows=transparent,
            exhaustive=True,
            tint=settings.tint_glass and transparent,
        )
    direct = any(indices for _, indices in shining)
    diffuse = some(m.ml) and direct
    specular = some(m.ms) and direct
    lit = has_geometry and (diffuse or specular)
    transmission = transparent and depth > 0
    bounce = has_geometry and depth > 0 and (some(m.mr) or transmission)
    return Plan(
        ambient=has_geometry and some(m.ma) and bool(np.any(lights.ambient != 0)),
        diffuse=has_geometry and diffuse,
        specular=has_geometry and specular,
        depth=depth if bounce else 0,
        lights=shining if lit else tuple((kind, ()) for kind, _ in shining),
        transmission=transmission,
        transparent_shadows=transparent and lit,
        tint=settings.tint_glass and (transmission or (transparent and lit)),
    )


def _used_materials(world: World) -> NDArray:
    """Ids of the materials some primitive actually uses."""
    ids = np.concatenate([shapes.material for shapes in world.shapes] or [np.zeros(0, np.intp)])
    return np.unique(ids).astype(np.intp)

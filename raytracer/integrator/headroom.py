"""How large a render's numbers can grow, checked before any ray is traced.

Each number of a scene is inside the supported range (:mod:`raytracer.limits`),
but a pixel multiplies several of them: the object colour C, a coefficient,
a light's colour and its attenuation (at most
:data:`~raytracer.lights.base.MAX_ATTENUATION`), and, bounce after bounce, the ``mr``
and ``mt`` (tinted: ``mt * C``) of the surfaces a ray came through. A scene of
``(mr 1e49)`` mirrors facing each other reaches 1e490 after ten bounces, which
would overflow and render as "floating-point trouble". :func:`check_headroom`
bounds that product from the world's largest values (a bound, not the image's
actual maximum) and refuses the render, naming the values and the fix, when it
could leave the range of the render's precision. Ordinary scenes are far
inside: colours and coefficients near 1 give a bound of about 1e21 (the
attenuation cap) whatever the depth.

Examples
--------
>>> headroom_exponent(color=1.0, coefficient=1.0, light=4.0, lights=3, growth=1.0, depth=3)
20.3
"""

from __future__ import annotations

import math

import numpy as np

from raytracer.integrator.plan import Plan
from raytracer.lights.base import MAX_ATTENUATION
from raytracer.world.model import World

__all__ = ["LIMIT_EXPONENT", "check_headroom", "headroom_exponent"]

# The largest decimal exponent a bound may reach, per precision: float64 ends at
# 1.8e308 and float32 (the shading arithmetic of a float32 render) at 3.4e38; the
# margin covers the sums over lights, samples and bounces the bound leaves out.
LIMIT_EXPONENT = {np.dtype(np.float64): 300.0, np.dtype(np.float32): 36.0}


def headroom_exponent(
    *, color: float, coefficient: float, light: float, lights: int, growth: float, depth: int
) -> float:
    """``log10`` of the bound on a pixel: ``C k L A n`` times ``growth^depth``.

    Parameters
    ----------
    color, coefficient, light : float
        The largest magnitudes of the object colours (and the specular colour
        ``msm C + 1 - msm``), of the coefficients ``ma ml ms``, of the light
        colours (the ambient light among them).
    lights : int
        How many lights there are.
    growth : float
        The largest factor one bounce multiplies by: ``|mr| + |mt|`` of a
        material (with tinted glass ``|mr| + |mt| max|C|``).
    depth : int
        The bounce limit in effect.
    """
    terms = (max(color, 1e-300), max(coefficient, 1e-300), max(light, 1e-300))
    local = sum(math.log10(t) for t in terms) + math.log10(MAX_ATTENUATION * max(lights, 1))
    return round(local + depth * math.log10(max(growth, 1.0)), 1)


def check_headroom(world: World, plan: Plan, dtype: np.dtype) -> None:
    """Refuse a render whose numbers could compound beyond its precision's range.

    Raises
    ------
    ValueError
        With the largest values, the bound and what to lower.
    """
    m, L = world.materials, world.lights

    def largest(*columns) -> float:
        return max((float(np.abs(c).max(initial=0.0)) for c in columns), default=0.0)

    color = largest(m.color)
    specular = max(color, 1.0) * max(largest(m.msm), 1.0) + largest(m.msm)
    colors = (L.colors(), L.ambient)
    lights = len(colors[0]) + 1
    tint = color if plan.tint else 1.0
    growth = max(
        (float(v) for v in np.abs(m.mr) + np.abs(m.mt) * (tint if plan.transmission else 0.0)),
        default=0.0,
    )
    exponent = headroom_exponent(
        color=max(color, specular),
        coefficient=largest(m.ma, m.ml, m.ms),
        light=largest(*colors),
        lights=lights,
        growth=growth,
        depth=plan.depth,
    )
    limit = LIMIT_EXPONENT[np.dtype(dtype)]
    if exponent <= limit:
        return
    name = np.dtype(dtype).name
    bounces = ""
    if plan.depth:
        bounces = f", times up to {growth:.3g} per bounce over {plan.depth} bounces"
    fix = "lower --depth or those values" if plan.depth else "lower those values"
    if name == "float32":
        fix += ", or render in float64 (the default)"
    raise ValueError(
        f"{world.source}: this scene's numbers could compound beyond {name}: colours up to"
        f" {max(color, specular):.3g}, coefficients up to {largest(m.ma, m.ml, m.ms):.3g} and"
        f" lights up to {largest(*colors):.3g}{bounces} reach about 1e{exponent:.0f}"
        f" (docs/robustness.md); {fix}"
    )

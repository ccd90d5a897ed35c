"""Spot lights (the Berkeley dialect's ``(type 2)``): a point light with a cone.

Placed by ``M``, a spot light sits at ``M (origin)`` and points along
``M (0, 0, -1)``, normalised (docs/contract.md section 10). It is a point light
whose ``I`` is scaled by ``cos(theta)^x`` where ``cos(theta) > 0`` and is 0
elsewhere, theta the angle between its axis and the direction from the light to
the point, x its ``(angularfalloff x)``. Its shadow rays are a point light's
(from the light, same accelerators and light buffers).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.core.errors import SceneError
from raytracer.lights import point, registry
from raytracer.lights.base import LightSample, aim, rows
from raytracer.scene.syntax import Arity

KEYS = {
    # The cone exponent (docs/contract.md section 10); a student's
    # (angularfalloff .) reads as 0.
    "angularfalloff": Arity("x", 1, 1, malformed=0.0),
}


def sample(
    position: NDArray,
    axis: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    exponent: float,
    points: NDArray,
) -> point.PointSample:
    """A spot light at ``position (3,)`` aimed along unit ``axis (3,)``, seen from ``points``.

    Parameters
    ----------
    position, axis, color : (3,) float
    falloff, deaddistance : float
    exponent : float
        ``angularfalloff`` x >= 0.
    points : (3, N) float

    Returns
    -------
    PointSample
        :func:`raytracer.lights.point.sample`'s, with the intensity scaled by the
        cone factor ``max(cos theta, 0)^x``, and ``to_light`` zero where the factor is 0.

    Notes
    -----
    ``cos theta = axis . (p - L) / dist = -axis . l``. Outside the cone (``cos theta
    <= 0``, or a factor that underflows to 0) the light sends nothing: ``l`` is
    made zero there, as at the light itself, so ``n.l = 0`` and those points get
    no shadow ray and no term, by the same rule as any light (no separate test
    in the integrator). The cosine, a dot product of unit vectors, may round
    above 1; it is clamped so that a large x cannot make the factor exceed 1
    (docs/robustness.md HC15). ``x = 0`` gives 1 over the whole half-space in
    front (``cos^0 = 1``).

    Examples
    --------
    >>> pts = np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0], [-2.0, -4.0, 1.0]])
    >>> s = sample(np.zeros(3), np.array([0.0, 0.0, -1.0]), np.ones(3), 0.0, 0.0, 2.0, pts)
    >>> s.intensity[0].round(12).tolist()  # on the axis, cos 0.8 off it, behind the light
    [1.0, 0.64, 0.0]
    >>> s.to_light[:, 2].tolist()
    [0.0, 0.0, 0.0]
    """
    light = point.sample(position, color, falloff, deaddistance, points)
    to_light = light.to_light
    axis = np.asarray(axis, dtype=points.dtype)[:, None]
    cos = -vecmath.dot(axis, to_light)
    front = cos > 0
    # The base is 1 behind the light, so that no x makes the discarded power invalid.
    base = np.where(front, np.minimum(cos, 1), 1)
    factor = np.where(front, np.power(base, exponent), 0).astype(points.dtype)
    dark = factor == 0
    if dark.any():
        to_light = np.where(dark, 0, to_light).astype(points.dtype)
    return replace(light, to_light=to_light, intensity=light.intensity * factor)


@dataclass(frozen=True)
class SpotLights(point.PointLights):
    """Placed spot lights: point lights with an aim.

    As :class:`raytracer.lights.point.PointLights` (``position``, ``color``,
    ``falloff``, ``deaddistance``), and the unit ``axis`` ``(K, 3)`` and the cone
    ``exponent`` ``(K,)``.
    """

    axis: NDArray
    exponent: NDArray
    kind = "spot"

    def samples(self, index, at, settings, stats) -> Iterator[LightSample]:
        """Light ``index`` seen from the shading points ``at`` (see :class:`LightArrays`)."""
        with stats.timer("shade"):
            light = sample(
                self.position[index],
                self.axis[index],
                self.color[index],
                self.falloff[index],
                self.deaddistance[index],
                self.exponent[index],
                at.point,
            )
        yield light


class SpotCollector:
    """Each spot light: a point light at ``M (origin)`` aimed along ``M (0, 0, -1)``."""

    def __init__(self) -> None:
        self.placed: list = []

    def add(self, light, matrix: NDArray, instance) -> None:
        """One light instance placed by the ``(4, 4)`` world matrix."""
        color = np.asarray(light.color, dtype=np.float64)
        axis = aim(matrix, instance, "spot")
        exponent = light.param("angularfalloff", 0.0)
        self.placed.append(
            (matrix[:3, 3].copy(), axis, color, light.falloff, light.deaddistance, exponent)
        )

    def finish(self) -> SpotLights:
        """The lights added so far, as the kind's set."""
        p = self.placed
        return SpotLights(
            position=rows([x[0] for x in p]),
            axis=rows([x[1] for x in p]),
            color=rows([x[2] for x in p]),
            falloff=rows([x[3] for x in p], None),
            deaddistance=rows([x[4] for x in p], None),
            exponent=rows([x[5] for x in p], None),
        )


def _exponent(subs) -> float | None:
    """``(angularfalloff x)``, which must not be negative; None when not given."""
    if "angularfalloff" not in subs:
        return None
    sub = subs["angularfalloff"]
    value = float(sub.values[0])
    if value < 0.0:
        raise SceneError("angularfalloff must not be negative", sub.where)
    return value


def read(reader, subs, name: str) -> tuple:
    """The kind's values from its sub-commands (``LightKind.read``)."""
    value = _exponent(subs)
    return (("angularfalloff", 0.0 if value is None else value),)


def stray(reader, subs, name: str, kind: str) -> None:
    """On another kind's light the cone is checked, and warned about: it does nothing."""
    if _exponent(subs) is not None:
        reader.warn(
            f"(angularfalloff ...) shapes only spot lights (the Berkeley dialect's"
            f" type 2); light {name!r} is read as {kind}, so it has no"
            " effect (see --dialect)",
            subs["angularfalloff"].node.open,
        )


KIND = registry.LightKind(
    "spot", {"berkeley": 2}, collector=SpotCollector, keys=KEYS, read=read, stray=stray
)

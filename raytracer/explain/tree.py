"""The ray tree of one pixel: what each sample's camera ray and its bounces found.

One :class:`Node` per ray the renderer traced for the pixel (a camera ray or a
bounce), with what its hit added (the ambient term and, per light, the Lambertian
and specular terms) and its reflected and transmitted children. The integrator
carries a throughput (the product of the ``mr`` and ``mt`` on the way) instead of
recursing; the tree puts the recursion back:

    node.color = ambient + sum over lights (diffuse + specular)
                 + mr * reflected.color + mt * transmitted.color

added in that order, with a missing child counting as black. The values of the
terms are the integrator's own (recorded, not recomputed:
:mod:`raytracer.explain.record`); the pixel's colour is the value the renderer
wrote for it (:attr:`PixelTree.color`), which the mean of the samples' colours
equals to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

BLACK = np.zeros(3)


@dataclass
class Hit:
    """What a ray hit.

    Attributes
    ----------
    prim : int
        Global primitive id.
    kind : str
        Primitive kind (``"sphere"``, ``"triangle"``, ...).
    part : int
        Which primitive of its instance it is (a mesh's triangle number).
    name, where : str
        The instance's name and the ``file:line:col`` of its ``(I ...)`` command.
    target : str
        The definition the instance places.
    t : float
        Distance along the ray.
    point, normal, view : (3,) float64
        Hit point, unit normal turned to face the ray, unit ray direction.
    """

    prim: int
    kind: str
    part: int
    name: str
    where: str
    target: str
    t: float
    point: NDArray = field(default_factory=lambda: BLACK)
    normal: NDArray = field(default_factory=lambda: BLACK)
    view: NDArray = field(default_factory=lambda: BLACK)


@dataclass
class LightTerm:
    """One light seen from one hit: its visibility, terms and the numbers behind them.

    Per-sample arrays have one entry per sample of an area light (one for the
    other kinds).

    Attributes
    ----------
    name, where : str
        The light instance's name and location.
    kind : str
        ``"directional"``, ``"point"``, ``"spot"`` or ``"area"``.
    samples : int
        Points the light is sampled by (1 but for area lights).
    cos_nl : (S,) float64
        ``n.l`` for each sample.
    to_light : (3, S) float64
        Unit direction to each sample.
    intensity : (3, S) float64
        Each sample's intensity at the point, falloff (and a spot's cone) included.
    traced : (S,) bool
        Whether a shadow ray was traced for the sample.
    passed : (S,) float64
        The share of the sample's light that reaches the point: 0 where blocked,
        below the horizon or not traced, the transmittance through glass, else 1.
    blocker, through : list of str or None
        Per sample, the instance name of the first opaque and of the first
        transparent primitive on its shadow ray (None: none, or not traced).
    diffuse, specular : (3,) float64
        The terms the integrator added for this light (summed over its samples).
    """

    name: str
    where: str
    kind: str
    samples: int
    cos_nl: NDArray
    to_light: NDArray
    intensity: NDArray
    traced: NDArray
    passed: NDArray
    blocker: list
    through: list
    diffuse: NDArray = field(default_factory=lambda: BLACK)
    specular: NDArray = field(default_factory=lambda: BLACK)

    @property
    def visibility(self) -> float:
        """The share of the light that reaches the point (mean over samples)."""
        return float(self.passed.mean())


@dataclass
class Material:
    """The coefficients of the material at a hit, and its colour C there."""

    name: str
    color: NDArray
    ma: float
    ml: float
    ms: float
    msp: float
    msm: float
    mr: float
    mt: float


@dataclass
class Node:
    """One ray of the pixel and what it found.

    Attributes
    ----------
    sample : int
        The pixel's sample it belongs to (row-major in the pixel's k x k grid).
    depth : int
        Bounces before it (0: the camera ray).
    via : str or None
        ``"reflected"`` or ``"transmitted"``: how it left its parent (None: camera ray).
    hit : Hit or None
        None where the ray escaped (its colour is black).
    material : Material or None
    ambient : (3,) float64
        ``ma C A`` at the hit.
    lights : list of LightTerm
    reflected, transmitted : Node or None
        The children (None: not traced: ``mr = 0``, ``mt = 0`` or the depth limit).
    local : (3,) float64
        ``ambient + diffuse + specular`` exactly as the integrator summed them.
    color : (3,) float64
        The node's colour (the module docstring's sum).
    """

    sample: int
    depth: int
    via: str | None = None
    hit: Hit | None = None
    material: Material | None = None
    ambient: NDArray = field(default_factory=lambda: BLACK)
    lights: list[LightTerm] = field(default_factory=list)
    reflected: Node | None = None
    transmitted: Node | None = None
    local: NDArray = field(default_factory=lambda: BLACK)
    color: NDArray = field(default_factory=lambda: BLACK)

    @property
    def mr(self) -> float:
        """The weight of the reflected child (0 on a miss)."""
        return self.material.mr if self.material is not None else 0.0

    @property
    def mt(self) -> float:
        """The weight of the transmitted child (0 on a miss)."""
        return self.material.mt if self.material is not None else 0.0

    def add_up(self) -> NDArray:
        """Set and return :attr:`color` from the terms and the children's colours."""
        color = np.array(self.ambient, dtype=np.float64)
        for light in self.lights:
            color = color + (light.diffuse + light.specular)
        for weight, child in ((self.mr, self.reflected), (self.mt, self.transmitted)):
            if child is not None:
                color = color + weight * child.color
        self.color = color if self.hit is not None else BLACK.copy()
        return self.color

    def to_json(self) -> dict[str, Any]:
        """The node as the JSON of ``--json`` (see docs/explain.md)."""
        hit = None
        if self.hit is not None:
            hit = {
                "name": self.hit.name,
                "where": self.hit.where,
                "t": float(self.hit.t),
                "point": _floats(self.hit.point),
                "normal": _floats(self.hit.normal),
            }
        return {
            "hit": hit,
            "ambient": _floats(self.ambient),
            "lights": [
                {
                    "name": light.name,
                    "visibility": light.visibility,
                    "diffuse": _floats(light.diffuse),
                    "specular": _floats(light.specular),
                }
                for light in self.lights
            ],
            "reflected": None if self.reflected is None else self.reflected.to_json(),
            "mr": float(self.mr),
            "transmitted": None if self.transmitted is None else self.transmitted.to_json(),
            "mt": float(self.mt),
            "color": _floats(self.color),
        }


@dataclass
class PixelTree:
    """The ray trees of a pixel's samples, and the pixel's value.

    Attributes
    ----------
    pixel : (int, int)
        ``(x, y)``, column and row from the top left.
    samples : list of Node
        One per sample, in the pixel's sample order.
    color : (3,) float64
        The pixel's linear colour as the renderer computes it (the ``.npy``
        output holds it in float32): the mean of the samples' colours, to rounding.
    rgb8 : (3,) uint8
        Its 8-bit value, as the ``.png`` output holds it.
    spp, depth : int
        The render settings that made the tree.
    ambient_light : (3,) float64
        A, the sum of the scene's ambient lights.
    """

    pixel: tuple[int, int]
    samples: list[Node]
    color: NDArray
    rgb8: NDArray
    spp: int = 1
    depth: int = 0
    ambient_light: NDArray = field(default_factory=lambda: BLACK)

    def mean_of_samples(self) -> NDArray:
        """``(3,)`` the plain mean of the samples' colours."""
        return np.mean([node.color for node in self.samples], axis=0)

    def to_json(self) -> dict[str, Any]:
        """``{"pixel", "samples", "color", "rgb8"}`` (docs/explain.md)."""
        return {
            "pixel": [int(v) for v in self.pixel],
            "samples": [node.to_json() for node in self.samples],
            "color": _floats(self.color),
            "rgb8": [int(v) for v in self.rgb8],
        }


def _floats(v: NDArray) -> list[float]:
    return [float(x) for x in np.asarray(v).ravel()]

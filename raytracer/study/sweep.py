"""What a study renders: the knobs, their values, and one setting per point.

A :class:`Setting` is one point of the study: the six render options that trade
accuracy for time. :func:`sweep` varies each knob alone around :data:`BASELINE`;
:data:`REFERENCE` is the converged image every point is compared with. A row of
the study carries its setting in the columns :data:`SETTING_COLUMNS`, which
:func:`describe` and :func:`short_label` put into words.

:func:`grid` instead takes the full product of the accuracy knobs (samples per
pixel x depth x light samples x precision), so that the Pareto front and the
cheapest setting per quality level are found over combinations.

The light samples matter only where the scene has an area light: for a scene
without one, :func:`sweep` leaves that knob out and every setting's
``light_samples`` is None (the renderer's default, which then changes nothing),
written as an empty CSV cell and left out of :func:`describe`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from raytracer.core.settings import RenderSettings

# The knobs' values, full study and --quick.
SPP = (1, 4, 9, 16, 25, 36, 64)
DEPTHS = (0, 1, 2, 3, 4, 5)
DTYPES = ("float32", "float64")
JITTER = (False, True)
BVH = ("off", "default", "on")
LIGHT_SAMPLES = (1, 4, 16, 64)
QUICK_SPP = (1, 4, 16)
QUICK_DEPTHS = (0, 1, 3)
QUICK_BVH = ("off", "default")
QUICK_LIGHT_SAMPLES = (1, 4, 16)

# What the BVH column means, as RenderSettings.accelerate.
ACCELERATE = {"default": None, "off": False, "on": True}

# Jittered settings use this seed, so that a study is reproducible.
SEED = 0

# The columns of a row that say which setting it is, in CSV order.
SETTING_COLUMNS = ("spp", "depth", "dtype", "jitter", "bvh", "light_samples")


@dataclass(frozen=True)
class Setting:
    """One point of the study: the render options that trade accuracy for time.

    Attributes
    ----------
    spp : int
        Samples per pixel (a perfect square).
    depth : int
        Most mirror bounces.
    dtype : {"float32", "float64"}
        Precision of geometry and rays.
    jitter : bool
        Jittered (seeded with ``SEED``) rather than regular grid samples.
    bvh : {"default", "off", "on"}
        :attr:`~raytracer.core.settings.RenderSettings.accelerate`: None, False, True.
    light_samples : int or None
        Points each area light is sampled by (a perfect square, a grid on its
        square; jittered with ``jitter``). None: the scene has no area light, so
        the renderer's default is used and changes nothing.
    tint_glass : bool
        Tinted glass (:attr:`~raytracer.core.settings.RenderSettings.tint_glass`): no
        knob, but the same in every setting of a study and its reference (the
        study's ``--tint-glass``), so that it measures the scene as it is meant.
    """

    spp: int = 4
    depth: int = 3
    dtype: str = "float64"
    jitter: bool = False
    bvh: str = "default"
    light_samples: int | None = 16
    tint_glass: bool = False

    def render_settings(self, *, size: tuple[int, int], workers: int = 1) -> RenderSettings:
        """The :class:`~raytracer.core.settings.RenderSettings` that render this setting.

        Parameters
        ----------
        size : (int, int)
            ``(width, height)`` of the image.
        workers : int
            Worker processes per render.

        Examples
        --------
        >>> s = Setting(spp=16, bvh="off").render_settings(size=(8, 8))
        >>> s.samples_per_edge, s.accelerate, s.dtype.name, s.light_samples
        (4, False, 'float64', 16)
        """
        light = {} if self.light_samples is None else {"light_samples": self.light_samples}
        return RenderSettings(
            size=size,
            spp=self.spp,
            depth=self.depth,
            dtype=np.dtype(self.dtype),
            jitter=self.jitter,
            seed=SEED,
            workers=workers,
            accelerate=ACCELERATE[self.bvh],
            tint_glass=self.tint_glass,
            **light,
        )

    def describe(self) -> str:
        """The setting in words, e.g. ``'spp 16, depth 3, float64, regular, BVH default'``."""
        return describe(self.__dict__)


BASELINE = Setting()
REFERENCE = Setting(spp=256, depth=8, light_samples=256)
QUICK_REFERENCE = Setting(spp=64, depth=6, light_samples=64)


def for_scene(setting: Setting, *, area_lights: bool) -> Setting:
    """``setting`` as a scene renders it: light samples None where it has no area light.

    Examples
    --------
    >>> for_scene(REFERENCE, area_lights=False).light_samples is None
    True
    >>> for_scene(REFERENCE, area_lights=True).light_samples
    256
    """
    return setting if area_lights else replace(setting, light_samples=None)


def sweep(*, quick: bool = False, area_lights: bool = False) -> list[tuple[str, Setting]]:
    """The settings of a study: each knob varied alone around :data:`BASELINE`.

    Parameters
    ----------
    quick : bool
        The few settings of ``--quick`` instead of the full study.
    area_lights : bool
        The scene has an area light: sweep the light samples too (1, 4, 16, 64;
        1, 4, 16 with ``quick``). Without one they cannot change the image, so
        the knob is left out and every setting's ``light_samples`` is None.

    Returns
    -------
    list of (str, Setting)
        ``(knob, setting)`` pairs, knob by knob; the baseline appears once per knob.

    Examples
    --------
    >>> [(knob, s.spp) for knob, s in sweep(quick=True) if knob == "spp"]
    [('spp', 1), ('spp', 4), ('spp', 16)]
    >>> [s.light_samples for knob, s in sweep(area_lights=True) if knob == "light_samples"]
    [1, 4, 16, 64]
    >>> "light_samples" in {knob for knob, _ in sweep()}
    False
    """
    values = {
        "spp": QUICK_SPP if quick else SPP,
        "depth": QUICK_DEPTHS if quick else DEPTHS,
        "dtype": DTYPES,
        "jitter": JITTER,
        "bvh": QUICK_BVH if quick else BVH,
    }
    if area_lights:
        values["light_samples"] = QUICK_LIGHT_SAMPLES if quick else LIGHT_SAMPLES
    base = for_scene(BASELINE, area_lights=area_lights)
    return [(knob, replace(base, **{knob: v})) for knob, vs in values.items() for v in vs]


# The knobs a grid study combines, in the order its settings are listed.
GRID_KNOBS = ("spp", "depth", "light_samples", "dtype")


def grid(*, quick: bool = False, area_lights: bool = False) -> list[tuple[str, Setting]]:
    """The settings of a grid study: every combination of the knobs that trade accuracy.

    Samples per pixel x bounce depth x light samples (only where the scene has an
    area light) x precision, each over the values :func:`sweep` takes it through;
    regular sampling and the default BVH throughout (jitter and the BVH are no
    accuracy-for-time trade along these axes: the BVH changes only time, and
    jitter only the kind of error).

    Returns
    -------
    list of (str, Setting)
        ``("grid", setting)`` pairs, spp slowest, precision fastest.

    Examples
    --------
    >>> points = grid(quick=True)
    >>> len(points), points[0][1].describe()
    (18, 'spp 1, depth 0, float32, regular, BVH default')
    >>> len(grid(quick=True, area_lights=True)), len(grid()), len(grid(area_lights=True))
    (54, 84, 336)
    """
    spp = QUICK_SPP if quick else SPP
    depths = QUICK_DEPTHS if quick else DEPTHS
    light: tuple = (QUICK_LIGHT_SAMPLES if quick else LIGHT_SAMPLES) if area_lights else (None,)
    return [
        ("grid", Setting(spp=s, depth=d, dtype=dtype, light_samples=n))
        for s in spp
        for d in depths
        for n in light
        for dtype in DTYPES
    ]


def grid_label(row: Mapping[str, Any]) -> str:
    """A grid setting in a few words: the values of the knobs a grid combines.

    Examples
    --------
    >>> grid_label({"spp": 16, "depth": 3, "dtype": "float32", "light_samples": None})
    'spp 16, depth 3, float32'
    >>> grid_label({"spp": 1, "depth": 0, "dtype": "float64", "light_samples": 4})
    'spp 1, depth 0, 4 light samples, float64'
    """
    text = f"spp {row['spp']}, depth {row['depth']}"
    n = row.get("light_samples")
    if n is not None:
        text += f", {n} light sample{'' if n == 1 else 's'}"
    return f"{text}, {row['dtype']}"


def setting_of(row: Mapping[str, Any]) -> tuple:
    """The setting columns of a row, as a hashable key (rows of one setting share it)."""
    return tuple(row.get(k) for k in SETTING_COLUMNS)


def describe(row: Mapping[str, Any]) -> str:
    """A row's setting in words.

    Examples
    --------
    >>> describe({"spp": 16, "depth": 3, "dtype": "float32", "jitter": True, "bvh": "off"})
    'spp 16, depth 3, float32, jittered, BVH off'
    >>> describe({**BASELINE.__dict__, "light_samples": 64})
    'spp 4, depth 3, float64, regular, BVH default, 64 light samples'
    >>> describe({**BASELINE.__dict__, "light_samples": 1})
    'spp 4, depth 3, float64, regular, BVH default, 1 light sample'
    """
    sampling = "jittered" if row["jitter"] else "regular"
    text = f"spp {row['spp']}, depth {row['depth']}, {row['dtype']}, {sampling}, BVH {row['bvh']}"
    n = row.get("light_samples")
    if n is not None:
        text += f", {n} light sample{'' if n == 1 else 's'}"
    if row.get("tint_glass"):
        text += ", tinted glass"
    return text


def short_label(row: Mapping[str, Any]) -> str:
    """What distinguishes a row's setting from the baseline, e.g. ``'spp 16'``.

    Examples
    --------
    >>> short_label({"spp": 4, "depth": 0, "dtype": "float64", "jitter": False, "bvh": "default"})
    'depth 0'
    >>> short_label({**BASELINE.__dict__, "light_samples": 1})
    'light samples 1'
    """
    parts = []
    for key in SETTING_COLUMNS:
        value, base = row.get(key), getattr(BASELINE, key)
        # No light samples: a scene without area lights, where they are no knob.
        if value == base or (key == "light_samples" and value is None):
            continue
        if key == "jitter":
            parts.append("jittered" if value else "regular")
        elif key == "dtype":
            parts.append(str(value))
        elif key == "bvh":
            parts.append(f"BVH {value}")
        elif key == "light_samples":
            parts.append(f"light samples {value}")
        else:
            parts.append(f"{key} {value}")
    return ", ".join(parts) or "baseline"

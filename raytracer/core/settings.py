"""The render settings: every option of a render, checked once, in one type.

:func:`raytracer.render`, :func:`raytracer.render_full`, the command line and the
study all build a :class:`RenderSettings` and pass it on; each stage reads the
fields it needs. Values are checked when the settings are made (``ValueError``
names the option), and the values derived from them (the samples per pixel edge,
the image's width and height) are worked out there too, once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class RenderSettings:
    """What to render and how, apart from the scene.

    Attributes
    ----------
    size : (int, int)
        ``(width, height)`` of the image in pixels.
    spp : int
        Samples per pixel; a perfect square, taken as a ``k x k`` grid in every
        pixel (``k = sqrt(spp)``, :attr:`samples_per_edge`).
    depth : int
        Most bounces a camera ray may take (0: none).
    light_samples : int
        Points each area light is sampled by, N: a perfect square, a sqrt(N) x
        sqrt(N) grid on its square (docs/contract.md section 8).
    dtype : numpy.dtype
        Precision of the geometry and the rays: float64 or float32.
    jitter : bool
        Jitter samples inside their grid cells (default: the regular grid).
    seed : int
        Seed of the jitter; the same seed gives the same image.
    workers : int
        Processes that render tiles (1: this process). The image is the same for
        any number.
    memory : int or None
        Bytes one tile may use while it renders (None: the default budget).
    progress : bool or None
        Show a progress bar on stderr (None: when stderr is a terminal).
    transmission : bool
        Render transparent materials (``mt > 0``) as transparent: transmitted
        rays and transparent shadows (docs/contract.md section 7). False renders
        them opaque, as the course's own reference images did.
    tint_glass : bool
        Tinted glass (docs/contract.md section 7): the transmitted term and the
        light of a shadow ray through a transparent surface are multiplied by the
        surface's colour too, per channel (default: untinted, the plain ``mt``).
    accelerate : bool or None
        Build a BVH for primitive kinds with many primitives (None), for every
        kind (True) or for none (False: brute force, the reference the BVH is
        tested against). The image is the same.
    exhaustive : bool
        Run every pass and trace every ray whatever the scene needs (for
        measuring what the effects plan saves). The image is the same.
    mistake : str or None
        Render a catalogued bug instead of the contract (a name of
        :data:`raytracer.integrator.mistakes.MISTAKES`, e.g. ``"no-shadows"``); None, the
        default, renders the contract.

    Examples
    --------
    >>> s = RenderSettings(size=(64, 48), spp=9)
    >>> s.width, s.height, s.samples_per_edge
    (64, 48, 3)
    >>> s.replace(spp=5)
    Traceback (most recent call last):
    ...
    ValueError: spp must be a perfect square (1, 4, 9, 16, ...), got 5
    """

    size: tuple[int, int] = (512, 512)
    spp: int = 4
    depth: int = 3
    light_samples: int = 16
    dtype: np.dtype = _FLOAT64
    jitter: bool = False
    seed: int = 0
    workers: int = 1
    memory: int | None = None
    progress: bool | None = False
    transmission: bool = True
    tint_glass: bool = False
    accelerate: bool | None = None
    exhaustive: bool = False
    mistake: str | None = None
    # Derived once from the fields above.
    width: int = field(init=False, repr=False, compare=False)
    height: int = field(init=False, repr=False, compare=False)
    samples_per_edge: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        width, height = (int(v) for v in self.size)
        if width < 1 or height < 1:
            raise ValueError(f"image size must be at least 1x1, got {width}x{height}")
        spp = int(self.spp)
        k = math.isqrt(max(spp, 0))
        if spp < 1 or k * k != spp:
            raise ValueError(f"spp must be a perfect square (1, 4, 9, 16, ...), got {self.spp}")
        n = int(self.light_samples)
        if n < 1 or math.isqrt(n) ** 2 != n:
            raise ValueError(
                "light_samples must be a perfect square (1, 4, 9, 16, ...), "
                f"got {self.light_samples}"
            )
        if int(self.depth) < 0:
            raise ValueError(f"depth must not be negative, got {self.depth}")
        dtype = np.dtype(self.dtype)
        if dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {dtype}")
        if int(self.workers) < 1:
            raise ValueError(f"workers must be at least 1, got {self.workers}")
        if self.memory is not None and int(self.memory) < 1:
            raise ValueError(f"memory must be a positive number of bytes, got {self.memory}")
        normal = {
            "size": (width, height),
            "spp": spp,
            "depth": int(self.depth),
            "light_samples": n,
            "dtype": dtype,
            "jitter": bool(self.jitter),
            "transmission": bool(self.transmission),
            "tint_glass": bool(self.tint_glass),
            "seed": int(self.seed),
            "workers": int(self.workers),
            "memory": None if self.memory is None else int(self.memory),
            "width": width,
            "height": height,
            "samples_per_edge": k,
        }
        for name, value in normal.items():
            object.__setattr__(self, name, value)

    def replace(self, **changes: Any) -> RenderSettings:
        """The same settings with some fields changed (checked again)."""
        return replace(self, **changes)

    def to_json(self) -> dict[str, Any]:
        """Every option as plain JSON values (what ``--stats`` records of a render).

        Examples
        --------
        >>> RenderSettings(size=(8, 6), spp=1).to_json()["size"]
        [8, 6]
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            if not f.init:
                continue
            value = getattr(self, f.name)
            if f.name == "size":
                value = list(value)
            elif f.name == "dtype":
                value = np.dtype(value).name
            out[f.name] = value
        return out

    @classmethod
    def of(cls, settings: RenderSettings | None = None, **options: Any) -> RenderSettings:
        """``settings`` (default: the defaults) with ``options`` changed.

        Raises
        ------
        TypeError
            An option that is not a field of :class:`RenderSettings`.
        """
        unknown = set(options) - OPTIONS
        if unknown:
            raise TypeError(
                f"unknown render option(s) {', '.join(sorted(unknown))}; "
                f"the options are {', '.join(sorted(OPTIONS))}"
            )
        base = cls() if settings is None else settings
        return replace(base, **options) if options else base


# The fields a caller may set (the derived ones are not options).
OPTIONS = frozenset(f.name for f in fields(RenderSettings) if f.init)


DIALECTS = ("auto", "stanford", "berkeley")


@dataclass(frozen=True)
class SceneOptions:
    """How a scene file is read and flattened: every reading option, in one type.

    :func:`raytracer.load_scene`, :func:`raytracer.parse_scene` and
    :func:`raytracer.flatten` take it (each reads the fields it needs), and so do
    the command line, the frames of an animation and the teaching tools, so that
    every mode reads a file the same way.

    Attributes
    ----------
    time : float
        The value of the expression variable ``t``.
    dialect : {"auto", "stanford", "berkeley"}
        How ``(type k)`` numbers lights (:func:`raytracer.parse_scene`).
    skip_unknown : bool
        Skip unknown top-level commands with a warning each.
    include_path : tuple of Path
        More folders for the files the scene names.
    safe : bool
        Read only files inside the scene's folder and the include paths.
    smooth : bool
        Shade meshes with averaged vertex normals (the flattener's).
    max_primitives : int or None
        The most objects the scene may expand to (None: the default limit).

    Examples
    --------
    >>> SceneOptions(time=2.0).replace(dialect="stanford").reading()["time"]
    2.0
    """

    time: float = 0.0
    dialect: str = "auto"
    skip_unknown: bool = False
    include_path: tuple[Path, ...] = ()
    safe: bool = False
    smooth: bool = False
    max_primitives: int | None = None

    def __post_init__(self) -> None:
        if self.dialect not in DIALECTS:
            raise ValueError(f"dialect must be one of {', '.join(DIALECTS)}, got {self.dialect!r}")
        if not math.isfinite(float(self.time)):
            raise ValueError(f"time must be a finite number, got {self.time}")
        object.__setattr__(self, "time", float(self.time))
        object.__setattr__(self, "include_path", tuple(Path(p) for p in self.include_path))

    def replace(self, **changes: Any) -> SceneOptions:
        """The same options with some fields changed (checked again)."""
        return replace(self, **changes)

    def reading(self) -> dict[str, Any]:
        """The options the scene reader takes, as keyword arguments."""
        return {
            "time": self.time,
            "dialect": self.dialect,
            "skip_unknown": self.skip_unknown,
            "include_path": self.include_path,
            "safe": self.safe,
        }

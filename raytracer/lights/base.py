"""What every light kind gives the renderer: its arrays, and its samples seen from shading points.

A light kind (one module of this package, or a plugin's, see
:mod:`raytracer.lights.registry`) gathers its placed lights into a
:class:`LightArrays` subclass, its typed light set. Seen from a batch of shading
points, light ``i`` of the set yields :class:`LightSample` records, pbrt's
``LightLiSample`` for a whole batch: for each entry the unit direction to the
light, its intensity there, its distance (``inf`` at infinity), and the shadow
rays the entries need. The integrator reads only these fields and calls only
these methods; it never asks which kind a light is.

Two shapes of record exist, told apart by ``block``, not by kind:

* one entry per shading point (``block`` None): a light that is one point or
  one direction as seen from there (directional, point, spot);
* ``samples`` entries per shading point of a ``block`` of the batch, sample-major
  (entry ``s M + m`` is sample s seen from point m): a light sampled by several
  points (area), whose colour is shared by the samples and whose terms are
  summed over them (:class:`PointsSample`).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import DTypeLike, NDArray

from raytracer.core.errors import SceneError
from raytracer.core.hits import NO_HIT, SurfaceHits
from raytracer.core.limits import MAX_MAGNITUDE
from raytracer.core.rays import ShadowBatch, pick

if TYPE_CHECKING:
    from raytracer.core.settings import RenderSettings
    from raytracer.core.stats import Stats
    from raytracer.scene.model import Instance

# A light's attenuation is capped here. It is reached only within a hair of the
# light, e.g. dist + deaddistance < 1e-9 at falloff 2, where the formula heads for
# infinity; the cap keeps every sum finite in float32 output (docs/robustness.md HC14).
MAX_ATTENUATION = 2.0**64
# The colours of a kind that shines no light directly (the ambient kind).
_NO_COLORS = np.zeros((0, 3))

# Shadow rays cast from a light keep this many units of rounding (relative to the
# coordinates involved) away from it, so that a surface the light sits on does
# not shadow it: pbrt stops at (1 - 1e-4); this is the same idea scaled to the
# arithmetic's own error.
SHADOW_MARGIN_ULPS = 64


def attenuation(base: NDArray, falloff: float) -> NDArray:
    """``base^-falloff``, capped at ``MAX_ATTENUATION`` (``base`` is dist + deaddistance)."""
    if falloff > 0:
        # (dist + dd)^-falloff <= MAX_ATTENUATION  <=>  dist + dd >= MAX^(-1/falloff)
        base = np.maximum(base, MAX_ATTENUATION ** (-1.0 / falloff))
        return np.power(base, -falloff)
    # A negative falloff grows with distance: cap it the same way.
    with np.errstate(over="ignore"):
        return np.minimum(np.power(base, -falloff), MAX_ATTENUATION)


@dataclass(frozen=True)
class LightSample(abc.ABC):
    """One light as seen from a batch of shading points: E entries.

    Attributes
    ----------
    to_light : (3, E) or (3, 1) float
        Unit direction from each entry's point to the light (zero where the
        light sends nothing there: ``n.l = 0`` then, and the entry adds nothing).
    intensity : (3, E) or (3, 1) float
        The light's intensity at each entry; with ``attenuation``, one colour
        ``(3, 1)`` that each entry's factor scales.
    distance : (E,) float or float
        Distance from each entry's point to the light (``inf`` at infinity).
    block : slice or None
        None: the E entries are the batch's shading points. Else the M shading
        points of the batch the entries are seen from, E = ``samples`` M of them,
        sample-major, whose terms are summed over the samples.
    samples : int
        Entries per shading point of ``block`` (1 without one).
    attenuation : (E,) float or None
        Each entry's factor of ``intensity`` (None: 1).
    center : (3, 1) float or None
        Where the light is, or the centre of a sphere of radius ``reach`` that
        holds every point the shadow rays start from (None: at infinity).
    reach : float
    """

    to_light: NDArray
    intensity: NDArray
    distance: NDArray | float
    block: slice | None = None
    samples: int = 1
    attenuation: NDArray | None = None
    center: NDArray | None = None
    reach: float = 0.0

    @abc.abstractmethod
    def shadow_rays(self, at: SurfaceHits, entries: NDArray) -> ShadowBatch:
        """The shadow rays of ``entries`` (increasing indices), seen from hits ``at``.

        Hits within a point's error band (``at.band``) are the surface it sits
        on, or another surface through the same point, not occluders
        (docs/contract.md section 3).
        """


@dataclass(frozen=True)
class PointsSample(LightSample):
    """A light sampled at S points seen from a block of M shading points.

    ``position`` holds the sample points, ``(3, S, 1)`` (the same for every
    shading point) or ``(3, S, M)`` (one per pair, jittered). Each shadow ray
    runs from its sample point to its shading point, starting
    ``SHADOW_MARGIN_ULPS`` units of rounding away from the sample point.
    """

    position: NDArray | None = None

    def origins(self, entries: NDArray, points: NDArray) -> tuple[NDArray, NDArray]:
        """Where the shadow rays of pairs ``entries`` start, and their margins.

        Parameters
        ----------
        entries : (E,) intp
            Pair indices (``s M + m``: sample s seen from point m of the block).
        points : (3, M) float
            The block's shading points.

        Returns
        -------
        position : (3, E) float
            Each pair's sample point.
        margin : (E,) float
            How far from it the pair's shadow ray starts: ``SHADOW_MARGIN_ULPS``
            units of rounding of the coordinates involved, as for a point light.
        """
        m = points.shape[1]
        sample = self.position
        if sample.shape[2] == 1:
            position = sample[:, entries // m, 0]
        else:
            position = sample.reshape(3, -1)[:, entries]
        eps = float(np.finfo(points.dtype).eps) / 2
        near = np.abs(points).max(axis=0)[entries % m]
        scale = np.abs(position).max(axis=0) + near + self.distance[entries]
        return position, SHADOW_MARGIN_ULPS * eps * scale

    def shadow_rays(self, at: SurfaceHits, entries: NDArray) -> ShadowBatch:
        """From each pair's sample point towards its hit, as a point light's rays.

        The rays' shared light position is ``center``, with ``reach`` the radius
        round it that holds every sample point (light buffers built there serve
        every sample).
        """
        block = self.block
        hit = block.start + entries % (block.stop - block.start)
        band, alone, prim = at.band[hit], at.alone()[hit], at.prim[hit]
        origin, margin = self.origins(entries, at.point[:, block])
        return ShadowBatch(
            origin,
            -pick(self.to_light, entries),
            margin,
            pick(self.distance, entries) - 2 * band,
            light_position=self.center,
            light_radius=self.reach,
            exclude=np.where(alone, prim, NO_HIT),
        )


def grid_offsets(samples: int) -> NDArray:
    """A regular grid of ``samples`` points in a unit square, centred on the origin.

    Returns
    -------
    (2, N) float
        ``((a + 0.5) / g - 0.5, (b + 0.5) / g - 0.5)`` for ``g = sqrt(N)``,
        ``0 <= a, b < g``: the cell centres, ``a`` along the square's first edge.

    Examples
    --------
    >>> grid_offsets(4).tolist()
    [[-0.25, -0.25, 0.25, 0.25], [-0.25, 0.25, -0.25, 0.25]]
    """
    g = math.isqrt(samples)
    a, b = np.divmod(np.arange(g * g), g)
    return np.stack([(a + 0.5) / g - 0.5, (b + 0.5) / g - 0.5])


class LightArrays:
    """The placed lights of one kind, as arrays (one row per light): a typed light set.

    A kind's set is a frozen dataclass subclassing this one; its columns are its
    own business. ``count`` lights shine directly; a kind that only adds to the
    ambient light A (the ambient kind) has none, and gives :attr:`ambient`.
    """

    kind: ClassVar[str] = ""
    # The colour the set adds to the ambient light A, (3,), or None.
    ambient: ClassVar[NDArray | None] = None
    # Whether RenderSettings.light_samples (--light-samples) sets how many points
    # sample each light of the kind.
    sampled: ClassVar[bool] = False

    @property
    def count(self) -> int:
        """Lights that shine directly (the rows of :meth:`colors`)."""
        return len(self.colors())

    def astype(self, dtype: DTypeLike) -> LightArrays:
        """The same lights with every float array in ``dtype``."""
        changes = {
            name: value.astype(dtype)
            for name, value in vars(self).items()
            if isinstance(value, np.ndarray) and value.dtype.kind == "f"
        }
        return replace(self, **changes)

    def lit(self) -> NDArray:
        """``(K,)`` bool: which lights are not black (the effects plan drops the others)."""
        return np.any(self.colors() != 0, axis=1)

    def colors(self) -> NDArray:
        """``(K, 3)`` float: each light's colour: the kind's ``color`` column, (0, 3) without one.

        A kind whose lights shine directly keeps their colours in a ``color`` column;
        ``count`` and ``lit`` follow from it.
        """
        return getattr(self, "color", _NO_COLORS)

    def positions(self) -> NDArray:
        """``(K', 3)`` float: the points lights sit at, for the wall test (none by default).

        :func:`raytracer.accel.aggregate.shapes_of`'s wall spheres are the spheres
        that hold the eye or one of these points.
        """
        return np.zeros((0, 3))

    def extent(self) -> float:
        """The largest absolute world coordinate a light reaches (0 for lights at infinity)."""
        return 0.0

    def samples(
        self, index: int, at: SurfaceHits, settings: RenderSettings, stats: Stats
    ) -> Iterator[LightSample]:
        """Light ``index`` seen from the shading points ``at``, as one or more records.

        Records with a ``block`` each cover a range of the batch; together they
        cover every point once. Time spent is added to ``stats`` pass ``"shade"``.
        """
        return iter(())


def near_unit(v: NDArray) -> NDArray:
    """``v`` times the power of two that brings its largest component into [0.5, 1).

    Exact, so ``v / |v|`` keeps its bits, while ``|v|`` can no longer underflow to 0
    (or overflow) on the way.
    """
    largest = float(np.max(np.abs(v)))
    if not (largest > 0 and np.isfinite(largest)):
        return v
    return np.ldexp(v, -np.frexp(largest)[1])


def aim(m: NDArray, inst: Instance, what: str) -> NDArray:
    """The unit direction ``M (0, 0, -1)`` a light placed by ``m (4, 4)`` points along.

    Raises
    ------
    SceneError
        The transform maps (0, 0, -1) to zero: the light has no direction.
    """
    # Scaled by a power of two first (exact): a transform of 1e-200 still aims it.
    direction = near_unit(m[:3, :3] @ np.array([0.0, 0.0, -1.0]))
    length = np.linalg.norm(direction)
    if not (length > 0 and np.isfinite(length)):
        raise SceneError(
            f"{what} light instance '{inst.name}' has no direction: its transform "
            "maps (0, 0, -1) to zero",
            inst.where,
        )
    return direction / length


def check_reach(inst: Instance, reach: float, what: str) -> None:
    """Refuse an instance whose ``what`` reaches world coordinates beyond the supported range."""
    if not reach <= MAX_MAGNITUDE:
        raise SceneError(
            f"instance '{inst.name}' places its {what} beyond the supported range: world"
            f" coordinates reach {reach:.3g} (magnitudes up to {MAX_MAGNITUDE:g},"
            " docs/robustness.md)",
            inst.where,
        )


def rows(values: list, width: int | None = 3) -> NDArray:
    """A collector's list of per-light values as a float64 array, ``(K, width)`` or ``(K,)``."""
    if width is None:
        return np.array(values, dtype=np.float64)
    return np.array(values).reshape(-1, width)

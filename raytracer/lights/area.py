"""Area lights (the Stanford dialect's ``(type 3)``): a square panel sampled by points.

The square of side s (``(size s)``, ``(side s)``, or ``(offset h)`` for s = 2h;
0.3 when none is given) lies in the light's own x-z plane, centred at its
origin, placed by the instance matrix (docs/contract.md section 8). It is
sampled by a regular ``sqrt(N) x sqrt(N)`` grid of points (``--light-samples``),
each a point light of ``colour / N`` with the light's falloff; with ``--jitter``
each (point, sample) pair's sample lies somewhere in its grid cell instead of at
its centre. A side of 0, or one sample, is exactly a point light at the centre,
and costs what one costs.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.core import sampling, vecmath
from raytracer.core.errors import SceneError
from raytracer.lights import point, registry
from raytracer.lights.base import (
    LightArrays,
    LightSample,
    PointsSample,
    attenuation,
    check_reach,
    grid_offsets,
    rows,
)
from raytracer.scene.syntax import Arity

# The side of an area light that gives none (a student's default offset of 0.15).
DEFAULT_SIZE = 0.3
KEYS = {
    # The side, as the course file and two students' wrote it: (size s), (side s),
    # or (offset h) for a lattice of lamps h apart, s = 2h.
    "size": Arity("s", 1, 1),
    "side": Arity("s", 1, 1),
    "offset": Arity("h", 1, 1),
}
# An area light's (hit, sample) pairs are shaded in blocks of about this many, so
# that the arrays of a block (and its shadow rays' traversal) stay a bounded size
# whatever the tile and the number of samples.
PAIR_BLOCK = 1 << 17


def sample(
    position: NDArray,
    u: NDArray,
    v: NDArray,
    color: NDArray,
    falloff: float,
    deaddistance: float,
    points: NDArray,
    samples: int,
    jitter: NDArray | None = None,
    block: slice | None = None,
) -> PointsSample:
    """An area light seen from ``points (3, M)``: one entry per (point, sample) pair.

    Parameters
    ----------
    position, u, v : (3,) float
        The square's centre and its two edges (docs/contract.md section 8).
    color : (3,) float
        The whole light's colour; each of the N samples carries ``color / N``.
    falloff, deaddistance : float
        As a point light's, measured from each sample point.
    points : (3, M) float
        The shading points.
    samples : int
        N, a perfect square.
    jitter : (2, N, M) float in [0, 1) or None
        Where each pair's sample lies inside its grid cell (None: at its centre).
    block : slice or None
        Which hits of the batch ``points`` are (kept in the result).

    Returns
    -------
    PointsSample
        Over the ``P = N M`` pairs, sample-major (entry ``s M + m`` is sample s
        seen from point m), with ``attenuation`` per pair, ``intensity`` one
        sample's colour ``(3, 1)``, and ``position`` the sample points
        ``(3, N, 1)`` (``(3, N, M)`` jittered, one per pair).
    """
    dtype = points.dtype
    m, n = points.shape[1], samples
    grid = grid_offsets(n).astype(dtype)[:, :, None]  # (2, N, 1)
    if jitter is not None:
        grid = grid + ((jitter - 0.5) / math.isqrt(n)).astype(dtype)  # (2, N, M)
    center = np.asarray(position, dtype=dtype)[:, None, None]
    u = np.asarray(u, dtype=dtype)[:, None, None]
    v = np.asarray(v, dtype=dtype)[:, None, None]
    spot = center + grid[0] * u + grid[1] * v  # (3, N, 1), or (3, N, M) jittered
    to_light, dist = vecmath.safe_normalize((spot - points[:, None, :]).reshape(3, -1))
    share = np.asarray(color, dtype=dtype)[:, None] / n
    factor = None if falloff == 0 else attenuation(dist + deaddistance, falloff)
    # Half the square's diagonal bounds every sample's distance from the centre;
    # grown by the rounding of the sample points' coordinates, so that a light
    # buffer built for this reach holds them in float32 too. math.hypot, not
    # np.linalg.norm: an edge component of 1e-200 must not raise an underflow.
    edges = math.hypot(*u.ravel().tolist()) + math.hypot(*v.ravel().tolist())
    ulp = float(np.finfo(dtype).eps)
    reach = 0.5 * edges * (1 + 4 * ulp) + 4 * ulp * float(np.abs(center).max())
    return PointsSample(
        to_light=to_light,
        intensity=share,
        distance=dist,
        block=slice(0, m) if block is None else block,
        samples=n,
        attenuation=factor,
        center=center[:, :, 0],
        reach=reach,
        position=spot,
    )


def jitter(seed: int, light: int, points: NDArray, samples: int) -> NDArray:
    """Offsets ``(2, N, M)`` in ``[0, 1)`` of each (sample, point) pair's sample in its cell.

    Drawn afresh for every shading point and reproducible from the seed: a
    function of the point's coordinates (their bits), the light and the sample,
    so the same however the image is cut into tiles or workers.
    """
    m = points.shape[1]
    key = sampling.point_keys(points)  # (M,) uint64
    counter = np.tile(key, samples) ^ np.repeat(np.arange(samples, dtype=np.uint64), m)
    stream = 2 + 2 * light
    offsets = [sampling.uniform(seed, stream + k, counter) for k in (0, 1)]
    return np.stack(offsets).reshape(2, samples, m)


@dataclass(frozen=True)
class AreaLights(LightArrays):
    """Placed area lights.

    Attributes
    ----------
    position : (A, 3) float
        The centre of each square.
    u, v : (A, 3) float
        The square's edges: the instance matrix applied to ``(s, 0, 0)`` and
        ``(0, 0, s)``, s the side (docs/contract.md section 8). Zero for a side 0.
    color : (A, 3) float
    falloff, deaddistance : (A,) float
    """

    position: NDArray
    u: NDArray
    v: NDArray
    color: NDArray
    falloff: NDArray
    deaddistance: NDArray
    kind = "area"
    sampled = True

    def extent(self) -> float:
        """The largest absolute world coordinate a light reaches."""
        reach = np.abs(self.u) + np.abs(self.v)
        return float((np.abs(self.position) + reach).max(initial=0.0))

    def samples(self, index, at, settings, stats) -> Iterator[LightSample]:
        """The light in blocks of (hit, sample) pairs; a point light when it is one."""
        n = settings.light_samples
        position, u, v = self.position[index], self.u[index], self.v[index]
        color, falloff, dead = self.color[index], self.falloff[index], self.deaddistance[index]
        if n == 1 or not (u.any() or v.any()):
            with stats.timer("shade"):
                light = point.sample(position, color, falloff, dead, at.point)
            yield light
            return
        step = max(1, PAIR_BLOCK // n)
        for start in range(0, at.size, step):
            block = slice(start, min(start + step, at.size))
            points = at.point[:, block]
            with stats.timer("shade"):
                offsets = jitter(settings.seed, index, points, n) if settings.jitter else None
                light = sample(position, u, v, color, falloff, dead, points, n, offsets, block)
            yield light


class AreaCollector:
    """Each area light: the square of side s in its own x-z plane, placed by ``M``."""

    def __init__(self) -> None:
        self.placed: list = []

    def add(self, light, m: NDArray, instance) -> None:
        """One light instance placed by the ``(4, 4)`` world matrix."""
        size = light.param("size", DEFAULT_SIZE)
        # The square's corners: the centre plus half of each edge, M S(s).
        reach = np.abs(m[:3, 3]) + 0.5 * size * np.abs(m[:3, :3]).sum(axis=1)
        check_reach(instance, float(reach.max()), "area light")
        color = np.asarray(light.color, dtype=np.float64)
        u = m[:3, :3] @ np.array([size, 0.0, 0.0])
        v = m[:3, :3] @ np.array([0.0, 0.0, size])
        self.placed.append((m[:3, 3].copy(), u, v, color, light.falloff, light.deaddistance))

    def finish(self) -> AreaLights:
        """The lights added so far, as the kind's set."""
        p = self.placed
        return AreaLights(
            position=rows([x[0] for x in p]),
            u=rows([x[1] for x in p]),
            v=rows([x[2] for x in p]),
            color=rows([x[3] for x in p]),
            falloff=rows([x[4] for x in p], None),
            deaddistance=rows([x[5] for x in p], None),
        )


def size(reader, subs, name: str) -> float:
    """The side of an area light from ``(size s)``, ``(side s)`` or ``(offset h)``."""
    given = [(key, subs[key]) for key in ("size", "side", "offset") if key in subs]
    if not given:
        return DEFAULT_SIZE
    if len(given) > 1:
        keys = " and ".join(f"({key} ...)" for key, _ in given)
        reader.warn(
            f"light {name!r} gives {keys}; ({given[0][0]} ...) is used", given[1][1].node.open
        )
    key, sub = given[0]
    value = float(sub.values[0])
    if value < 0:
        raise SceneError(f"({key} ...) must not be negative", sub.where)
    return 2.0 * value if key == "offset" else value


def read(reader, subs, name: str) -> tuple:
    """The kind's values from its sub-commands (``LightKind.read``)."""
    return (("size", size(reader, subs, name)),)


def stray(reader, subs, name: str, kind: str) -> None:
    """On another kind's light the side is checked as on an area light's, and unused."""
    size(reader, subs, name)


KIND = registry.LightKind(
    "area", {"stanford": 3}, collector=AreaCollector, keys=KEYS, read=read, stray=stray
)

"""A light kind registered from outside the package: a segment light, ``(type 4)``.

This file is the proof of the light contract (:mod:`raytracer.lights.base` and
:mod:`raytracer.lights.registry`): a kind defined here, with its own ``(type k)`` and
sub-commands, is read, placed, planned, counted and rendered end to end, with soft
shadows, and agrees with the reference tracer, without a line of ``raytracer/``
knowing it exists.

The segment runs along the light's own x axis, from ``(-L/2, 0, 0)`` to ``(L/2, 0, 0)``
(``(length L)``), placed by the instance matrix. It is sampled at ``(points N)`` evenly
spaced points, the centres of N equal cells, each a point light of ``colour / N`` with
the light's falloff measured from it: the same rule as an area light's samples, on a
line instead of a square.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.typing import NDArray

import raytracer
from raytracer.core import vecmath
from raytracer.core.errors import SceneError
from raytracer.lights import registry
from raytracer.lights.base import LightArrays, LightSample, PointsSample, attenuation
from raytracer.scene import parse_scene
from raytracer.scene.parser import Arity
from raytracer.world.model import flatten
from tests import reference_tracer

# ---------------------------------------------------------------------------------------
# The kind: its sub-commands, its light set and its samples

KEYS = {"length": Arity("l", 1, 1), "points": Arity("n", 1, 1)}


def read_segment(reader, subs, name: str) -> tuple:
    length = float(subs["length"].values[0]) if "length" in subs else 1.0
    points = float(subs["points"].values[0]) if "points" in subs else 4.0
    if not length >= 0:
        raise SceneError("a segment's length must not be negative", subs["length"].where)
    if points < 1 or points != int(points):
        raise SceneError("a segment's points must be a whole number >= 1", subs["points"].where)
    return (("length", length), ("points", int(points)))


def cell_centres(n: int) -> NDArray:
    """``(k + 0.5) / n - 0.5`` for ``k < n``: where the samples sit, in units of the length."""
    return (np.arange(n) + 0.5) / n - 0.5


@dataclass(frozen=True)
class SegmentLights(LightArrays):
    """Placed segments: ``center``, ``edge`` (its whole length, placed), ``color`` ``(K, 3)``."""

    center: NDArray
    edge: NDArray
    color: NDArray
    falloff: NDArray
    deaddistance: NDArray
    points: NDArray  # (K,) int
    kind = "segment"

    @property
    def count(self) -> int:
        return len(self.color)

    def lit(self) -> NDArray:
        return np.any(self.color != 0, axis=1)

    def extent(self) -> float:
        return float((np.abs(self.center) + 0.5 * np.abs(self.edge)).max(initial=0.0))

    def samples(self, index, at, settings, stats) -> Iterator[LightSample]:
        n = int(self.points[index])
        dtype = at.point.dtype
        center = self.center[index].astype(dtype)[:, None, None]
        edge = self.edge[index].astype(dtype)[:, None, None]
        spots = center + cell_centres(n).astype(dtype)[None, :, None] * edge  # (3, N, 1)
        color, falloff = self.color[index], self.falloff[index]
        ulp = float(np.finfo(dtype).eps)
        half = 0.5 * math.hypot(*edge.ravel().tolist())
        reach = half * (1 + 4 * ulp) + 4 * ulp * float(np.abs(center).max())
        step = max(1, (1 << 15) // n)
        for start in range(0, at.size, step):
            block = slice(start, min(start + step, at.size))
            points = at.point[:, block]
            with stats.timer("shade"):
                offsets = (spots - points[:, None, :]).reshape(3, -1)
                to_light, dist = vecmath.safe_normalize(offsets)
                factor = None
                if falloff != 0:
                    factor = attenuation(dist + self.deaddistance[index], falloff)
                light = PointsSample(
                    to_light=to_light,
                    intensity=np.asarray(color, dtype=dtype)[:, None] / n,
                    distance=dist,
                    block=block,
                    samples=n,
                    attenuation=factor,
                    center=center[:, :, 0],
                    reach=reach,
                    position=spots,
                )
            yield light


@dataclass
class SegmentCollector:
    placed: list = field(default_factory=list)

    def add(self, light, m: NDArray, instance) -> None:
        edge = m[:3, :3] @ np.array([light.param("length"), 0.0, 0.0])
        color = np.asarray(light.color, dtype=np.float64)
        points = light.param("points")
        self.placed.append(
            (m[:3, 3].copy(), edge, color, light.falloff, light.deaddistance, points)
        )

    def finish(self) -> SegmentLights:
        p = self.placed
        return SegmentLights(
            center=np.array([x[0] for x in p]).reshape(-1, 3),
            edge=np.array([x[1] for x in p]).reshape(-1, 3),
            color=np.array([x[2] for x in p]).reshape(-1, 3),
            falloff=np.array([x[3] for x in p], dtype=np.float64),
            deaddistance=np.array([x[4] for x in p], dtype=np.float64),
            points=np.array([x[5] for x in p], dtype=np.intp),
        )


SEGMENT = registry.LightKind(
    "segment",
    {"stanford": 4, "berkeley": 4},
    collector=SegmentCollector,
    keys=KEYS,
    read=read_segment,
)

# ---------------------------------------------------------------------------------------
# The same segment for the reference tracer: its samples as ordinary point lights


def place_reference_segment(light, m) -> list:
    n = light.param("points")
    share = np.array(light.color, dtype=float) / n
    ends = [((k + 0.5) / n - 0.5) * light.param("length") for k in range(n)]
    return [
        (m[:3, :3] @ np.array([x, 0.0, 0.0]) + m[:3, 3], share, light.falloff, light.deaddistance)
        for x in ends
    ]


@pytest.fixture
def segment_kind():
    registry.register(SEGMENT)
    reference_tracer.LIGHTS["segment"] = place_reference_segment
    yield SEGMENT
    registry.unregister(SEGMENT.name)
    reference_tracer.LIGHTS.pop("segment", None)


# ---------------------------------------------------------------------------------------
# Tests

# A ball over a floor (a huge sphere), lit by a tilted segment above and a dim sun; the
# ball's shadow on the floor is soft along the segment.
SCENE = """
(Material floor (color .8 .7 .5) (ma .2) (ml .7) (ms .3) (msp 20) (mr .3))
(Material ball (color .3 .5 .9) (ma .2) (ml .6) (ms .4) (msp 40) (mr .2))
(Sphere s (material ball))
(Light amb (type 0) (color .2 .2 .2))
(Light bar (type 4) (color 2 1.8 1.6) (falloff 1) (deaddistance .3) (length 3) (points 8))
(Light sun (type 1) (color .2 .2 .2))
(Camera c (l -.4) (r .4) (b -.4) (t .4) (n 1))
(G g (I c1 c (T 0 1.5 7) (R -12 1 0 0))
     (I a1 amb) (I b1 bar (R 20 0 1 0) (T 0 3.5 0)) (I s1 sun (R -70 1 0 0))
     (I f1 s (S 100 100 100) (T 0 -101 0))
     (I s1 s (T .3 .1 0)))
(Render g)
"""


TAIL = "(Camera c) (G g (I c1 c)) (Render g)"


def test_the_type_is_unknown_until_registered():
    with pytest.raises(SceneError, match=r"unknown light type 4 \(expected 0, 1, 2 or 3\)"):
        parse_scene(SCENE)


def test_a_registered_kind_reads_its_own_sub_commands_and_flattens(segment_kind):
    scene = parse_scene(SCENE)
    bar = scene.definitions["bar"]
    assert bar.kind == "segment" and bar.params == (("length", 3.0), ("points", 8))
    # The other kinds' sub-commands stay theirs: a point light ignores (length ...).
    point = parse_scene("(Light p (type 2) (length 2))" + TAIL).definitions["p"]
    assert point.kind == "point" and point.params == ()
    lights = flatten(scene).lights
    assert [s.kind for s in lights.kinds] == ["directional", "segment"]
    segment = lights.of_kind("segment")
    assert segment.count == 1 and segment.points.tolist() == [8]
    np.testing.assert_allclose(np.linalg.norm(segment.edge[0]), 3.0, rtol=1e-15)
    assert flatten(scene).coordinate_scale() >= 3.5
    with pytest.raises(SceneError, match="whole number"):
        parse_scene("(Light b (type 4) (points 2.5))" + TAIL)


def test_a_taken_type_number_cannot_be_registered():
    taken = registry.LightKind("other", {"stanford": 2}, collector=SegmentCollector)
    with pytest.raises(ValueError, match="taken by the kind 'point'"):
        registry.register(taken)
    with pytest.raises(ValueError, match="unknown dialect"):
        registry.register(registry.LightKind("other", {"pbrt": 9}, collector=SegmentCollector))


@pytest.mark.parametrize("depth", [0, 2])
def test_segments_render_as_the_reference_tracer_says(segment_kind, depth):
    scene = parse_scene(SCENE)
    size = (32, 32)
    result = raytracer.render_full(scene, size=size, spp=1, depth=depth, workers=1)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    image = result.image
    assert np.all(np.isfinite(image))
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    assert close.mean() >= 0.99, f"{(~close).sum()} pixels differ"
    # Planned, traced and counted under its own name.
    assert result.plan.of_kind("segment") == (0,)
    assert {"segment_lights", "segment_shadows"} <= set(result.plan.effects)
    assert result.stats.shadow_by_light["segment"] > 0
    # Some (sample, hit) pairs were settled without a ray: the penumbra classifier
    # took the kind's centre and reach, and (the images agree) was right to.
    assert result.stats.decided_by_light["segment"] > 0


def test_the_shadow_is_soft_along_the_segment_and_exact_where_settled(segment_kind):
    size = (32, 32)
    soft = parse_scene(SCENE)
    hard = parse_scene(SCENE.replace("(points 8)", "(points 1)"))
    options = {"size": size, "spp": 1, "depth": 0, "workers": 1}
    soft_image = raytracer.render(soft, **options)
    hard_image = raytracer.render(hard, **options)
    # One sample is a point light at the centre: against the reference too.
    expected = reference_tracer.render_reference(hard, size=size, spp=1, depth=0)
    assert (np.abs(hard_image - expected).max(axis=2) <= 1e-6).mean() >= 0.99
    # Eight samples soften the shadow: pixels the hard shadow leaves dark get some light,
    # and pixels in between appear (more distinct levels of brightness on the floor).
    differ = np.abs(soft_image - hard_image).max(axis=2) > 1e-3
    assert differ.any()
    # Tracing every shadow ray (no penumbra shortcut) gives the very same image.
    exhaustive = raytracer.render(soft, exhaustive=True, **options)
    assert np.array_equal(exhaustive, soft_image)

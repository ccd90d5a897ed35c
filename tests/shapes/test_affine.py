"""Tests of :mod:`raytracer.shapes.affine`, the base of the affine kinds, and of the
registry's naming rule and id order (:mod:`raytracer.shapes.registry`).

* :class:`ObjectRays` maps rays as :func:`raytracer.core.vecmath.transform_points`
  does, bit for bit, in the kernel's precision, and only when asked;
* :class:`AffineShapes` hands a kernel the same gathered maps and columns in both
  intersection forms, and ``select`` keeps every column and the convexity;
* :class:`AffineCollector` works each definition out once and builds empty sets with
  the declared shapes and dtypes;
* :meth:`AffineKind.read` fills defaults and runs the kind's range check;
* the registry numbers kinds by ``order`` and finds a kind's module by its command.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from raytracer.core import vecmath
from raytracer.core.errors import Location, SceneError
from raytracer.scene import parse_scene
from raytracer.shapes import registry
from raytracer.shapes.affine import (
    AffineCollector,
    AffineKernel,
    AffineKind,
    AffineSet,
    AffineShapes,
    Given,
    ObjectRays,
    Param,
    column,
    shape_kind,
)
from raytracer.shapes.base import Surface
from raytracer.world.model import flatten

finite = st.floats(-1e3, 1e3, allow_nan=False)


def random_maps(rng, p: int) -> NDArray:
    return rng.normal(size=(p, 3, 4))


# --------------------------------------------------------------------------------------
# ObjectRays


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.integers(1, 7))
def test_object_rays_are_the_transform_of_the_world_rays(seed, p, n):
    rng = np.random.default_rng(seed)
    maps = random_maps(rng, p)[:, None]  # (P, 1, 3, 4): every primitive, every ray
    origins, directions = rng.normal(size=(3, 1)), rng.normal(size=(3, n))
    rays = ObjectRays(maps, origins, directions)
    assert np.array_equal(np.stack(rays.o), vecmath.transform_points(maps, origins))
    assert np.array_equal(np.stack(rays.d), vecmath.transform_vectors(maps, directions))
    assert rays.d[0].shape == (p, n) and rays.dtype == np.float64


def test_object_rays_are_mapped_once_and_only_when_asked():
    maps = np.eye(3, 4)[None]
    rays = ObjectRays(maps, np.ones((3, 1)), np.ones((3, 1)))
    assert "o" not in vars(rays) and "d" not in vars(rays)
    assert rays.o is rays.o


def test_object_rays_in_the_kernels_precision_keep_the_worlds_dtype():
    maps = np.eye(3, 4, dtype=np.float32)[None]
    origins = np.array([[0.1], [0.2], [0.3]], np.float32)
    rays = ObjectRays(maps, origins, origins, precision=np.float64)
    assert rays.o[0].dtype == np.float64 and rays.dtype == np.float32
    assert rays.o[0][0] == np.float64(np.float32(0.1))


# --------------------------------------------------------------------------------------
# A toy kind: balls of radius r (a column) at the origin of their frames


class BallKernel(AffineKernel):
    chunk_elements: ClassVar[int] = 1 << 10

    def intersect(self, rays, columns, t_min, t_max):
        o, d, r = rays.o, rays.d, columns["r"]
        a = vecmath.dot(d, d)
        b = vecmath.dot(o, d)
        c = vecmath.dot(o, o) - r * r
        disc = b * b - a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / a
        return np.where((disc >= 0) & (t > t_min) & (t < t_max), t, np.inf)

    def surface(self, rays, world_from_object, columns, t):
        p_obj = np.stack(rays.o) + t * np.stack(rays.d)
        point = vecmath.transform_points(world_from_object, p_obj)
        normal, _ = vecmath.safe_normalize(vecmath.transpose_vectors(rays.object_from_world, p_obj))
        return Surface(point=point, normal=normal, band=np.full(t.shape, 1e-9))

    def bounds(self, world_from_object, columns):
        half = columns["r"][:, None] * np.sqrt(np.sum(world_from_object[:, :, :3] ** 2, axis=2))
        return world_from_object[:, :, 3] - half, world_from_object[:, :, 3] + half


@dataclass(frozen=True)
class BallSet(AffineSet):
    r: NDArray = field(metadata=column())
    tag: NDArray = field(metadata=column(2, dtype=np.intp))
    kind: ClassVar[str] = "ball"
    kernel: ClassVar[AffineKernel] = BallKernel()

    def columns(self) -> dict[str, NDArray]:
        return {"r": self.r}

    def convexity(self) -> NDArray:
        return self.r > 1


@dataclass(frozen=True)
class Ball:
    name: str
    radius: float
    material: str
    where: Location


def check_ball(given: Given) -> dict:
    if not given.values["radius"] > 0:
        raise SceneError("a ball's radius must be positive", given.where("radius"))
    return {"radius": given.values["radius"]}


PREPARED: list[str] = []


def prepare_ball(definition: Ball):
    PREPARED.append(definition.name)
    return None, {"r": definition.radius, "tag": (7, 8)}


BALL = AffineKind(
    name="ball",
    command="Ball",
    noun="a ball",
    definition=Ball,
    params={"radius": Param("r", 2.0)},
    check=check_ball,
    set_type=BallSet,
    prepare=prepare_ball,
    order=15,
)


@pytest.fixture
def ball_kind():
    kind = registry.register(shape_kind(BALL))
    yield kind
    registry.unregister(kind.name)


def balls(rng, p: int) -> BallSet:
    world = random_maps(rng, p)
    world[:, :, :3] += 3 * np.eye(3)  # well conditioned
    inverse = np.linalg.inv(np.concatenate([world, np.tile([0, 0, 0, 1.0], (p, 1, 1))], 1))[:, :3]
    r = rng.uniform(0.5, 2, p)
    return BallSet(world, inverse, np.arange(p), r=r, tag=np.zeros((p, 2), np.intp))


def test_both_intersection_forms_and_the_surface_see_the_same_primitives():
    rng = np.random.default_rng(1)
    (shape,) = balls(rng, 6).shapes(10)
    assert isinstance(shape, AffineShapes) and shape.chunk_elements == 1 << 10
    origins = rng.normal(scale=10, size=(3, 40))
    directions = -origins + rng.normal(size=(3, 40))
    directions /= np.linalg.norm(directions, axis=0)
    t_min, t_max = np.zeros(40), np.full(40, np.inf)
    every = shape.intersect_all(origins, directions, t_min, t_max)
    prims = np.repeat(np.arange(6), 40)
    pairs = shape.intersect_pairs(
        prims, np.tile(origins, 6), np.tile(directions, 6), np.tile(t_min, 6), np.tile(t_max, 6)
    )
    assert np.array_equal(every.ravel(), pairs) and np.isfinite(every).any()
    ray = np.flatnonzero(np.isfinite(every).any(axis=0))
    nearest = every[:, ray].argmin(axis=0)
    t = every[nearest, ray]
    s = shape.surface(nearest, origins[:, ray], directions[:, ray], t)
    expect = origins[:, ray] + t * directions[:, ray]
    assert np.allclose(s.point, expect, atol=1e-9 * (1 + np.abs(expect)).max())


def test_select_keeps_columns_convexity_and_ids():
    rng = np.random.default_rng(2)
    ball_set = balls(rng, 5)
    (shape,) = ball_set.shapes(3)
    which = np.array([4, 1])
    part = shape.select(which)
    assert type(part) is type(shape)
    assert part.ids.tolist() == [7, 4] and part.r.tolist() == ball_set.r[which].tolist()
    assert part.convex.tolist() == (ball_set.r[which] > 1).tolist()
    assert np.array_equal(part.world_cm, shape.world_cm[:, :, which])
    with pytest.raises(AttributeError, match="no attribute or column 'q'"):
        part.q  # noqa: B018


def test_bounds_and_extent_come_from_the_kernel():
    ball_set = balls(np.random.default_rng(3), 4)
    lo, hi = ball_set.bounds()
    (shape,) = ball_set.shapes(0)
    assert np.array_equal(shape.bounds()[0], lo) and np.array_equal(shape.bounds()[1], hi)
    assert ball_set.extent() == float(max(np.abs(lo).max(), np.abs(hi).max()))
    centres, radii = shape.bounding_spheres()
    assert centres.shape == (3, 4) and (radii > 0).all()


def test_an_empty_collector_gives_empty_columns_of_the_declared_shapes():
    empty = AffineCollector(BALL, registry.FlattenOptions()).finish()
    assert empty.count == 0 and empty.world_from_object.shape == (0, 3, 4)
    assert empty.r.shape == (0,) and empty.tag.shape == (0, 2) and empty.tag.dtype == np.intp
    assert empty.material.dtype == np.intp


def test_the_command_reads_with_defaults_checks_and_each_definition_is_prepared_once(ball_kind):
    PREPARED.clear()
    text = (
        "(Material m) (Ball a (material m)) (Ball b (radius .5) (material m)) (Camera c)"
        " (G g (I c1 c) (I i1 a) (I i2 a (T 5 0 0)) (I i3 b)) (Render g)"
    )
    scene = parse_scene(text)
    assert scene.definitions["a"].radius == 2.0 and scene.definitions["b"].radius == 0.5
    world = flatten(scene)
    ball_set = world.of_kind("ball")
    assert ball_set.r.tolist() == [2.0, 2.0, 0.5] and ball_set.tag.tolist() == [[7, 8]] * 3
    assert sorted(PREPARED) == ["a", "b"]
    with pytest.raises(SceneError, match="radius must be positive") as error:
        parse_scene("(Material m) (Ball a (radius 0) (material m)) (G g) (Render g)")
    assert error.value.where.col == 30  # at the value


def test_kinds_number_by_order_whatever_the_registration_order(ball_kind):
    order = [k.name for k in registry.kinds()]
    assert order.index("triangle") < order.index("ball")
    assert "cylinder" not in order or order.index("ball") < order.index("cylinder")
    text = "(Material m) (Cylinder c (material m)) (Ball a (material m)) (Sphere s (material m))"
    rest = " (Camera cam) (G g (I c1 cam) (I i1 c) (I i2 a) (I i3 s)) (Render g)"
    world = flatten(parse_scene(text + rest))
    assert [s.kind for s in world.shapes] == ["sphere", "ball", "cylinder"]


def test_a_command_finds_its_module_by_the_naming_rule():
    assert registry.for_command("Torus").name == "torus"
    assert "raytracer.shapes.torus" in sys.modules
    assert registry.for_command("torus") is None  # commands are case-sensitive
    assert registry.for_command("Quartic") is None  # a module, but no kind
    assert registry.for_command("NoSuchThing") is None
    assert registry.for_command("not a name") is None

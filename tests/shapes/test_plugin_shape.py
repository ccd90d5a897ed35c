"""A primitive kind registered from outside the package: a flat disc, ``(Disc name ...)``.

This file is the proof of the shape contract (:mod:`raytracer.shapes.base`): a kind
defined here, with its own scene command, renders end to end, casts and receives
shadows, mirrors and is mirrored, goes into the BVH when there are many of it, and
agrees with the reference tracer, without a line of ``raytracer/`` knowing it exists.
The README's "Adding a primitive" section walks through the same code.

The disc is the unit disc ``x^2 + z^2 <= 1`` in the object's x-z plane (normal +y),
scaled by ``(radius r)`` and placed by the instance matrix like a sphere: a solid under
affine maps, so it is written on the affine base (:mod:`raytracer.shapes.affine`), which
reads its command, collects its instances, maps the rays into its frame and supplies the
ShapeSet and the Shape; the kind gives its sub-commands, its range check and its kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import raytracer
from raytracer.core.errors import Location, SceneError
from raytracer.scene import parse_scene
from raytracer.shapes import registry
from raytracer.shapes.affine import AffineKernel, AffineKind, AffineSet, Given, Param, shape_kind
from raytracer.shapes.base import Shape, ShapeSet, Surface
from raytracer.world.model import flatten
from tests import reference_tracer

# ---------------------------------------------------------------------------------------
# The kind: its scene-model definition and command


@dataclass(frozen=True)
class DiscDefinition:
    """``(Disc name (radius r) (material m))``."""

    name: str
    radius: float
    material: str
    where: Location


def check_disc(given: Given) -> dict:
    """The range check of ``(Disc ...)``'s values (read by the affine base)."""
    if not given.values["radius"] > 0:
        raise SceneError("a disc's radius must be positive", given.where("radius"))
    return {"radius": given.values["radius"]}


# ---------------------------------------------------------------------------------------
# The kernel (object space), the world's arrays (an AffineSet) and the placement


def disc_bounds(world: NDArray) -> tuple[NDArray, NDArray]:
    """Boxes of unit discs under ``(D, 3, 4)`` maps: half extent ``|(L_i0, L_i2)|`` on axis i."""
    half = np.sqrt(world[:, :, 0] ** 2 + world[:, :, 2] ** 2)
    return world[:, :, 3] - half, world[:, :, 3] + half


class DiscKernel(AffineKernel):
    """The unit disc ``x^2 + z^2 <= 1``, ``y = 0``; rays come mapped into its frame."""

    def intersect(self, rays, columns, t_min, t_max) -> NDArray:
        # In the disc's frame the plane is y = 0; the local direction is not unit, so
        # t stays the world distance.
        o, d = rays.o, rays.d
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[1] / d[1]
            x = o[0] + t * d[0]
            z = o[2] + t * d[2]
            hit = (x * x + z * z <= 1.0) & (t > t_min) & (t < t_max)
        return np.where(hit, t, np.inf)

    def surface(self, rays, world_from_object, columns, t) -> Surface:
        point = rays.origins + t * rays.directions
        # The normal is a covector: the object's +y through the inverse transpose,
        # which is row 1 of the inverse's linear part.
        normal = rays.object_from_world[:, 1, :3].T.copy()
        normal /= np.linalg.norm(normal, axis=0)
        # A generous bound on the point's rounding error along the normal: a few
        # dozen roundings of the largest coordinate in play.
        eps = np.finfo(point.dtype).eps
        scale = np.abs(point).max(axis=0) + np.abs(world_from_object[:, :, 3]).max(axis=1)
        return Surface(point=point, normal=normal, band=64 * eps * scale)

    def bounds(self, world_from_object, columns) -> tuple[NDArray, NDArray]:
        return disc_bounds(world_from_object)


@dataclass(frozen=True)
class DiscSet(AffineSet):
    """Every disc instance: the unit disc under ``(D, 3, 4)`` affine maps."""

    kind: ClassVar[str] = "disc"
    kernel: ClassVar[AffineKernel] = DiscKernel()

    def smallest_feature(self) -> float:
        # The shorter semi-axis of the ellipse the unit disc maps to.
        in_plane = self.world_from_object[:, :, [0, 2]]
        return float(np.linalg.svd(in_plane, compute_uv=False)[:, -1].min())


DISC_KIND = AffineKind(
    name="disc",
    command="Disc",
    noun="a disc",
    definition=DiscDefinition,
    params={"radius": Param("r", 1.0)},
    check=check_disc,
    set_type=DiscSet,
    prepare=lambda definition: (np.diag([definition.radius] * 3 + [1.0]), {}),
)
DISC = shape_kind(DISC_KIND)  # registered by the fixture below, not on import
read_disc = DISC.read
DiscCollector = DISC.collector


# ---------------------------------------------------------------------------------------
# The same disc for the reference tracer, one ray at a time


@dataclass
class ReferenceDisc:
    inverse: np.ndarray  # (4, 4)
    material: object

    def nearest(self, origin, u, tmin, tmax):
        o = self.inverse[:3, :3] @ origin + self.inverse[:3, 3]
        d = self.inverse[:3, :3] @ u
        if d[1] == 0.0:
            return None
        t = -o[1] / d[1]
        x, z = o[0] + t * d[0], o[2] + t * d[2]
        return (t, 0) if tmin < t < tmax and x * x + z * z <= 1.0 else None

    def normal(self, p, index):
        n = self.inverse[1, :3]
        return n / np.linalg.norm(n)


def place_reference_disc(definition, m, material):
    m = m @ np.diag([definition.radius] * 3 + [1.0])
    return ReferenceDisc(np.linalg.inv(m), material)


@pytest.fixture
def disc_kind():
    registry.register(DISC)
    reference_tracer.SURFACES[DiscDefinition] = place_reference_disc
    yield DISC
    registry.unregister(DISC.name)
    reference_tracer.SURFACES.pop(DiscDefinition, None)


# ---------------------------------------------------------------------------------------
# Tests

SCENE = """
(Material floor (color .8 .7 .5) (ma .2) (ml .7) (ms .3) (msp 20) (mr .3))
(Material ball (color .3 .5 .9) (ma .2) (ml .6) (ms .4) (msp 40) (mr .2))
(Disc d (radius 3) (material floor))
(Sphere s (material ball))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .4 .4 .4))
(Camera c (l -.4) (r .4) (b -.4) (t .4) (n 1))
(G g (I c1 c (T 0 1.5 6) (R -10 1 0 0))
     (I a1 amb) (I p1 lamp (T 2 4 3)) (I s1 sun (R -60 1 0 0) (R 20 0 1 0))
     (I d1 d (R 10 0 0 1) (T 0 -1 0))
     (I d2 d (S .4 1 .4) (R 80 1 0 0) (T -1.8 .5 -1.5))
     (I s1 s (T .5 .2 0)))
(Render g)
"""


def test_the_disc_command_is_unknown_until_registered():
    with pytest.raises(SceneError, match="unknown command 'Disc'"):
        parse_scene(SCENE)


def test_a_registered_kind_reads_flattens_and_numbers_after_the_built_in_ones(disc_kind):
    world = flatten(parse_scene(SCENE))
    assert world.primitive_counts() == {"sphere": 1, "disc": 2}
    assert [s.kind for s in world.shapes] == ["sphere", "disc"]
    assert world.first_ids() == [0, 1]
    assert isinstance(world.of_kind("disc"), ShapeSet)
    assert isinstance(world.of_kind("disc").shapes(1)[0], Shape)


def test_scene_errors_in_the_new_command_are_located(disc_kind):
    with pytest.raises(SceneError, match="radius must be positive") as error:
        parse_scene("(Material m) (Disc d (radius -1) (material m)) (G g) (Render g)")
    assert error.value.where.line == 1
    with pytest.raises(SceneError, match="'m' is a disc, not a material"):
        parse_scene("(Material q) (Disc m (material q)) (Sphere s (material m)) (G g) (Render g)")


def test_a_built_in_command_cannot_be_taken():
    taken = registry.ShapeKind("other", "Sphere", DiscDefinition, read_disc, DiscCollector, "x")
    with pytest.raises(ValueError, match="taken by the kind 'sphere'"):
        registry.register(taken)
    own = registry.ShapeKind("other", "Camera", DiscDefinition, read_disc, DiscCollector, "x")
    with pytest.raises(ValueError, match="scene format itself"):
        registry.register(own)


@pytest.mark.parametrize("depth", [0, 3])
def test_discs_render_as_the_reference_tracer_says(disc_kind, depth):
    scene = parse_scene(SCENE)
    size = (40, 40)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    assert close.mean() >= 0.99, f"{(~close).sum()} pixels differ"
    assert np.all(np.isfinite(image))
    # The disc is really there, in front of the ball: global ids go spheres first.
    world = flatten(scene)
    eye = world.camera.eye
    hit = raytracer.cast_rays(world, eye, np.array([0.0, -1.0, 2.0]) - eye)
    assert hit.prim == 1 and hit.material == world.materials.names.index("floor")


def test_many_discs_go_into_the_bvh_and_render_the_same(disc_kind):
    rows = " ".join(
        f"(I d{i} d (S .3 1 .3) (R {7 * i} 1 0 0) (T {i % 5 - 2} {i // 5 - 2} {-(i % 3)}))"
        for i in range(25)
    )
    text = SCENE.replace("(I s1 s (T .5 .2 0))", rows)
    scene = parse_scene(text)
    from raytracer.accel.aggregate import Aggregate

    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "25 discs should get a BVH"
    fast = raytracer.render(scene, size=(24, 24), spp=1, depth=2)
    brute = raytracer.render(scene, size=(24, 24), spp=1, depth=2, accelerate=False)
    assert np.array_equal(fast, brute)


# The kind stays registered across the examples, which is what the fixture is for.
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.floats(-60, 60),
    st.floats(-1e3, 1e3),
    st.floats(1e-3, 1e3),
)
def test_a_ray_leaving_a_disc_never_hits_it_again(disc_kind, angle, height, scale):
    # Spawned rays go through SurfaceHits.spawn: the kind's error band is enough.
    text = (
        "(Material m (ml 1)) (Disc d (material m)) (Camera c) "
        f"(G g (I c1 c) (I d1 d (S {scale} {scale} {scale}) (R {angle} 1 0 0) (T 0 {height} 0)))"
        " (Render g)"
    )
    world = flatten(parse_scene(text))
    from raytracer.accel.aggregate import Aggregate
    from raytracer.core.rays import Rays

    aggregate = Aggregate(world)
    normal = np.array([0.0, math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    above = np.array([0.0, height, 0.0]) + 2 * scale * normal
    d = np.array([[0.3], [0.0], [0.0]]) * scale - 2 * scale * normal[:, None]
    d /= np.linalg.norm(d)
    rays = Rays(above[:, None], d)
    hits = aggregate.intersect_closest(rays)
    assert hits.prim[0] == 0
    at = aggregate.surface(rays, hits)
    for w in (-d, d):  # back out (reflected side) and through (the far side)
        origin = at.spawn(w)
        again = aggregate.intersect_closest(Rays(origin, w, at.band, np.inf))
        assert again.prim[0] == -1

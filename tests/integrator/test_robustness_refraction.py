"""Refracted rays at every scale: no self-hits, finite colours at grazing and at the TIR
boundary (issue 13, item 3).

A ray refracted into a sphere leaves from the far side of the surface, with the hit
point's error-bound offset (:meth:`raytracer.core.hits.SurfaceHits.spawn`), and must then
find the far wall of that sphere, never the point it entered at; for spheres of radius
1e-4 to 1e4 placed up to 1e6 from the origin.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.rays import Rays
from raytracer.scene import parse_scene
from tests.helpers import make_world

BULK = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def unit(v):
    return v / np.linalg.norm(v, axis=0)


@BULK
@given(
    distance=st.floats(0.0, 1e6),
    radius=st.floats(-4.0, 4.0).map(lambda e: 10.0**e),
    index=st.floats(1.05, 3.0),
    seed=st.integers(0, 2**32 - 1),
)
@example(distance=1e6, radius=1e-4, index=1.5, seed=0)
@example(distance=1e6, radius=1e4, index=3.0, seed=1)
@example(distance=0.0, radius=1e-4, index=2.5, seed=2)
def test_a_ray_refracted_into_a_sphere_finds_its_far_wall(distance, radius, index, seed):
    rng = np.random.default_rng(seed)
    c = distance * unit(rng.normal(size=(3, 1)))[:, 0]
    world = make_world(np.concatenate([radius * np.eye(3), c[:, None]], axis=1)[None])
    aggregate = Aggregate(world)
    n = 64
    # Rays from 3 radii away at random points of the sphere's near half.
    aim = c[:, None] + radius * unit(rng.normal(size=(3, n)))
    start = c[:, None] + 3 * radius * unit(
        aim - c[:, None] + 0.5 * radius * unit(rng.normal(size=(3, n)))
    )
    d = unit(aim - start)
    rays = Rays(start, d)
    hits = aggregate.intersect_closest(rays)
    found = np.flatnonzero(hits.prim == 0)
    assume(found.size >= 8)
    rays, hits = rays.take(found), hits.take(found)
    at = aggregate.surface(rays, hits)
    assert np.all(at.outward > 0)  # from outside: entering
    w, total = vecmath.refract(at.view, at.normal, np.full(at.size, 1 / index))
    w, _ = vecmath.safe_normalize(w)
    assert not total.any()
    origin = at.spawn(w)
    # The origin is inside the sphere, off the surface.
    inside = np.linalg.norm(origin - c[:, None], axis=0) < radius
    assert inside.all()
    again = aggregate.intersect_closest(Rays(origin, w, at.band, np.inf))
    assert np.all(again.prim == 0), "a refracted ray missed the sphere it is inside"
    # The far wall: the chord along w from the entry point, -2 (p - c) . w.
    chord = -2 * np.sum((at.point - c[:, None]) * w, axis=0)
    steep = chord > 1e-3 * radius  # away from grazing entry, where the chord vanishes
    # The origin sits a band off the entry point, which shortens the path by up to
    # band / cos(w, n); the rest is rounding of coordinates up to 1e6.
    cos = -np.sum(w * at.geometric, axis=0)
    slack = 1e-6 * chord + 2 * at.band / np.maximum(cos, 1e-3) + 1e-15 * np.abs(c).max()
    assert np.all(np.abs(again.t - chord)[steep] <= slack[steep])
    assert np.all(again.t > 0.5 * at.band)


GLASS = """
(Material glass (color 1 1 1) (ma .05) (ml .05) (ms .5) (msp 60) (mr .1) (mt .85) (mtn {index}))
(Material wall (color .9 .6 .3) (ma .3) (ml .7))
(Sphere s (material glass))
(Sphere back (material wall))
(Light amb (type 0) (color .4 .4 .4))
(Light lamp (type 2) (color 1 1 1))
(Camera c (l -{view}) (r {view}) (b -{view}) (t {view}) (n 1))
(G g (I c1 c {camera}) (I a1 amb) (I p1 lamp (T 3 4 6))
     (I s1 s) {inner} (I b1 back (S 30 30 1) (T 0 0 -12)))
(Render g)
"""


@pytest.mark.parametrize(
    "index, view, camera, inner",
    [
        (1.5, 1.05, "(T 0 0 6)", ""),  # the silhouette: grazing incidence, right at the edge
        (3.0, 0.4, "(T 0 0 6)", ""),  # a dense ball: TIR inside, towards the rim
        (1.5, 0.5, "(T 0 0 6)", "(I s2 s (S .4 .4 .4) (T .2 .1 0))"),  # glass in glass
        (1.5, 0.8, "(T 0 0 .3)", ""),  # the camera inside the glass sphere
        (1.0, 0.5, "(T 0 0 6)", ""),  # index 1: straight through
    ],
)
def test_hard_glass_cases_give_finite_colours(index, view, camera, inner):
    scene = parse_scene(GLASS.format(index=index, view=view, camera=camera, inner=inner))
    with np.errstate(all="raise"):
        image = raytracer.render(scene, size=(40, 40), spp=4, depth=5)
    assert np.all(np.isfinite(image)) and image.min() >= 0
    assert image.max() < 10  # no runaway weights: every bounce multiplies by mr or mt < 1


def test_a_ball_of_index_one_is_invisible_but_for_its_surface_terms():
    # mtn 1: every ray goes straight through; with mt 1 and no local terms or mirror,
    # the ball disappears (the wall behind it is seen as if it were not there).
    text = GLASS.format(index=1.0, view=0.5, camera="(T 0 0 6)", inner="")
    text = text.replace("(ma .05) (ml .05) (ms .5) (msp 60) (mr .1) (mt .85)", "(mr 0) (mt 1)")
    with_ball = raytracer.render(parse_scene(text), size=(24, 24), spp=1, depth=3)
    without = raytracer.render(
        parse_scene(text.replace("(I s1 s)", "")), size=(24, 24), spp=1, depth=3
    )
    np.testing.assert_allclose(with_ball, without, atol=1e-9)

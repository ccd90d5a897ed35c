"""Lights seen from surface points (SPEC.md section 3) and spawned-ray origins.

Point light: ``l = (L - p) / dist``, ``I = colour / (dist + deaddistance)^falloff``, shadow
rays up to (not onto) the light. Directional: ``l = -direction``, ``I = colour``.
"""

import numpy as np
import pytest

from raytracer.lights import directional, point, registry
from raytracer.lights.base import MAX_ATTENUATION, LightArrays
from raytracer.scene import parse_scene
from raytracer.world.model import flatten

COLOUR = np.array([0.9, 0.6, 0.3])


def points(*ps, dtype=np.float64):
    """Points as a component-major (3, N) array."""
    return np.array(ps, dtype=dtype).T


def test_point_light_direction_and_intensity_by_hand():
    # Light at (1, 2, 3), point at (4, 6, 3): dist = 5, l = (-3, -4, 0) / 5.
    s = point.sample(np.array([1.0, 2.0, 3.0]), COLOUR, 2.0, 0.5, points((4, 6, 3)))
    np.testing.assert_allclose(s.to_light.ravel(), [-0.6, -0.8, 0.0], rtol=0, atol=1e-16)
    # I = colour / (5 + 0.5)^2
    np.testing.assert_allclose(s.intensity.ravel(), COLOUR / 30.25, rtol=1e-15)


@pytest.mark.parametrize("falloff", [0.5, 1.0, 1.7, 3.0])
def test_point_light_intensity_follows_the_falloff_power(falloff):
    p = points((0, 0, 2), (0, 3, 0), (10, 0, 0))
    s = point.sample(np.zeros(3), COLOUR, falloff, 0.25, p)
    dist = np.array([2.0, 3.0, 10.0])
    np.testing.assert_allclose(s.intensity, COLOUR[:, None] / (dist + 0.25) ** falloff, rtol=1e-14)


def test_falloff_zero_gives_the_colour_exactly_at_any_distance():
    p = points((0, 0, 1e-300), (0, 0, 0), (3, 4, 5), (1e6, 0, 0))
    s = point.sample(np.zeros(3), COLOUR, 0.0, 0.0, p)
    assert np.array_equal(np.broadcast_to(s.intensity, (3, 4)), np.repeat(COLOUR[:, None], 4, 1))


def test_a_point_at_the_light_has_no_direction_and_finite_values():
    light = np.array([1.0, 2.0, 3.0])
    for falloff, dead in [(2.0, 0.0), (1.0, 0.1), (0.0, 0.0)]:
        s = point.sample(light, COLOUR, falloff, dead, points((1, 2, 3), (1, 2, 4)))
        assert s.to_light[:, 0].tolist() == [0.0, 0.0, 0.0]  # n.l = 0: no contribution
        assert s.to_light[:, 1].tolist() == [0.0, 0.0, -1.0]
        assert np.all(np.isfinite(s.intensity)) and np.all(np.isfinite(s.distance))


def test_deaddistance_zero_near_the_light_stays_finite_and_capped():
    p = points((0, 0, 1e-300), (0, 0, 1e-20), (0, 0, 1e-9), (0, 0, 1.0))
    for falloff in (1.0, 2.0, 8.0):
        s = point.sample(np.zeros(3), COLOUR, falloff, 0.0, p)
        assert np.all(np.isfinite(s.intensity))
        assert np.all(s.intensity <= COLOUR[:, None] * MAX_ATTENUATION)
        # Far from the cap the formula holds exactly: dist 1 gives the colour.
        np.testing.assert_allclose(s.intensity[:, 3], COLOUR, rtol=1e-15)
    # The cap also fits float32 (the film of a float32 render).
    s = point.sample(np.zeros(3), COLOUR, 2.0, 0.0, points((0, 0, 1e-30), dtype=np.float32))
    assert s.intensity.dtype == np.float32 and np.all(np.isfinite(s.intensity))


def test_intensity_does_not_grow_with_distance():
    z = np.geomspace(1e-12, 1e6, 200)
    p = np.stack([np.zeros_like(z), np.zeros_like(z), z])
    s = point.sample(np.zeros(3), COLOUR, 2.0, 0.0, p)
    assert np.all(np.diff(s.intensity[0]) <= 0)


def test_shadow_rays_keep_just_clear_of_the_light():
    light = np.array([1.0, 2.0, 3.0])
    p = points((4, 6, 3), (1, 2, -97), (1.5, 2, 3))
    s = point.sample(light, COLOUR, 0.0, 0.1, p)
    dist = np.array([5.0, 100.0, 0.5])
    np.testing.assert_allclose(s.distance, dist, rtol=1e-15)
    assert s.position.ravel().tolist() == light.tolist()
    # Clear by a few units of rounding of the coordinates, not by a fixed epsilon.
    scale = np.abs(light).max() + np.abs(p).max(axis=0) + dist
    assert np.all(s.margin > 0)
    assert np.all(s.margin <= 1e-12 * scale)


def test_directional_light():
    direction = np.array([0.0, -0.6, -0.8])
    s = directional.sample(direction, COLOUR)
    assert s.to_light.ravel().tolist() == [0.0, 0.6, 0.8]
    assert s.intensity.ravel().tolist() == COLOUR.tolist()
    assert s.distance == np.inf


# ---------------------------------------------------------------------------------------
# The registry and the world's light sets (raytracer/lights/registry.py, base.py)


def test_the_dialects_number_the_built_in_kinds_as_the_contract_says():
    stanford = {k: kind.name for k, kind in registry.numbering("stanford").items()}
    berkeley = {k: kind.name for k, kind in registry.numbering("berkeley").items()}
    assert stanford == {0: "ambient", 1: "directional", 2: "point", 3: "area"}
    assert berkeley == {0: "directional", 1: "point", 2: "spot", 3: "ambient"}
    # The integrator adds light in this order; it fixes the images' sums to the bit.
    assert registry.names()[:5] == ("ambient", "directional", "point", "spot", "area")


LIT_ROOM = """(Material m (ml 1)) (Sphere s (material m)) (Camera c)
(Light a (type 0) (color .1 .2 .3)) (Light b (type 0) (color .2 .2 .2))
(Light p (type 2) (color 1 1 1)) (Light q (type 2)) (Light z (type 3) (size 2))
(G g (I c1 c) (I s1 s (T 0 0 -5)) (I a1 a) (I b1 b) (I p1 p (T 1 2 3)) (I q1 q (T 0 -7 0))
     (I z1 z (T 0 9 0)))
(Render g)"""


def test_the_world_keeps_a_set_per_kind_that_shines_in_registry_order():
    lights = flatten(parse_scene(LIT_ROOM)).lights
    # Ambient lights add up to A and shine on nothing directly: no set of their own.
    np.testing.assert_allclose(lights.ambient, [0.3, 0.4, 0.5], rtol=1e-15)
    assert [s.kind for s in lights.kinds] == ["point", "area"]
    assert isinstance(lights.of_kind("point"), LightArrays) and lights.of_kind("spot") is None
    assert lights.of_kind("point").lit().tolist() == [True, False]  # q is black
    # The wall test's points: where point-like lights sit, not an area light's centre.
    assert lights.positions().tolist() == [[1, 2, 3], [0, -7, 0]]
    assert lights.sampled_count() == 1
    # The largest coordinate a light reaches: the area light's corner at y = 9, x = 1.
    assert flatten(parse_scene(LIT_ROOM)).coordinate_scale() == 9.0
    single = lights.astype(np.float32)
    assert single.ambient.dtype == single.of_kind("area").u.dtype == np.float32

"""Tests of the scalar reference tracer itself, against values computed by hand.

The camera used throughout is at the origin looking down -z with a viewport of half-width 1
at distance 1, so that with an odd image size the centre sample of the centre pixel travels
exactly along -z and hits a sphere at (0, 0, -5) on its pole (0, 0, -4), where the normal is
+z. Scenes are written inline and parsed with the project's parser; triangles (meshes of
OBJ text written to ``tmp_path``) sit in the plane z = -5 around that same centre ray.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from raytracer.scene import parse_scene
from raytracer.scene.model import Transform
from tests.reference_tracer import (
    _refracted,
    area_light_points,
    instance_matrix,
    render_reference,
    trace_reference,
)

CAMERA = "(Camera cam (l -1) (r 1) (b -1) (t 1) (n 1))"
C = np.array([0.2, 0.5, 0.8])


def scene(materials, body, extra=""):
    """A scene: a camera at the origin, the given definitions, one group ``g`` rendered."""
    text = f"{materials}\n{CAMERA}\n{extra}\n(G g (I c cam)\n{body})\n(Render g)\n"
    return parse_scene(text)


def mat(name="m", **coefficients):
    """A material of colour C; coefficients not given are 0, ``mr`` included."""
    values = {"ma": 0, "ml": 0, "ms": 0, "msp": 0, "msm": 0, "mr": 0} | coefficients
    subs = " ".join(f"({k} {v})" for k, v in values.items())
    return f"(Material {name} (color {C[0]} {C[1]} {C[2]}) {subs})"


def centre(s, **kwargs):
    """The centre pixel of a 3x3 render with one sample per pixel."""
    return render_reference(s, size=(3, 3), spp=1, **kwargs)[1, 1]


AMBIENT = "(Light amb (type 0) (color .5 .6 .7))"
A = np.array([0.5, 0.6, 0.7])
HEAD_ON = "(Light sun (type 1) (color .9 .8 .7))"  # travels along -z: l = +z
I_SUN = np.array([0.9, 0.8, 0.7])
BALL = "(Sphere ball (material m))"


# --------------------------------------------------------------------------
# Transforms


def test_transforms_compose_first_listed_first():
    scale = Transform("S", (2.0, 2.0, 2.0), None)
    move = Transform("T", (1.0, 0.0, 0.0), None)
    # Scale, then translate: the origin lands on (1, 0, 0), (1, 0, 0) on (3, 0, 0).
    m = instance_matrix((scale, move))
    assert m @ [0, 0, 0, 1] == pytest.approx([1, 0, 0, 1])
    assert m @ [1, 0, 0, 1] == pytest.approx([3, 0, 0, 1])


def test_rotation_is_counter_clockwise_about_its_axis():
    quarter = instance_matrix((Transform("R", (90.0, 0.0, 0.0, 1.0), None),))
    assert quarter[:3, :3] @ [1, 0, 0] == pytest.approx([0, 1, 0], abs=1e-15)
    # A third of a turn about (1, 1, 1) (not unit: it is normalised) cycles x -> y -> z.
    third = instance_matrix((Transform("R", (120.0, 1.0, 1.0, 1.0), None),))
    assert third[:3, :3] @ [1, 0, 0] == pytest.approx([0, 1, 0], abs=1e-15)
    assert third[:3, :3] @ [0, 1, 0] == pytest.approx([0, 0, 1], abs=1e-15)


# --------------------------------------------------------------------------
# Ambient, film orientation


def test_ambient_only_sphere_straight_ahead():
    s = scene(mat(ma=0.7) + BALL, "(I b ball (T 0 0 -5)) (I a amb)", AMBIENT)
    image = render_reference(s, size=(3, 3), spp=1)
    assert image.shape == (3, 3, 3)
    assert image[1, 1] == pytest.approx(0.7 * C * A, rel=1e-15)
    for corner in (image[0, 0], image[0, 2], image[2, 0], image[2, 2]):
        assert np.all(corner == 0.0)


def test_ambient_lights_add_up():
    extra = AMBIENT + "(Light amb2 (type 0) (color .1 .1 .1))"
    s = scene(mat(ma=1) + BALL, "(I b ball (T 0 0 -5)) (I a amb) (I a2 amb2)", extra)
    assert centre(s) == pytest.approx(C * (A + 0.1), rel=1e-14)


def test_row_zero_is_the_top_and_column_zero_the_left():
    # The centre sample of pixel (x=1, y=0) passes through (0, 2/3, -1), so through (0, 10/3, -5);
    # that of pixel (x=0, y=1) through (-10/3, 0, -5).
    body = "(I up ball (S .5 .5 .5) (T 0 {10/3} -5)) (I left ball (S .2 .2 .2) (T {-10/3} 0 -5))"
    s = scene(mat(ma=1) + BALL, body + "(I a amb)", AMBIENT)
    lit = np.any(render_reference(s, size=(3, 3), spp=1) > 0, axis=2)
    assert lit.tolist() == [[False, True, False], [True, False, False], [False, False, False]]


def test_pixel_is_the_plain_mean_of_its_samples():
    # With 2x2 samples over a 1x1 image, the samples sit at u, v in {1/4, 3/4}, through
    # (+-0.5, +-0.5, -1). A small sphere on one of those rays fills one sample in four.
    body = "(I b ball (S .1 .1 .1) (T -2.5 2.5 -5)) (I a amb)"
    s = scene(mat(ma=1) + BALL, body, AMBIENT)
    pixel = render_reference(s, size=(1, 1), spp=4)[0, 0]
    hit = trace_reference(s, [0, 0, 0], [-0.5, 0.5, -1])
    assert hit == pytest.approx(C * A)
    assert pixel == pytest.approx(C * A / 4, rel=1e-15)
    with pytest.raises(ValueError, match="perfect square"):
        render_reference(s, size=(1, 1), spp=2)


# --------------------------------------------------------------------------
# Directional and point lights


def test_directional_head_on_gives_the_lambert_term():
    s = scene(mat(ml=0.6) + BALL, "(I b ball (T 0 0 -5)) (I l sun)", HEAD_ON)
    assert centre(s) == pytest.approx(0.6 * C * I_SUN, rel=1e-15)


def test_directional_light_ignores_translation():
    # The direction is M applied to a vector (w = 0): moving the light changes nothing.
    s = scene(mat(ml=0.6) + BALL, "(I b ball (T 0 0 -5)) (I l sun (T 3 -7 2))", HEAD_ON)
    assert centre(s) == pytest.approx(0.6 * C * I_SUN, rel=1e-15)


def test_rotated_directional_light_and_cosine():
    # R about +y by asin(.6) turns (0, 0, -1) into (-.6, 0, -.8): l = (.6, 0, .8), n.l = .8.
    s = scene(mat(ml=1) + BALL, "(I b ball (T 0 0 -5)) (I l sun (R {asin(.6)/dgr} 0 1 0))", HEAD_ON)
    assert centre(s) == pytest.approx(0.8 * C * I_SUN, rel=1e-14)


def test_point_light_with_falloff_and_deaddistance():
    # Light at (3, 0, 0): from the pole (0, 0, -4) it is 5 away along (.6, 0, .8).
    extra = "(Light bulb (type 2) (color 2 3 4) (falloff 2) (deaddistance .5))"
    s = scene(mat(ml=0.5) + BALL, "(I b ball (T 0 0 -5)) (I l bulb (T 3 0 0))", extra)
    intensity = np.array([2.0, 3.0, 4.0]) / (5 + 0.5) ** 2
    assert centre(s) == pytest.approx(0.5 * C * intensity * 0.8, rel=1e-14)


def test_light_behind_the_surface_contributes_nothing():
    extra = "(Light bulb (type 2) (color 1 1 1) (falloff 0))"
    s = scene(mat(ml=1, ms=1) + BALL, "(I b ball (T 0 0 -5)) (I l bulb (T 0 0 -10))", extra)
    assert np.all(centre(s) == 0.0)


def test_light_inside_a_sphere_seen_from_outside_contributes_nothing():
    # From the pole, l = -n: n.l <= 0 (and the sphere's own surface, which the shadow ray
    # crosses at once) keep the negative Lambert term and the highlight out.
    extra = "(Light bulb (type 2) (color 1 1 1) (falloff 0))"
    s = scene(mat(ml=1, ms=1) + BALL, "(I b ball (T 0 0 -5)) (I l bulb (T 0 0 -5))", extra)
    assert np.all(centre(s) == 0.0)


@pytest.mark.parametrize(
    ("turn", "x", "cone"), [(0, 3, 1.0), (60, 3, 0.125), (60, 0, 1.0), (120, 0, 0.0)]
)
def test_berkeley_spot_light_scales_a_point_light_by_its_cone(turn, x, cone):
    # The Berkeley dialect's type 2 (SPEC.md section 10), at (0, 0, -2) over the pole
    # (0, 0, -4), aimed at it down -z and turned about y by ``turn`` degrees: cos theta =
    # cos(turn), and the pole gets cos^x of a point light's Lambert term (n.l = 1, I = 1).
    text = (
        "(Material m (color .2 .5 .8) (kd 1) (ks 0))"
        f"{BALL}{CAMERA}(Light spot (type 2) (color 1 1 1) (angularfalloff {x}))"
        f"(G g (I c cam) (I b ball (T 0 0 -5)) (I l spot (R {turn} 0 1 0) (T 0 0 -2)))"
        "(Render g)"
    )
    s = parse_scene(text)
    assert s.dialect == "berkeley"
    assert centre(s) == pytest.approx(cone * C, rel=1e-12, abs=1e-15)


# --------------------------------------------------------------------------
# Specular


def test_specular_peak_when_mirror_direction_and_view_align():
    # At the pole with l = +z, r = +z and -r.u = 1: the highlight is ms S I for any msp.
    s = scene(mat(ms=0.4, msp=50, msm=0.25) + BALL, "(I b ball (T 0 0 -5)) (I l sun)", HEAD_ON)
    S = 0.25 * C + 0.75
    assert centre(s) == pytest.approx(0.4 * S * I_SUN, rel=1e-15)


def test_metallic_highlight_takes_the_object_colour():
    s = scene(mat(ms=1, msp=3, msm=1) + BALL, "(I b ball (T 0 0 -5)) (I l sun)", HEAD_ON)
    assert centre(s) == pytest.approx(C * I_SUN, rel=1e-15)


@pytest.mark.parametrize("msp", [0, 1])
def test_zero_exponent_gives_a_flat_highlight_over_the_lit_side(msp):
    # Aim at the point whose normal is 60 degrees from +z: n.l = 1/2 (lit), while the mirror
    # direction r = (sin 120, 0, cos 120) points away from the eye, so -r.u < 0 there:
    # max(-r.u, 0) = 0 and 0^0 = 1 gives the full ms S I, 0^1 gives nothing.
    s = scene(mat(ml=0.3, ms=0.5, msp=msp) + BALL, "(I b ball (T 0 0 -5)) (I l sun)", HEAD_ON)
    p = np.array([math.sin(math.pi / 3), 0.0, -5 + math.cos(math.pi / 3)])
    expected = 0.3 * C * I_SUN * 0.5 + (0.5 * I_SUN if msp == 0 else 0.0)
    assert trace_reference(s, [0, 0, 0], p) == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------
# Shadows


SIDE_BULB = "(Light bulb (type 2) (color 1 1 1) (falloff 0))"


def test_shadow_by_a_second_sphere_leaves_only_ambient():
    # The light at (3, 0, 0); a small sphere half-way along the shadow ray from the pole,
    # clear of the camera ray along the z axis.
    body = "(I b ball (T 0 0 -5)) (I o ball (S .3 .3 .3) (T 1.5 0 -2)) (I l bulb (T 3 0 0))"
    s = scene(mat(ma=1, ml=1) + BALL, body + "(I a amb)", SIDE_BULB + AMBIENT)
    assert centre(s) == pytest.approx(C * A, rel=1e-15)


def test_point_light_is_not_shadowed_by_what_lies_beyond_it():
    # The same occluder on the far side of the light, on the same line.
    body = "(I b ball (T 0 0 -5)) (I o ball (S .3 .3 .3) (T 6 0 4)) (I l bulb (T 3 0 0))"
    s = scene(mat(ml=1) + BALL, body, SIDE_BULB)
    assert centre(s) == pytest.approx(0.8 * C, rel=1e-14)


def test_directional_light_is_shadowed_at_any_distance():
    # l = (.6, 0, .8): an occluder 100 units up the light's line still shadows the pole.
    light = "(I l sun (R {asin(.6)/dgr} 0 1 0))"
    far = "(I o ball (T 60 0 76))"
    s = scene(mat(ml=1) + BALL, "(I b ball (T 0 0 -5))" + light, HEAD_ON)
    shadowed = scene(mat(ml=1) + BALL, "(I b ball (T 0 0 -5))" + far + light, HEAD_ON)
    assert centre(s) == pytest.approx(0.8 * C * I_SUN, rel=1e-14)
    assert np.all(centre(shadowed) == 0.0)


# --------------------------------------------------------------------------
# Reflection


TWO_MIRRORS = (
    "(Material front (color 1 1 1) (ma .25) (mr .5))"
    "(Material back (color 1 1 1) (ma .5) (mr .5))"
    "(Sphere f (material front)) (Sphere k (material back))"
)


def test_one_mirror_bounce_adds_mr_times_the_colour_seen():
    # The pole's bounce ray goes back along +z, past the eye, onto a sphere behind the camera.
    materials = mat("m", mr=0.5) + mat("b", ma=0.6) + BALL + "(Sphere behind (material b))"
    s = scene(materials, "(I f ball (T 0 0 -5)) (I k behind (T 0 0 5)) (I a amb)", AMBIENT)
    assert centre(s) == pytest.approx(0.5 * 0.6 * C * A, rel=1e-15)
    assert np.all(centre(s, depth=0) == 0.0)


@pytest.mark.parametrize("depth", [0, 1, 2, 3])
def test_depth_limits_the_number_of_bounces(depth):
    # Two facing mirrors: colour = a_f + mr (a_k + mr (a_f + ...)), cut after `depth` bounces.
    s = scene(TWO_MIRRORS, "(I f f (T 0 0 -5)) (I k k (T 0 0 5)) (I a amb)", AMBIENT)
    expected, ambients = np.zeros(3), [0.25, 0.5, 0.25, 0.5]
    for bounce in reversed(range(depth + 1)):
        expected = ambients[bounce] * A + 0.5 * expected
    assert centre(s, depth=depth) == pytest.approx(expected, rel=1e-14)


# --------------------------------------------------------------------------
# Placement: ellipsoids, inside hits, cameras


def test_ellipsoid_normal_uses_the_inverse_transpose():
    # x^2/4 + y^2 + z^2 = 1, hit from +z at x = 1: p = (1, 0, sqrt(3/4)), n ~ (1/4, 0, sqrt(3/4)).
    s = scene(mat(ml=1) + BALL, "(I b ball (S 2 1 1)) (I l sun)", HEAD_ON)
    z = math.sqrt(0.75)
    cosine = z / math.hypot(0.25, z)
    assert trace_reference(s, [1, 0, 5], [0, 0, -1]) == pytest.approx(cosine * C * I_SUN)


def test_rotated_ellipsoid_normal_is_not_the_inverse_alone():
    # Scaled, then turned a quarter about +z: x^2 + y^2/4 + z^2 = 1. Hit from +z at y = 1:
    # p = (0, 1, sqrt(3/4)), n ~ (0, 1/4, sqrt(3/4)). The light travels along -(0, 1, 1).
    body = "(I b ball (S 2 1 1) (R 90 0 0 1)) (I l sun (R -45 1 0 0))"
    s = scene(mat(ml=1) + BALL, body, HEAD_ON)
    z = math.sqrt(0.75)
    n = np.array([0.0, 0.25, z]) / math.hypot(0.25, z)
    l = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)  # noqa: E741 - SPEC.md's name
    assert trace_reference(s, [0, 1, 5], [0, 0, -1]) == pytest.approx((n @ l) * C * I_SUN)


def test_hit_from_inside_flips_the_normal():
    # The eye and a point light at the centre of a big sphere: every hit faces the light.
    s = scene(mat(ml=1) + BALL, "(I b ball (S 10 10 10)) (I l bulb)", SIDE_BULB)
    assert centre(s) == pytest.approx(C, rel=1e-14)


def test_camera_is_placed_by_its_instance_transform():
    # Turned a quarter about +y the camera looks along -x; moved to (5, 0, 0) it sees the
    # sphere at the origin. The other order moves it to (0, 0, -5), looking away.
    def with_camera(transforms):
        text = (
            f"{mat(ma=1)}{BALL}{AMBIENT}{CAMERA}"
            f"(G rig (I c cam {transforms}))"
            "(G g (I r rig (T 0 0 0)) (I b ball) (I a amb))(Render g)"
        )
        return parse_scene(text)

    assert centre(with_camera("(R 90 0 1 0) (T 5 0 0)")) == pytest.approx(C * A)
    assert np.all(centre(with_camera("(T 5 0 0) (R 90 0 1 0)")) == 0.0)


def test_nested_group_transform_is_parent_times_child():
    # The child scales the unit sphere by 2, the parent moves it: radius 2 at (0, 0, -5), so
    # the centre ray hits at z = -3; a point light at the eye makes that distance visible.
    text = (
        f"{mat(ml=1)}{BALL}{CAMERA}(Light bulb (type 2) (color 1 1 1) (falloff 1) (deaddistance 0))"
        "(G inner (I b ball (S 2 2 2)))"
        "(G g (I c cam) (I l bulb) (I i inner (T 0 0 -5)))(Render g)"
    )
    assert centre(parse_scene(text)) == pytest.approx(C / 3, rel=1e-14)


def test_last_camera_met_wins():
    # The second camera, met later in the traversal, looks away from the sphere.
    text = (
        f"{mat(ma=1)}{BALL}{AMBIENT}{CAMERA}"
        "(G g (I c cam) (I b ball (T 0 0 -5)) (I a amb) (I c2 cam (R 180 0 1 0)))(Render g)"
    )
    assert np.all(centre(parse_scene(text)) == 0.0)


# --------------------------------------------------------------------------
# Dialects and scope


def test_berkeley_light_numbering():
    # Berkeley: type 0 directional, 3 ambient; ka kd ks for ma ml ms.
    text = (
        "(Material m (color .2 .5 .8) (ka .5) (kd .25) (ks 0))"
        f"{BALL}{CAMERA}"
        "(Light d (type 0) (color .9 .8 .7)) (Light a (type 3) (color .5 .6 .7))"
        "(G g (I c cam) (I b ball (T 0 0 -5)) (I dl d) (I al a))(Render g)"
    )
    s = parse_scene(text)
    assert s.dialect == "berkeley"
    assert centre(s) == pytest.approx(0.5 * C * A + 0.25 * C * I_SUN, rel=1e-15)


# --------------------------------------------------------------------------
# Triangle meshes (SPEC.md section 6)

# A triangle in the plane z = 0 around the origin; placed by (T 0 0 -5) the centre ray meets
# it at (0, 0, -5), well inside, while the other eight sample rays of a 3x3 image pass
# through x, y = 0 or +-10/3 there, outside it.
TRIANGLE = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n"  # counter-clockwise seen from +z
BACKWARDS = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 3 2\n"  # the same, clockwise
# The square [-1, 1]^2 as two triangles split along its diagonal from (-1, -1) to (1, 1),
# which the centre ray meets exactly.
QUAD = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n"


def mesh_scene(tmp_path: Path, obj: str, materials, body, extra=""):
    """A ``scene()`` whose file also includes the OBJ text as mesh ``tri`` of material ``m``."""
    (tmp_path / "tri.obj").write_text(obj)
    include = '(Include tri "tri.obj" (material m))'
    text = f"{materials}\n{include}\n{CAMERA}\n{extra}\n(G g (I c cam)\n{body})\n(Render g)\n"
    return parse_scene(text, path=tmp_path / "scene.scd")


def test_ambient_only_triangle_straight_ahead(tmp_path: Path):
    s = mesh_scene(tmp_path, TRIANGLE, mat(ma=0.7), "(I t tri (T 0 0 -5)) (I a amb)", AMBIENT)
    image = render_reference(s, size=(3, 3), spp=1)
    assert image[1, 1] == pytest.approx(0.7 * C * A, rel=1e-15)
    outside = np.ones((3, 3), dtype=bool)
    outside[1, 1] = False
    assert np.all(image[outside] == 0.0)


def test_a_ray_through_the_shared_edge_of_two_triangles_hits(tmp_path: Path):
    s = mesh_scene(tmp_path, QUAD, mat(ma=1), "(I t tri (T 0 0 -5)) (I a amb)", AMBIENT)
    assert centre(s) == pytest.approx(C * A, rel=1e-15)


def test_directional_head_on_gives_the_lambert_term_on_a_triangle(tmp_path: Path):
    s = mesh_scene(tmp_path, TRIANGLE, mat(ml=0.6), "(I t tri (T 0 0 -5)) (I l sun)", HEAD_ON)
    assert centre(s) == pytest.approx(0.6 * C * I_SUN, rel=1e-15)


def test_triangle_normal_is_that_of_the_placed_corners(tmp_path: Path):
    # The plane x + z = 0, scaled by (S 2 1 1), becomes x/2 + z = 0: normal (1, 0, 2)/sqrt(5),
    # so n.l = 2/sqrt(5) for l = +z (M applied to the file's normal would give 1/sqrt(5)).
    # The origin, the centroid of the corners in x, y, lands where the centre ray meets it.
    obj = "v 1 0 -1\nv 0 1 0\nv -1 -1 1\nf 1 2 3\n"
    s = mesh_scene(tmp_path, obj, mat(ml=1), "(I t tri (S 2 1 1) (T 0 0 -5)) (I l sun)", HEAD_ON)
    assert centre(s) == pytest.approx(2 / math.sqrt(5) * C * I_SUN, rel=1e-14)


@pytest.mark.parametrize("obj", [TRIANGLE, BACKWARDS], ids=["counter-clockwise", "clockwise"])
def test_winding_does_not_matter_for_shading(tmp_path: Path, obj):
    # Clockwise, the face normal is -z, away from the eye; turned to face the ray it is +z,
    # so the head-on light gives the Lambert term and the full highlight (r = +z) either way.
    s = mesh_scene(
        tmp_path, obj, mat(ml=0.6, ms=0.4, msp=30), "(I t tri (T 0 0 -5)) (I l sun)", HEAD_ON
    )
    assert centre(s) == pytest.approx(0.6 * C * I_SUN + 0.4 * I_SUN, rel=1e-15)


def test_triangle_shadows_a_sphere(tmp_path: Path):
    # The shadow ray from the pole (0, 0, -4) to the light at (3, 0, 0) passes (1.5, 0, -2);
    # the triangle, placed there in the plane z = -2, is clear of the camera ray along the z
    # axis. Placed at (1.5, 3, -2) instead, it lets the light through.
    small = "v -.3 -.3 0\nv .3 -.3 0\nv 0 .3 0\nf 1 2 3\n"

    def pole(offset):
        body = f"(I b ball (T 0 0 -5)) (I o tri (T {offset})) (I l bulb (T 3 0 0)) (I a amb)"
        return centre(
            mesh_scene(tmp_path, small, mat(ma=1, ml=1) + BALL, body, SIDE_BULB + AMBIENT)
        )

    assert pole("1.5 0 -2") == pytest.approx(C * A, rel=1e-15)
    assert pole("1.5 3 -2") == pytest.approx(C * A + 0.8 * C, rel=1e-14)


# --------------------------------------------------------------------------
# Refraction (SPEC.md section 7)

GLASS_BALL = "(Sphere glass (material gl))"
TARGET = "(Sphere target (material b))"


def glass(name="gl", **coefficients):
    """A transparent material of colour C: ``mt`` and ``mtn`` as given, the rest 0."""
    return mat(name, **({"mt": 0.5, "mtn": 1.5} | coefficients))


@pytest.mark.parametrize("index", [1.5, 2.5, 0])
def test_a_ray_through_the_centre_of_a_glass_sphere_goes_straight_on(index):
    # Head on, Snell's law bends nothing: the ray leaves the far pole (0, 0, -6) along -z and
    # meets the sphere behind. Crossing both walls, it passes mt^2 of what it sees there; each
    # wall adds its own ambient term g, the far one through one crossing.
    materials = glass(ma=0.1, mtn=index) + mat("b", ma=0.6) + GLASS_BALL + TARGET
    s = scene(materials, "(I f glass (T 0 0 -5)) (I k target (T 0 0 -10)) (I a amb)", AMBIENT)
    g, b, mt = 0.1 * C * A, 0.6 * C * A, 0.5
    assert centre(s) == pytest.approx(g + mt * (g + mt * b), rel=1e-12)
    # Each crossing is a bounce: depth 1 ends the ray at the far wall, depth 0 at the near.
    assert centre(s, depth=1) == pytest.approx(g + mt * g, rel=1e-12)
    assert centre(s, depth=0) == pytest.approx(g, rel=1e-15)
    # The course's renders: the glass is opaque.
    assert centre(s, transmission=False) == pytest.approx(g, rel=1e-15)


def test_transmission_adds_to_the_local_and_the_mirror_terms():
    # One bounce: the mirror ray from the pole meets the sphere behind the camera, the
    # transmitted one the far wall from inside (its local term only).
    materials = glass(ma=0.1, mr=0.5) + mat("b", ma=0.6) + GLASS_BALL + TARGET
    s = scene(materials, "(I f glass (T 0 0 -5)) (I k target (T 0 0 5)) (I a amb)", AMBIENT)
    g, b = 0.1 * C * A, 0.6 * C * A
    assert centre(s, depth=1) == pytest.approx(g + 0.5 * b + 0.5 * g, rel=1e-12)


# A slab of glass between the planes z = -2 (normal +z) and z = -3 (normal -z), each a
# square of side 20 as two triangles wound outward: open, but its winding tells in from out.
SLAB = """\
v -10 -10 -2
v 10 -10 -2
v 10 10 -2
v -10 10 -2
v -10 -10 -3
v 10 -10 -3
v 10 10 -3
v -10 10 -3
f 1 2 3
f 1 3 4
f 5 7 6
f 5 8 7
"""


@pytest.mark.parametrize("index", [1.5, 2.5])
def test_a_glass_slab_shifts_a_ray_sideways_by_snells_law(tmp_path: Path, index):
    # A ray from the origin 30 degrees off -z enters the slab at x1 = 2 tan 30, bends to
    # theta2 = asin(sin 30 / index), crosses it to x2 = x1 + tan theta2 and leaves parallel
    # to where it came from. A small target two units further on that line is hit; the
    # straight line (mtn 1) passes it by d sin(30 - theta2) / cos theta2 > 0.1.
    theta1 = math.radians(30)
    theta2 = math.asin(math.sin(theta1) / index)
    direction = np.array([math.sin(theta1), 0.0, -math.cos(theta1)])
    exit_point = np.array([2 * math.tan(theta1) + math.tan(theta2), 0.0, -3.0])
    target = exit_point + 2 * direction
    body = "(I s tri) (I k target (S .05 .05 .05) (T {} {} {})) (I a amb)".format(*target)

    def seen(mtn, **kwargs):
        materials = glass("m", mtn=mtn) + mat("b", ma=1) + TARGET
        s = mesh_scene(tmp_path, SLAB, materials, body, AMBIENT)
        return trace_reference(s, [0, 0, 0], direction, **kwargs)

    assert seen(index) == pytest.approx(0.5**2 * C * A, rel=1e-12)
    assert np.all(seen(index, transmission=False) == 0.0)
    assert np.all(seen(1) == 0.0)


def test_total_internal_reflection_inside_a_glass_sphere_repeats(tmp_path: Path):
    # From (0, .9, 0) inside the unit glass sphere, a ray along +x meets the wall at
    # sin(incidence) = .9 > 1/1.5: totally reflected, and (the angle of incidence in a
    # sphere never changes) again at every bounce. Each wall adds its ambient term g and
    # passes on mt of what it sees, so depth 3 gives g (1 + mt + mt^2 + mt^3), finite.
    s = scene(glass(ma=0.1) + GLASS_BALL, "(I f glass) (I a amb)", AMBIENT)
    g, mt = 0.1 * C * A, 0.5
    expected = g * (1 + mt + mt**2 + mt**3)
    assert trace_reference(s, [0, 0.9, 0], [1, 0, 0]) == pytest.approx(expected, rel=1e-12)
    # At index 1 nothing is reflected: the ray leaves into the void, which is black.
    s1 = scene(glass(ma=0.1, mtn=1) + GLASS_BALL, "(I f glass) (I a amb)", AMBIENT)
    assert trace_reference(s1, [0, 0.9, 0], [1, 0, 0]) == pytest.approx(g, rel=1e-12)


@pytest.mark.parametrize("height", [1 / 1.5, 0.999, 1 - 1e-9])
def test_grazing_and_critical_rays_inside_glass_stay_finite(height):
    # At the critical angle (sin = 1/mtn, k = 0) and at grazing incidence from inside.
    body = "(I f glass) (I a amb) (I l sun (R 30 1 1 0))"
    s = scene(glass(ma=0.1, ml=0.5, ms=0.5, msp=20, mr=0.3) + GLASS_BALL, body, AMBIENT + HEAD_ON)
    colour = trace_reference(s, [0, height, 0], [1, 0, 0], depth=6)
    assert np.all(np.isfinite(colour)) and colour.max() > 0


def test_a_camera_inside_a_glass_sphere_sees_out_through_it():
    # From the centre every ray leaves head on, unbent: the inside wall's ambient term g
    # and mt of the sphere the wall hides.
    materials = glass(ma=0.1) + mat("b", ma=0.6) + GLASS_BALL + TARGET
    s = scene(materials, "(I f glass (S 2 2 2)) (I k target (T 0 0 -5)) (I a amb)", AMBIENT)
    assert centre(s) == pytest.approx(0.1 * C * A + 0.5 * 0.6 * C * A, rel=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_the_refracted_direction_obeys_snells_law(seed):
    # Against the geometry of Snell's law, not its vector formula: unit length, in the plane
    # of the ray and the normal, on the far side, sin(theta2) = eta sin(theta1).
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        if u @ n > 0:
            u = -u
        eta = rng.uniform(0.3, 3.0)
        sin1 = np.linalg.norm(np.cross(u, n))
        w = _refracted(u, n, eta)
        if eta * sin1 > 1 + 1e-12:
            assert w is None
            continue
        if eta * sin1 > 1 - 1e-12:
            continue  # the critical angle, within rounding
        assert np.linalg.norm(w) == pytest.approx(1, abs=1e-12)
        assert w @ n < 0
        assert w @ np.cross(u, n) == pytest.approx(0, abs=1e-12)  # coplanar
        assert np.linalg.norm(np.cross(w, n)) == pytest.approx(eta * sin1, abs=1e-12)
        # Bent in the ray's own sense around the normal, not mirrored across it.
        assert (w - (w @ n) * n) @ (u - (u @ n) * n) >= 0


# --------------------------------------------------------------------------
# Transparent shadows (SPEC.md section 7)

# The light at (3, 0, 0) sees the pole (0, 0, -4) along (.6, 0, .8): the shadow ray passes
# (1.5, 0, -2) and (.75, 0, -3), clear of the camera ray along the z axis.
OCCLUDED = "(I b ball (T 0 0 -5)) (I l bulb (T 3 0 0)) (I a amb)"
ONE_GLASS = " (I o glass (S .3 .3 .3) (T 1.5 0 -2))"
TWO_GLASS = ONE_GLASS + " (I o2 glass (S .2 .2 .2) (T .75 0 -3))"


@pytest.mark.parametrize("index", [1, 2.5])
def test_a_glass_occluder_passes_mt_squared_of_the_light(index):
    # Crossed twice, and not bent, whatever its index.
    materials = mat(ma=1, ml=1) + glass(mt=0.6, mtn=index) + BALL + GLASS_BALL
    s = scene(materials, OCCLUDED + ONE_GLASS, SIDE_BULB + AMBIENT)
    assert centre(s) == pytest.approx(C * A + 0.8 * C * 0.6**2, rel=1e-12)
    # Opaque as the course drew it: the ambient term alone.
    assert centre(s, transmission=False) == pytest.approx(C * A, rel=1e-15)


def test_every_crossing_on_the_way_multiplies_the_light():
    materials = mat(ma=1, ml=1) + glass(mt=0.6) + BALL + GLASS_BALL
    s = scene(materials, OCCLUDED + TWO_GLASS, SIDE_BULB + AMBIENT)
    assert centre(s) == pytest.approx(C * A + 0.8 * C * 0.6**4, rel=1e-12)


def test_an_opaque_occluder_blocks_what_glass_lets_through():
    materials = mat(ma=1, ml=1) + glass(mt=0.6) + mat("dark") + BALL + GLASS_BALL
    opaque = " (I o3 dark_ball (S .2 .2 .2) (T .75 0 -3))"
    s = scene(
        materials + "(Sphere dark_ball (material dark))",
        OCCLUDED + ONE_GLASS + opaque,
        SIDE_BULB + AMBIENT,
    )
    assert centre(s) == pytest.approx(C * A, rel=1e-15)


def test_a_directional_light_through_glass_at_any_distance():
    # l = (.6, 0, .8): a glass ball 100 units up the light's line passes mt^2.
    body = "(I b ball (T 0 0 -5)) (I o glass (T 60 0 76)) (I l sun (R {asin(.6)/dgr} 0 1 0))"
    s = scene(mat(ml=1) + glass(mt=0.3) + BALL + GLASS_BALL, body, HEAD_ON)
    assert centre(s) == pytest.approx(0.8 * C * I_SUN * 0.3**2, rel=1e-12)


def test_glass_beyond_a_point_light_casts_no_shadow():
    body = "(I b ball (T 0 0 -5)) (I o glass (S .3 .3 .3) (T 6 0 4)) (I l bulb (T 3 0 0))"
    s = scene(mat(ml=1) + glass(mt=0.6) + BALL + GLASS_BALL, body, SIDE_BULB)
    assert centre(s) == pytest.approx(0.8 * C, rel=1e-14)


# --------------------------------------------------------------------------
# Area lights (SPEC.md section 8)


def with_side(s, name, side):
    """The scene ``s`` with its light ``name`` given the area-light side ``side``."""
    light = s.definitions[name]
    light = dataclasses.replace(light, params=tuple({**dict(light.params), "size": side}.items()))
    return dataclasses.replace(s, definitions=s.definitions | {name: light})


PANEL = "(Light panel (type 3) (color 2 3 4) (falloff 1) (deaddistance .2))"
POINT = "(Light panel (type 2) (color 2 3 4) (falloff 1) (deaddistance .2))"
# A lit sphere, half in the shadow of a second one, under the light at (1, 3, 0).
UNDER_LIGHT = "(I b ball (T 0 0 -5)) (I o ball (S .4 .4 .4) (T .5 1.5 -3.5)) (I l panel (T 1 3 0))"


def test_the_stanford_type_3_is_an_area_light_and_lights():
    s = scene(mat(ml=1) + BALL, UNDER_LIGHT, PANEL)
    assert render_reference(s, size=(5, 5), spp=1).max() > 0


@pytest.mark.parametrize(("side", "samples"), [(0.0, 16), (0.0, 64), (2.0, 1), (0.3, 1)])
def test_an_area_light_of_side_0_or_one_sample_is_exactly_a_point_light(side, samples):
    materials = mat(ma=0.2, ml=0.6, ms=0.4, msp=20, mr=0.3) + BALL
    point = scene(materials, UNDER_LIGHT, POINT)
    area = with_side(scene(materials, UNDER_LIGHT, PANEL), "panel", side)
    expected = render_reference(point, size=(7, 7), spp=4)
    assert expected.max() > 0
    image = render_reference(area, size=(7, 7), spp=4, light_samples=samples)
    np.testing.assert_array_equal(image, expected)


def test_the_four_sample_points_are_the_cell_centres_placed_by_the_instance():
    # Side 2, g = 2: local (+-.5, 0, +-.5); scaled by (1, 1, 3), turned a quarter about +z
    # ((x, y, z) -> (-y, x, z)), moved by (1, 2, 3).
    light = with_side(scene("", "", PANEL), "panel", 2.0).definitions["panel"]
    transforms = (
        Transform("S", (1.0, 1.0, 3.0), None),
        Transform("R", (90.0, 0.0, 0.0, 1.0), None),
        Transform("T", (1.0, 2.0, 3.0), None),
    )
    points = area_light_points(light, instance_matrix(transforms), 4)
    expected = [(1, 1.5, 1.5), (1, 1.5, 4.5), (1, 2.5, 1.5), (1, 2.5, 4.5)]
    assert sorted(tuple(p) for p in np.round(points, 12)) == expected


def test_an_area_light_without_a_side_has_the_default_one():
    light = scene("", "", PANEL).definitions["panel"]
    points = area_light_points(light, np.eye(4), 4)
    assert sorted(tuple(p) for p in np.round(points, 12)) == [
        (x, 0, z) for x in (-0.075, 0.075) for z in (-0.075, 0.075)
    ]
    with pytest.raises(ValueError, match="perfect square"):
        area_light_points(light, np.eye(4), 8)
    with pytest.raises(ValueError, match="perfect square"):
        render_reference(scene(mat(ml=1) + BALL, UNDER_LIGHT, PANEL), size=(1, 1), light_samples=5)


# A panel of side 2 at the origin, turned to face -z by a quarter turn about +x, lights the
# pole (0, 0, -4) from its 4 sample points (+-.5, +-.5, 0). A flat ellipsoid across the
# shadow rays of the two with x = +.5 (x from .05 to .65 at z = -2, where they pass
# x = .25) leaves the camera ray and the other two alone.
SOFT = "(I b ball (T 0 0 -5)) (I l panel (R 90 1 0 0))"
BLIND = " (I o blind (S .3 1 .1) (T .35 0 -2))"


@pytest.mark.parametrize(("mt", "share"), [(0.0, 2.0), (0.5, 2.5), (None, 4.0)])
def test_an_occluder_hiding_half_the_samples_lets_half_the_light_through(mt, share):
    # Each sample: colour/4 with l = (-+.5, +-.5, 4)/sqrt(16.5), so n.l = 4/sqrt(16.5) and
    # ml C (I/4) n.l = C I / sqrt(16.5). Through glass the hidden ones pass mt^2 each.
    panel = "(Light panel (type 3) (color 1 1 1) (falloff 0))"
    materials = mat(ml=1) + glass(mt=mt or 0.0) + BALL + "(Sphere blind (material gl))"
    s = with_side(scene(materials, SOFT + (BLIND if mt is not None else ""), panel), "panel", 2.0)
    expected = share * C / math.sqrt(16.5)
    assert centre(s, light_samples=4) == pytest.approx(expected, rel=1e-12)
    # A point light at the centre (0, 0, 0) lights the pole head on, past the occluder.
    assert centre(s, light_samples=1) == pytest.approx(C, rel=1e-12)

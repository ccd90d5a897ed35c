"""The mistakes catalogue as renders (integrator/mistakes.py): each changes what its entry says.

Each test renders a small scene of tests/data/mistakes with and without one mistake and
checks the difference against what the catalogue defines, in closed form where there is
one: the same scene with the entry's change written into the file, a term left out, the
rows reversed, the encoding applied.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.integrator import mistakes
from raytracer.io.images import to_8bit

DATA = Path(__file__).parents[1] / "data" / "mistakes"
SHOWCASE = (DATA / "showcase.scd").read_text()
PLAIN = (DATA / "plain.scd").read_text()
SIZE = (32, 32)


def render(text, **options):
    return raytracer.render(raytracer.parse_scene(text), size=SIZE, **options)


def test_the_table_holds_every_catalogue_name_with_its_entry_quoted(shared_dir):
    text = (shared_dir / "MISTAKES.md").read_text()
    rows = dict(re.findall(r"^\| `([a-z-]+)` \| (.*) \|$", text, flags=re.MULTILINE))
    assert set(rows) == set(mistakes.NAMES)
    assert len(mistakes.NAMES) == 12
    for name, entry in rows.items():
        quoted = mistakes.lookup(name).entry
        assert quoted[0].lower() + quoted[1:].rstrip(".") == entry, name


def test_an_unknown_name_is_refused_with_the_list_of_names():
    # The settings (the lowest stage) hold the name; the catalogue, in the integrator,
    # refuses an unknown one when the render is prepared, before any ray.
    scene = raytracer.parse_scene(
        "(Material m (color 1 1 1) (ml 1)) (Sphere s (material m)) (Camera c)"
        " (G g (I c1 c) (I s1 s (T 0 0 -3))) (Render g)"
    )
    with pytest.raises(ValueError, match="no-ambient, no-shadows"):
        raytracer.render(scene, size=(4, 4), mistake="no-shadow")


def test_an_ordinary_render_is_the_one_without_a_mistake():
    assert raytracer.RenderSettings().mistake is None
    assert np.array_equal(render(SHOWCASE), render(SHOWCASE, mistake=None))


def test_no_ambient_leaves_out_exactly_the_ambient_term():
    # No mirror and no glass: the ambient term is the first hits' alone.
    terms = raytracer.render_terms(raytracer.parse_scene(PLAIN), size=SIZE)
    mistaken = render(PLAIN, mistake="no-ambient")
    np.testing.assert_allclose(mistaken, terms["beauty"] - terms["ambient"], atol=1e-12)


def test_no_shadows_only_brightens_and_matches_a_scene_without_occluders():
    mistaken = render(PLAIN, mistake="no-shadows")
    correct = render(PLAIN)
    assert np.all(mistaken >= correct - 1e-12)
    assert np.any(mistaken > correct + 0.05)  # the ball's shadow on the floor is gone
    # A lone floor casts no shadow: the mistake changes nothing there.
    floor_only = PLAIN.replace("(I b ball (T 0 0 -5.5))", "")
    np.testing.assert_array_equal(render(floor_only, mistake="no-shadows"), render(floor_only))


def test_no_shadows_also_lets_all_light_through_glass():
    glassy = PLAIN.replace("(ml .7) (mr 0)", "(ml .7) (mr 0) (mt .5) (mtn 1)")
    mistaken = render(glassy, mistake="no-shadows", depth=0)
    unshadowed = render(glassy.replace("(I b ball (T 0 0 -5.5))", ""), depth=0)
    floor = mistaken[-4:]  # the floor's rows, beyond the ball's shadow and the ball
    np.testing.assert_allclose(floor, unshadowed[-4:], atol=1e-12)


def test_no_shadows_lights_every_point_of_an_area_light_too():
    lamp = "(Light lamp (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))"
    panel = "(Light lamp (type 3) (color 3 3 3) (falloff 1) (deaddistance 1) (size 1.5))"
    text = PLAIN.replace(lamp, panel)

    def terms(scene_text, **options):
        scene = raytracer.parse_scene(scene_text)
        return raytracer.render_terms(scene, size=SIZE, light_samples=9, **options)

    mistaken, correct = terms(text, mistake="no-shadows"), terms(text)
    unshadowed = terms(text.replace("(I b ball (T 0 0 -5.5))", ""))
    floor = (mistaken["ambient"] == unshadowed["ambient"]).all(axis=2)  # the ball not in front
    assert np.abs(correct["beauty"] - unshadowed["beauty"])[floor].max() > 0.05  # a shadow
    np.testing.assert_array_equal(mistaken["beauty"][floor], unshadowed["beauty"][floor])


@pytest.mark.parametrize(
    ("name", "edit"),
    [
        ("no-falloff", lambda s: s.replace("(falloff 1)", "(falloff 0)")),
        ("specular-always-white", lambda s: re.sub(r"\(msm [.\d]+\)", "(msm 0)", s)),
        ("no-reflection", lambda s: re.sub(r"\(mr [.\d]+\)", "(mr 0)", s)),
        (
            "directional-reversed",
            lambda s: s.replace("(I s sun (R -50", "(I s sun (R 180 1 0 0) (R -50"),
        ),
    ],
)
def test_a_world_mistake_is_its_entry_written_into_the_scene(name, edit):
    edited = edit(SHOWCASE)
    assert edited != SHOWCASE
    mistaken = render(SHOWCASE, mistake=name)
    assert not np.allclose(mistaken, render(SHOWCASE), atol=1e-3)
    np.testing.assert_allclose(mistaken, render(edited), atol=1e-9)


def test_no_reflection_keeps_refraction():
    terms = raytracer.render_terms(raytracer.parse_scene(SHOWCASE), size=SIZE)
    mistaken = raytracer.render_terms(
        raytracer.parse_scene(SHOWCASE), size=SIZE, mistake="no-reflection"
    )
    assert not mistaken["reflection"].any()
    assert mistaken["refraction"].any()
    np.testing.assert_array_equal(mistaken["diffuse"], terms["diffuse"])


def test_blinn_changes_the_specular_term_only():
    scene = raytracer.parse_scene(SHOWCASE)
    correct = raytracer.render_terms(scene, size=SIZE, depth=0)
    blinn = raytracer.render_terms(scene, size=SIZE, depth=0, mistake="blinn-specular")
    for name in ("ambient", "diffuse"):
        np.testing.assert_array_equal(blinn[name], correct[name])
    assert np.abs(blinn["specular"] - correct["specular"]).max() > 0.05


def test_blinn_highlight_is_the_half_vector_cosine():
    from raytracer.integrator import shading

    rng = np.random.default_rng(1)
    n, to_light, v = (rng.normal(size=(3, 50)) for _ in range(3))
    n, to_light, v = (x / np.linalg.norm(x, axis=0) for x in (n, to_light, v))
    h = (to_light - v) / np.linalg.norm(to_light - v, axis=0)
    expected = np.clip(np.sum(n * h, axis=0), 0, 1) ** 7
    np.testing.assert_allclose(
        shading.blinn_highlight(n, to_light, v, msp=7.0), expected, atol=1e-12
    )
    cosines = (np.sum(n * to_light, 0), np.sum(to_light * v, 0), np.sum(n * v, 0))
    np.testing.assert_allclose(
        shading.blinn_highlight_of_cosines(*cosines, msp=7.0), expected, atol=1e-9
    )


def test_linear_normals_change_ellipsoids_only_off_their_axes():
    correct, mistaken = render(SHOWCASE), render(SHOWCASE, mistake="normals-not-inverse-transpose")
    assert np.abs(mistaken - correct).max() > 0.05
    # Round spheres only: M3 n is the inverse transpose's direction, nothing changes.
    round_only = SHOWCASE.replace("(S 1.1 .45 .6) (R 30 0 0 1) ", "(S .5 .5 .5) ")
    np.testing.assert_array_equal(
        render(round_only, mistake="normals-not-inverse-transpose"), render(round_only)
    )


def test_no_ray_offset_speckles_lit_surfaces_darker():
    correct, acne = render(PLAIN), render(PLAIN, mistake="no-ray-offset")
    assert np.all(acne <= correct + 1e-12)  # self-shadowing only removes light
    changed = np.abs(acne - correct).max(axis=2) > 0.02
    assert 0.05 < changed.mean() < 0.95  # speckle, not a uniform change


def test_flipped_vertical_and_gamma_post_process_the_float_image():
    correct = render(SHOWCASE)
    np.testing.assert_array_equal(render(SHOWCASE, mistake="flipped-vertical"), correct[::-1])
    np.testing.assert_array_equal(
        render(SHOWCASE, mistake="gamma-encoded"), np.maximum(correct, 0) ** (1 / 2.2)
    )
    with pytest.raises(ValueError, match="no per-term images"):
        raytracer.render_terms(raytracer.parse_scene(SHOWCASE), size=SIZE, mistake="gamma-encoded")


def test_samples_at_corners_put_one_sample_at_each_pixel_corner():
    # A flat white disc, spp 1: a pixel is white exactly where its top-left corner's ray
    # meets the sphere (the default camera: eye at 0, viewport z = 1, half-width 0.33).
    text = """(Material m (color 1 1 1) (ma 1)) (Sphere s (material m))
      (Light a (type 0) (color 1 1 1)) (Camera c)
      (G g (I c1 c) (I a1 a) (I s1 s (T .1 0 5))) (Render g)"""
    w = h = 24
    image = raytracer.render(
        raytracer.parse_scene(text), size=(w, h), spp=1, mistake="samples-at-corners"
    )
    x, y = np.meshgrid(np.arange(w), np.arange(h))
    u, v = x / w, 1 - y / h
    d = np.stack([-0.33 + 0.66 * u, -0.33 + 0.66 * v, np.ones_like(u)])
    d /= np.linalg.norm(d, axis=0)
    c = np.array([0.1, 0, 5])[:, None, None]
    miss = np.linalg.norm(c - np.sum(c * d, axis=0) * d, axis=0)
    clear = np.abs(miss - 1) > 1e-6  # leave out rays that graze the silhouette
    np.testing.assert_array_equal(image[..., 0][clear], (miss < 1)[clear].astype(float))


def test_the_command_line_renders_a_mistake(tmp_path):
    from raytracer.cli.main import main

    out = tmp_path / "flip.npy"
    scene = DATA / "showcase.scd"
    assert (
        main(
            [
                str(scene),
                str(out),
                "--size",
                "16x16",
                "--quiet",
                "--workers",
                "1",
                "--mistake",
                "flipped-vertical",
            ]
        )
        == 0
    )
    correct = raytracer.render(raytracer.load_scene(scene), size=(16, 16))
    np.testing.assert_array_equal(np.load(out), correct[::-1].astype(np.float32))
    assert to_8bit(np.load(out)).shape == (16, 16, 3)

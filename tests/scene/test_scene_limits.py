"""The parser's side of issue 18: the numeric range, degenerate cameras, negative lights."""

import os

import pytest

from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene, parse_scene

MAT = "(Material m (color 1 1 1))\n(Sphere s (material m))\n"
TAIL = "\n(G zz_root)\n(Render zz_root)\n"


def error(text: str) -> SceneError:
    with pytest.raises(SceneError) as info:
        parse_scene(text + TAIL, path="t.scd")
    return info.value


@pytest.mark.parametrize(
    ("text", "col", "shown"),
    [
        ("(Sphere b (radius 1e51) (material m))", 19, "1e+51"),
        ("(Sphere b (radius -1e300) (material m))", 19, "-1e+300"),
        ("(Sphere b (radius {1e30*1e30}) (material m))", 19, "1e+60"),
        ("(Light l (color 1 1e200 1))", 19, "1e+200"),
        ("(Material q (msp 1e99))", 18, "1e+99"),
        ("(G g (I i s (T 0 0 1e51)))", 20, "1e+51"),
        ("(G g (I i s (Xform 1 0 0 0 0 1 0 0 0 0 1e308 0 0 0 0 1)))", 40, "1e+308"),
    ],
)
def test_a_number_beyond_the_range_is_an_error_where_it_is_written(text, col, shown):
    err = error(MAT + text)
    assert err.where == Location("t.scd", 3, col)
    assert err.message == (
        f"number {shown} is outside the supported range: magnitudes up to 1e+50 "
        "(docs/robustness.md)"
    )


def test_numbers_at_the_edge_of_the_range_are_read():
    text = MAT + "(Sphere b (radius 1e50) (material m))\n(G g (I i s (T 0 0 -1e50)))" + TAIL
    scene = parse_scene(text)
    assert scene.definitions["b"].radius == 1e50


def test_a_rotation_axis_may_be_any_finite_size():
    scene = parse_scene(MAT + "(G g (I i s (R 1e300 1e-300 1e308 0)))" + TAIL)
    assert scene.definitions["g"].instances[0].transforms[0].values == (1e300, 1e-300, 1e308, 0)
    err = error(MAT + "(G g (I i s (R 30 0 0 0)))")
    assert err.message == "rotation axis is zero"


@pytest.mark.parametrize(
    ("camera", "col", "message"),
    [
        ("(Camera c (l .5) (r .5))", 21, "camera 'c' has a viewport of no width: (l 0.5)"),
        ("(Camera c (b 0) (t 0))", 20, "camera 'c' has a viewport of no height: (b 0) and (t 0)"),
        ("(Camera c (t -0.33))", 14, "camera 'c' has a viewport of no height: (b -0.33)"),
        ("(Camera c (n 0))", 14, "camera 'c' has (n 0): the viewport, at z = -n, would pass"),
    ],
)
def test_a_degenerate_camera_is_an_error_at_its_culprit(camera, col, message):
    err = error(MAT + camera)
    assert err.where == Location("t.scd", 3, col)
    assert err.message.startswith(message), err.message


def test_an_inverted_viewport_is_fine():
    # l > r mirrors the image; it is not degenerate.
    assert parse_scene(MAT + "(Camera c (l 1) (r -1))" + TAIL).definitions["c"].l == 1


def test_a_negative_light_colour_is_a_located_warning():
    with pytest.warns(SceneWarning) as record:
        parse_scene(MAT + "(Light l (type 2) (color 1 -.5 0))" + TAIL, path="t.scd")
    assert [str(w.message) for w in record] == [
        "t.scd:3:26: light 'l' has a negative colour (1 -0.5 0): it takes light away, and"
        " pixels it reaches can go below zero (clipped to black in .png, .jpg and .ppm"
        " images, kept in .npy)"
    ]


def test_a_scene_file_that_is_not_a_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.scd")
    with pytest.raises(SceneError, match="it is a named pipe"):
        load_scene(tmp_path / "pipe.scd")
    with pytest.raises(SceneError, match="it is a folder"):
        load_scene(tmp_path)


def test_a_scene_file_beyond_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.scd"
    with open(big, "wb") as f:
        f.truncate(4 * 2**20 + 1)
    with pytest.raises(SceneError) as info:
        load_scene(big)
    assert info.value.where is None
    assert info.value.message == (
        f"scene file '{big}' is too large: 4 MiB, and the limit is 4 MiB (docs/security.md)"
    )

"""The OBJ reader: v and f lines, index forms, fans, errors at file:line:col, normals."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytracer.core.errors import Location, SceneError
from raytracer.scene.obj import ObjMesh, parse_obj, read_obj

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared"
SCENES = SHARED / "cs148" / "scenes"

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"


def faces(text):
    return parse_obj(text, file="m.obj").faces.tolist()


def assert_error(text, message, line, col):
    with pytest.raises(SceneError) as info:
        parse_obj(text, file="m.obj")
    assert info.value.message.startswith(message), info.value.message
    assert info.value.where == Location("m.obj", line, col), str(info.value)
    return info.value


# --------------------------------------------------------------------------------------
# What is read


def test_vertices_and_a_triangle():
    mesh = parse_obj("v 1 2 3\nv -4.5 5e-1 +6\nv .5 7. -8E2\nf 1 2 3\n")
    assert mesh.vertices.tolist() == [[1, 2, 3], [-4.5, 0.5, 6], [0.5, 7, -800]]
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.intp
    assert mesh.faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize(
    "corner", ["{i}", "{i}/{i}", "{i}//{i}", "{i}/{i}/{i}", "{i}/", "{i}//", "{i}/7/9"]
)
def test_every_corner_form_takes_the_first_number(corner):
    line = "f " + " ".join(corner.format(i=i) for i in (1, 2, 3))
    assert faces(SQUARE + line) == [[0, 1, 2]]


def test_negative_indices_count_back_from_the_last_vertex_read():
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\nv 0 1 0\nf -4 -2 -1\n"
    assert faces(text) == [[0, 1, 2], [0, 2, 3]]
    assert faces(SQUARE + "f 1/1 -3/2 3//3\n") == [[0, 1, 2]]


def test_a_positive_index_may_name_a_later_vertex():
    assert faces("v 0 0 0\nf 1 2 3\nv 1 0 0\nv 0 1 0\n") == [[0, 1, 2]]


def test_polygons_become_fans():
    assert faces(SQUARE + "f 1 2 3 4\n") == [[0, 1, 2], [0, 2, 3]]
    five = SQUARE + "v 2 2 2\nf 5 4 3 2 1\n"
    assert faces(five) == [[4, 3, 2], [4, 2, 1], [4, 1, 0]]
    # Mixed with triangles, in file order.
    assert faces(SQUARE + "f 1 2 3\nf 1 2 3 4\nf 4 3 2\n") == [
        [0, 1, 2],
        [0, 1, 2],
        [0, 2, 3],
        [3, 2, 1],
    ]


def test_w_and_anything_after_xyz_is_ignored():
    mesh = parse_obj("v 1 2 3 0.5\nv 4 5 6 1 0 0\nv 7 8 9 colour\nf 1 2 3\n")
    assert mesh.vertices.tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9]]


def test_other_lines_are_ignored():
    text = (
        "# Meshlab\n\n   \nmtllib a.mtl\no thing\ng group\ns 1\nusemtl red\n"
        "vn 0 0 1\nvt 0.5 0.5\nvp 1 2\nl 1 2\np 1\n"
        "v 0 0 0\n\tv\t1 0 0  \n   v 0 1 0\ncstype bezier\nf 1 2 3\n"
    )
    mesh = parse_obj(text)
    assert mesh.vertices.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert mesh.faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_line_ends(end):
    text = end.join(["# c", "v 0 0 0", "v 1 0 0", "v 0 1 0", "f 1 2 x"])
    assert_error(text, "bad vertex index 'x'", 5, 7)
    assert faces(text.replace("x", "3")) == [[0, 1, 2]]  # no final line end needed


def test_bytes_that_are_not_utf8_are_read_as_latin1(tmp_path):
    path = tmp_path / "m.obj"
    path.write_bytes(b"# caf\xe9 \xff\xfe\r\n" + SQUARE.encode() + b"f 1 2 3\r\n")
    assert read_obj(path).faces.tolist() == [[0, 1, 2]]
    # In a number they are an error, at their column (one byte, one column).
    path.write_bytes(b"v 0 0 0\nv 1 \xe9 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError) as info:
        read_obj(path)
    assert info.value.where == Location(str(path), 2, 5)
    assert "bad number" in info.value.message


# --------------------------------------------------------------------------------------
# Errors, each at its file:line:col


@pytest.mark.parametrize(
    ("text", "message", "line", "col"),
    [
        ("v 1 2\nf 1 1 1", "a vertex needs three coordinates (v x y z), got 2", 1, 1),
        ("  v\n", "a vertex needs three coordinates (v x y z), got 0", 1, 3),
        ("v 1 x 3\nf 1 1 1", "bad number 'x'", 1, 5),
        ("v 1 2 3\nv 1 2  3..5\nf 1 2 1", "bad number '3..5'", 2, 8),
        ("v 1 2 1e\nf 1 1 1", "bad number '1e'", 1, 7),
        ("v nan 0 0\nf 1 1 1", "bad number 'nan'", 1, 3),
        ("v inf 0 0\nf 1 1 1", "bad number 'inf'", 1, 3),
        ("v 1_0 0 0\nf 1 1 1", "bad number '1_0'", 1, 3),
        ("v 0x10 0 0\nf 1 1 1", "bad number '0x10'", 1, 3),
        ("v \uff11 0 0\nf 1 1 1", "bad number", 1, 3),  # a full-width digit
        ("v 1 2 1e999\nf 1 1 1", "coordinate 1e999 is too large", 1, 7),
        (SQUARE + "f 1 2\n", "a face needs at least three vertices, got 2", 5, 1),
        (SQUARE + "f\n", "a face needs at least three vertices, got 0", 5, 1),
        (SQUARE + "f 1 0 2\n", "vertex index 0: OBJ indices start at 1", 5, 5),
        (SQUARE + "f 1 2 5\n", "vertex index 5 is out of range: the file has 4 vertices", 5, 7),
        (SQUARE + "f 1 2  9/1/1\n", "vertex index 9 is out of range", 5, 8),
        (SQUARE + "f -5 1 2\n", "relative vertex index -5 reaches before the first vertex", 5, 3),
        ("v 0 0 0\nf -1 -2 1\nv 1 1 1\n", "relative vertex index -2 reaches", 2, 6),
        (SQUARE + "f 1 a 3\n", "bad vertex index 'a': expected an integer", 5, 5),
        (SQUARE + "f 1 2 /3/4\n", "bad vertex index '/3/4'", 5, 7),
        (SQUARE + "f 1 2 1.0\n", "bad vertex index '1.0'", 5, 7),
        (SQUARE + "f 1 2 3 99999999999999999999999\n", "bad vertex index '9", 5, 9),
        ("", "the mesh has no faces", 1, 1),
        (SQUARE + "# f 1 2 3\n", "the mesh has no faces", 1, 1),
    ],
)
def test_errors_are_located(text, message, line, col):
    assert_error(text, message, line, col)


def test_the_first_error_in_the_file_is_reported():
    # A bad number on line 1 (found by the conversion pass) before a short face on line 5.
    assert_error("v 1 x 3\n" + SQUARE[8:] + "v 0 0 0\nf 1 2\n", "bad number 'x'", 1, 5)
    # A short face on line 2 before a bad number on line 3.
    assert_error("v 0 0 0\nf 1 2\nv 1 x 3\n", "a face needs at least three", 2, 1)
    # A bad index before a bad number.
    assert_error(SQUARE + "f 1 2 0\nv 1 y 2\n", "vertex index 0", 5, 7)


def test_a_missing_file_is_reported_where_it_is_included(tmp_path):
    where = Location("scene.scd", 12, 1)
    missing = tmp_path / "nothere.obj"
    with pytest.raises(SceneError) as info:
        read_obj(missing, where=where)
    assert info.value.where == where
    assert str(missing) in info.value.message and "cannot read" in info.value.message
    with pytest.raises(SceneError) as info:
        read_obj(tmp_path, where=where)  # a directory
    assert info.value.where == where
    with pytest.raises(SceneError) as info:
        read_obj(missing)
    assert info.value.where is None and str(info.value).startswith("cannot read mesh file")


def test_errors_name_the_file_they_are_in(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text(SQUARE + "f 1 2 7\n")
    with pytest.raises(SceneError, match=r"bad\.obj:5:7: vertex index 7") as info:
        read_obj(path, where=Location("scene.scd", 1, 1))
    assert info.value.where.file == str(path)


# --------------------------------------------------------------------------------------
# Round trip


@st.composite
def meshes(draw):
    n = draw(st.integers(3, 12))
    coords = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
    vertices = [[draw(coords) for _ in range(3)] for _ in range(n)]
    polygons = draw(st.lists(st.lists(st.integers(0, n - 1), min_size=3, max_size=6), min_size=1))
    return np.array(vertices), polygons


@settings(max_examples=100, deadline=None)
@given(meshes(), st.data())
def test_written_meshes_read_back(mesh, data):
    vertices, polygons = mesh
    # All vertices first, so negative indices can reach every one of them.
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    n = len(vertices)
    for poly in polygons:
        if data.draw(st.booleans()):
            lines.append(data.draw(st.sampled_from(["# c", "vn 0 0 1", "g x", "s off", ""])))
        corners = []
        for i in poly:
            index = str(i + 1) if data.draw(st.booleans()) else str(i - n)
            corners.append(index + data.draw(st.sampled_from(["", "/1", "//2", "/3/4"])))
        lines.append("f " + " ".join(corners))
    got = parse_obj("\n".join(lines))
    assert np.array_equal(got.vertices, vertices)
    expected = [[p[0], p[k], p[k + 1]] for p in polygons for k in range(1, len(p) - 1)]
    assert got.faces.tolist() == expected


# --------------------------------------------------------------------------------------
# Vertex normals


def test_vertex_normals_of_a_cube_point_along_the_diagonals():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    text = "".join(f"v {a} {b} {c}\n" for a, b, c in v)
    text += "".join("f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads)
    mesh = parse_obj(text)
    n = mesh.vertex_normals()
    # Each quad is split in two, so a corner gets its faces' normals weighted by the area of
    # the one or two triangles it is in. Where that is the same for all three faces (3 or 6
    # triangles around the corner), the normal is the diagonal, outward.
    outward = (v - 0.5) / np.linalg.norm(v - 0.5, axis=1, keepdims=True)
    corner_faces = [sum(i in f for f in mesh.faces) for i in range(8)]
    even = [i for i in range(8) if corner_faces[i] in (3, 6)]
    np.testing.assert_allclose(n[even], outward[even], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-15)
    assert np.all(np.sum(n * outward, axis=1) > 0.5)


def test_vertex_normals_weight_by_area_and_skip_zero_area_faces():
    mesh = ObjMesh(
        vertices=np.array(
            [[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 1], [5, 5, 5], [1, 0, 0]], float
        ),
        faces=np.array([[0, 1, 2], [0, 3, 1], [0, 1, 5]]),  # last face: zero area
    )
    n = mesh.vertex_normals()
    # At vertex 0: area 2 along +z, area 1 along +y.
    expected = np.array([0.0, 1.0, 2.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(n[0], expected, rtol=1e-15)
    np.testing.assert_allclose(n[2], [0, 0, 1], atol=0)
    # Vertex 4 is in no face, vertex 5 only in the zero-area one: the zero vector.
    assert n[4].tolist() == [0.0, 0.0, 0.0] and n[5].tolist() == [0.0, 0.0, 0.0]
    assert np.isfinite(n).all()


def test_opposite_faces_cancel_to_zero_without_nan():
    mesh = ObjMesh(np.eye(3), np.array([[0, 1, 2], [0, 2, 1]]))
    assert mesh.vertex_normals().tolist() == [[0.0, 0.0, 0.0]] * 3


# --------------------------------------------------------------------------------------
# The course's files


def course_obj(name):
    path = SCENES / name
    if not path.is_file():
        pytest.skip(f"the course file {path} is not available")
    return path


@pytest.mark.shared
@pytest.mark.parametrize(
    ("name", "vertices", "triangles"), [("junc.obj", 288, 572), ("teapot.obj", 3644, 6320)]
)
def test_course_meshes_load(name, vertices, triangles):
    mesh = read_obj(course_obj(name))
    assert mesh.vertices.shape == (vertices, 3) and mesh.faces.shape == (triangles, 3)
    assert mesh.faces.min() == 0 and mesh.faces.max() == vertices - 1
    normals = mesh.vertex_normals()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-14)


# --------------------------------------------------------------------------------------
# Texture coordinates, groups and materials (docs/textures.md)

TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
VT = "vt 0 0\nvt 1 0\nvt 0 1\n"


def textured(text):
    return parse_obj(text, file="m.obj", texcoords=True)


def test_vt_lines_and_the_second_number_of_each_corner_form():
    mesh = textured(TRIANGLE + "vt .25 .5\nvt 1 0 0.5\nvt .75\nf 1/1/1 2/2 3/3//\n")
    assert mesh.texcoords.tolist() == [[0.25, 0.5], [1.0, 0.0], [0.75, 0.0]]  # w ignored
    assert mesh.face_texcoords.tolist() == [[0, 1, 2]]
    assert mesh.texcoords.dtype == np.float64 and mesh.face_texcoords.dtype == np.intp
    # Corners without a vt index: -1, per corner.
    mesh = textured(TRIANGLE + VT + "f 1 2//1 3/3\n")
    assert mesh.face_texcoords.tolist() == [[-1, -1, 2]]
    assert textured(TRIANGLE + "f 1 2 3\n").face_texcoords.tolist() == [[-1, -1, -1]]


def test_vt_indices_may_be_relative_and_follow_the_fans():
    text = TRIANGLE + "v 1 1 0\n" + VT + "vt 1 1\nf 1/-4 2/-3 4/-1 3/-2\n"
    mesh = textured(text)
    assert mesh.faces.tolist() == [[0, 1, 3], [0, 3, 2]]
    assert mesh.face_texcoords.tolist() == [[0, 1, 3], [0, 3, 2]]
    corners = mesh.corner_texcoords()
    assert corners.shape == (2, 3, 2) and corners[1].tolist() == [[0, 0], [1, 1], [0, 1]]


def test_without_texcoords_vt_lines_are_not_read():
    # The Include of an untextured material: as before, a broken vt line is no error.
    mesh = parse_obj(TRIANGLE + "vt x y\nf 1/9 2/9 3/9\n")
    assert mesh.texcoords is None and mesh.face_texcoords is None
    assert mesh.corner_texcoords() is None
    assert mesh.faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize(
    ("text", "message", "line", "col"),
    [
        (TRIANGLE + "vt\nf 1 2 3\n", "a texture coordinate needs at least u", 4, 1),
        (TRIANGLE + "vt 0 x\nf 1 2 3\n", "bad number 'x'", 4, 6),
        (TRIANGLE + VT + "f 1/0 2/1 3/1\n", "texture coordinate index 0: OBJ indices start", 7, 3),
        (
            TRIANGLE + VT + "f 1/1 2/4 3/1\n",
            "texture coordinate index 4 is out of range: the file has 3 texture coordinates",
            7,
            7,
        ),
        (
            TRIANGLE + "vt 0 0\nf 1/-2 2/1 3/1\n",
            "relative texture coordinate index -2 reaches before the first texture coordinate",
            5,
            3,
        ),
        (TRIANGLE + VT + "f 1/a 2/1 3/1\n", "bad texture coordinate index '1/a'", 7, 3),
    ],
)
def test_texcoord_errors_are_located(text, message, line, col):
    with pytest.raises(SceneError) as info:
        textured(text)
    assert info.value.message.startswith(message), info.value.message
    assert info.value.where == Location("m.obj", line, col)


def test_groups_and_materials_of_each_face():
    text = (
        TRIANGLE
        + "f 1 2 3\no The City\ng walls\nusemtl brick\nf 1 2 3\nusemtl glass\nf 3 2 1\n"
        + "g roof\nf 1 2 3 1\ng walls\nusemtl brick\nf 2 3 1\ng\nf 1 2 3\n"
    )
    mesh = parse_obj(text, file="m.obj")
    assert mesh.groups == ("The City", "walls", "roof", "default")
    assert mesh.materials == ("brick", "glass")
    assert mesh.material_lines == (7, 9)
    # The quad of 'roof' is two triangles, both in the group.
    assert mesh.face_group.tolist() == [-1, 1, 1, 2, 2, 1, 3]
    assert mesh.face_material.tolist() == [-1, 0, 1, 1, 1, 0, 0]
    walls = mesh.select(mesh.face_group == 1)
    assert walls.faces.tolist() == [[0, 1, 2], [2, 1, 0], [1, 2, 0]]
    assert walls.face_material.tolist() == [0, 1, 0] and walls.vertices is mesh.vertices


def test_read_obj_reads_texcoords_when_asked(tmp_path):
    path = tmp_path / "t.obj"
    path.write_text(TRIANGLE + VT + "f 1/1 2/2 3/3\n")
    assert read_obj(path).texcoords is None
    assert read_obj(path, texcoords=True).face_texcoords.tolist() == [[0, 1, 2]]


@pytest.mark.shared
def test_the_city_has_its_groups_materials_and_texcoords():
    path = SHARED / "cs148" / "students" / "mzinger+RayTracer" / "tests" / "city" / "city.obj"
    if not path.is_file():
        pytest.skip(f"the student file {path} is not available")
    mesh = read_obj(path, texcoords=True)
    assert mesh.groups == ("The City", "mesh01", "sidewalks", "bldgs2", "def")
    assert mesh.materials == ("default", "default_sidewalks", "default_bldgs2", "Default")
    assert mesh.texcoords.shape == (13989, 2) and (mesh.face_texcoords >= 0).all()
    assert len(mesh.faces) == 11826 and (mesh.face_group >= 1).all()

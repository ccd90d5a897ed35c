"""MTL libraries and the Mtllib / MatMesh commands: reading, the mapping, errors, renders."""

from __future__ import annotations

import warnings
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import raytracer
from raytracer.core.errors import Location, SceneError, SceneWarning
from raytracer.scene import load_scene
from raytracer.scene.mtl import DEFAULT_MATERIAL, MtlMaterial, parse_mtl, to_material
from raytracer.world.model import flatten
from tests.reference_tracer import render_reference

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared"
MZINGER = SHARED / "cs148" / "students" / "mzinger+RayTracer"


def mtl(text):
    return parse_mtl(text, file="m.mtl")


# --------------------------------------------------------------------------------------
# Reading


def test_what_a_library_holds():
    text = (
        "# a comment\nnewmtl brick\nKd 0.8 0.3 0.2\nKs .5 .5 .5 # shiny\nNs 40\nd 0.75\n"
        "Ni 1.5\nmap_Kd textures/brick wall.png\n\nnewmtl glass\r\nTr 0.9\nKd 0.5\n"
    )
    materials, notes = mtl(text)
    assert notes == []
    brick, glass = materials
    assert brick == MtlMaterial(
        "brick",
        Location("m.mtl", 2, 1),
        kd=(0.8, 0.3, 0.2),
        ks=(0.5, 0.5, 0.5),
        ns=40.0,
        d=0.75,
        ni=1.5,
        map_kd="textures/brick wall.png",  # file names may hold spaces
        map_where=Location("m.mtl", 8, 8),
    )
    assert glass.tr == 0.9 and glass.kd == (0.5, 0.5, 0.5)  # one value: grey


def test_map_options_are_read_past_with_a_warning():
    materials, notes = mtl("newmtl a\nmap_Kd -s 2 2 -clamp on -o 0.5 pic.jpg\n")
    assert materials[0].map_kd == "pic.jpg"
    assert materials[0].map_where == Location("m.mtl", 2, 32)
    ((message, where),) = notes
    assert "-s 2 2 -clamp on -o 0.5" in message and where == Location("m.mtl", 2, 1)


def test_what_is_not_rendered_is_warned_about_once_per_key():
    text = (
        "Kd 1 1 1\nnewmtl a\nKa 0 0 0\nillum 2\nmap_Bump b.jpg\nbump c.jpg\nfoo 1\n"
        "newmtl b\nmap_Bump d.jpg\nfoo 2\n"
    )
    _, notes = mtl(text)
    messages = [m for m, _ in notes]
    assert len(messages) == 4, messages
    assert "before the first newmtl" in messages[0]
    assert messages[1].startswith("map_Bump") and "not rendered" in messages[1]
    assert messages[2].startswith("bump") and messages[3] == "unknown MTL key 'foo'; read past"
    assert [w.line for _, w in notes] == [1, 5, 6, 7]


@pytest.mark.parametrize(
    ("text", "message", "line", "col"),
    [
        ("newmtl a\nKd 1 x 1\n", "bad number 'x' in Kd", 2, 6),
        ("newmtl a\nNs\n", "Ns needs a number", 2, 1),
        ("newmtl a\nKd 1 1\n", "Kd needs one or three values, got 2", 2, 1),
        ("newmtl a\nKd spectral file.rfl\n", "bad number 'spectral' in Kd", 2, 4),
        ("newmtl a\nd 1e999\n", "d value 1e999 is too large", 2, 3),
        ("newmtl\n", "newmtl needs a material name", 1, 1),
        ("newmtl a\nmap_Kd -clamp\n", "map_Kd needs a file name", 2, 1),
    ],
)
def test_errors_are_located(text, message, line, col):
    with pytest.raises(SceneError) as info:
        mtl(text)
    assert info.value.message.startswith(message), info.value.message
    assert info.value.where == Location("m.mtl", line, col)


# --------------------------------------------------------------------------------------
# The mapping to the Phong coefficients (docs/textures.md)


def test_the_mapping_to_the_coefficients():
    where = Location("m.mtl", 1, 1)
    m = to_material(
        MtlMaterial("a", where, kd=(1, 0.5, 0), ks=(0.2, 0.3, 0.4), ns=30, d=0.75, ni=1.5),
        "a (m.mtl)",
    )
    assert m.name == "a (m.mtl)" and m.color == (1.0, 0.5, 0.0)
    assert (m.ma, m.ml, m.msm, m.msp, m.mt, m.mtn) == (1.0, 1.0, 0.0, 30.0, 0.25, 1.5)
    assert m.ms == pytest.approx(0.3) and m.mr == m.ms
    assert m.texture is None and m.where == where
    # Defaults: a light grey, no highlight, opaque; Tr where there is no d; d wins over Tr.
    d = to_material(MtlMaterial("b", where), "b")
    assert d.color == (0.8, 0.8, 0.8) and (d.ms, d.msp, d.mt, d.mtn) == (0, 0, 0, 0)
    assert to_material(MtlMaterial("c", where, tr=0.4), "c").mt == 0.4
    assert to_material(MtlMaterial("c", where, tr=0.4, d=1.0), "c").mt == 0.0


# --------------------------------------------------------------------------------------
# Mtllib and MatMesh in scenes

# Two groups: a quad "floor" (half red, half textured) and a triangle "roof" (glass, and
# one face whose material no library has).
HOUSE_OBJ = """\
mtllib ignored.mtl
v -1 0 -1
v 1 0 -1
v 1 0 1
v -1 0 1
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
g floor
usemtl red
f 1/1 2/2 3/3
usemtl tiles
f 1/1 3/3 4/4
o roof
usemtl glass
f 1 2 5
usemtl nowhere
f 3 4 5
"""
HOUSE_MTL = """\
newmtl red
Kd 0.9 0.1 0.1
Ks 0.2 0.2 0.2
Ns 20
newmtl tiles
Kd 1 1 1
map_Kd maps/tiles.png
newmtl glass
Kd 0.2 0.3 0.9
d 0.4
Ni 1.3
"""
LIGHTS = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .2 .2 .2))
(Light sun (type 1) (color .8 .8 .8))
(Light lamp (type 2) (color 1 1 1) (falloff 1))
"""


def checker(path: Path, size: int = 4) -> None:
    """A size x size checker of two colours, with a red top-left texel, as a PNG."""
    image = np.zeros((size, size, 3), np.uint8)
    image[(np.add.outer(np.arange(size), np.arange(size)) % 2) == 0] = (40, 200, 90)
    image[(np.add.outer(np.arange(size), np.arange(size)) % 2) == 1] = (230, 230, 30)
    image[0, 0] = (255, 0, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)


def house(tmp_path: Path, groups: str, library: bool = True) -> Path:
    (tmp_path / "house.obj").write_text(HOUSE_OBJ)
    (tmp_path / "house.mtl").write_text(HOUSE_MTL)
    checker(tmp_path / "maps" / "tiles.png")
    head = '(Mtllib "house.mtl")\n' if library else ""
    path = tmp_path / "house.scd"
    path.write_text(f'{head}(MatMesh "house.obj")\n{LIGHTS}{groups}\n(Render g)\n')
    return path


GROUPS = """(G g (I c cam (T 0 .6 2.5)) (I a amb) (I s sun (R -50 1 0 0) (R 20 0 1 0))
  (I l lamp (T 1 2 1)) (I f floor (R 10 0 1 0)) (I r roof (S 1 .8 1) (T 0 .01 0)))"""


def load(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    return scene, [str(w.message) for w in caught]


def test_groups_become_meshes_with_per_face_materials(tmp_path):
    scene, messages = load(house(tmp_path, GROUPS))
    d = scene.definitions
    floor, roof = d["floor"], d["roof"]
    assert floor.group == "floor" and roof.group == "roof"
    assert (
        floor.palette
        == roof.palette
        == (
            "red (house.mtl)",
            "tiles (house.mtl)",
            "glass (house.mtl)",
            DEFAULT_MATERIAL,
        )
    )
    assert floor.source.face_material.tolist() == [0, 1]
    assert roof.source.face_material.tolist() == [2, 3]
    assert floor.material == "red (house.mtl)" and roof.material == "glass (house.mtl)"
    assert d["tiles (house.mtl)"].texture == tmp_path / "maps" / "tiles.png"
    assert d["tiles (house.mtl)"].texture_where == Location(str(tmp_path / "house.mtl"), 7, 8)
    assert d["glass (house.mtl)"].mt == pytest.approx(0.6)
    # The usemtl no library defines: warned about at its line, faces take the default.
    (unknown,) = [m for m in messages if "nowhere" in m]
    assert unknown.startswith(f"{tmp_path / 'house.obj'}:19:1: usemtl 'nowhere'")
    world = flatten(scene)
    names = world.materials.names
    ids = world.of_kind("triangle").material
    assert [names[i] for i in ids] == [
        "red (house.mtl)",
        "tiles (house.mtl)",
        "glass (house.mtl)",
        DEFAULT_MATERIAL,
    ]
    assert world.textures is not None and world.textures.of_material.max() == 0


def test_matmesh_renders_as_the_reference_does(tmp_path):
    scene, _ = load(house(tmp_path, GROUPS))
    kwargs = {"size": (24, 24), "spp": 1}
    for depth, tolerance in ((0, 1e-9), (2, 1e-6)):
        image = raytracer.render(scene, depth=depth, **kwargs)
        reference = render_reference(scene, depth=depth, **kwargs)
        assert reference.max() > 0.1
        diff = np.abs(image - reference).max(axis=2)
        # Edges shared by two faces of different materials may go either way.
        assert np.mean(diff <= tolerance) >= 0.97, np.sort(diff.ravel())[-10:]


def test_without_a_library_every_face_takes_the_default_material(tmp_path):
    scene, messages = load(house(tmp_path, GROUPS, library=False))
    assert sum("no Mtllib before this MatMesh" in m for m in messages) == 4
    world = flatten(scene)
    assert {world.materials.names[i] for i in world.of_kind("triangle").material} == {
        DEFAULT_MATERIAL
    }
    assert world.textures is None


def test_an_include_of_the_same_obj_keeps_its_own_material(tmp_path):
    house(tmp_path, GROUPS)
    path = tmp_path / "inc.scd"
    path.write_text(
        '(Mtllib "house.mtl")\n(Material m (color 0 1 0) (ma 1))\n'
        f'(Include h "house.obj" (material m))\n{LIGHTS}'
        "(G g (I c cam (T 0 .6 2.5)) (I a amb) (I x h))\n(Render g)\n"
    )
    world = flatten(load(path)[0])
    ids = world.of_kind("triangle").material
    assert {world.materials.names[i] for i in ids} == {"m"}
    assert world.textures is not None  # the library's map is loaded, but no hit uses it
    image = raytracer.render(world, size=(8, 8), spp=1, depth=0)
    # Pure green where the house is: the include's material, ambient only.
    seen = image[image.max(axis=2) > 0]
    assert seen.size and np.allclose(seen, [0, 0.2, 0])


def test_group_names_that_a_scene_cannot_write_are_changed(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\ng The City\nf 3 2 1\n")
    path = tmp_path / "s.scd"
    path.write_text(
        f'(MatMesh "m.obj")\n{LIGHTS}(G g (I c cam) (I d default) (I t The_City))\n(Render g)\n'
    )
    scene, messages = load(path)
    assert {"default", "The_City"} <= set(scene.definitions)
    assert any("OBJ group 'The City' of 'm.obj' is instanced as 'The_City'" in m for m in messages)


def test_a_group_named_like_a_definition_is_an_error(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\ng cam\nf 1 2 3\n")
    path = tmp_path / "s.scd"
    path.write_text(f'{LIGHTS}(MatMesh "m.obj")\n(G g (I c cam))\n(Render g)\n')
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "defines the name 'cam', which is defined already" in info.value.message
    assert info.value.where == Location(str(path), 6, 10)


def test_missing_files_are_errors_where_they_are_named(tmp_path):
    path = tmp_path / "s.scd"
    path.write_text('\n  (Mtllib "none.mtl")\n(G g)\n(Render g)\n')
    with pytest.raises(SceneError, match=r"material library 'none\.mtl' not found") as info:
        load_scene(path)
    assert info.value.where == Location(str(path), 2, 11)
    path.write_text('(MatMesh "none.obj")\n(G g)\n(Render g)\n')
    with pytest.raises(SceneError, match=r"mesh file 'none\.obj' not found") as info:
        load_scene(path)
    assert info.value.where == Location(str(path), 1, 10)
    path.write_text("(MatMesh)\n(G g)\n(Render g)\n")
    with pytest.raises(SceneError, match="expected a file name in double quotes after MatMesh"):
        load_scene(path)
    # A map_Kd file that is not there: at its place in the library.
    (tmp_path / "a.mtl").write_text("newmtl a\nmap_Kd  gone.png\n")
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl a\nf 1/1 2/1 3/1\n")
    path.write_text(f'(Mtllib "a.mtl")\n(MatMesh "m.obj")\n{LIGHTS}(G g (I c cam))\n(Render g)\n')
    with pytest.raises(SceneError, match=r"texture 'gone\.png' not found") as info:
        load_scene(path)
    assert info.value.where == Location(str(tmp_path / "a.mtl"), 2, 9)


def test_a_library_read_twice_and_a_redefined_material_are_warned_about(tmp_path):
    (tmp_path / "a.mtl").write_text("newmtl x\nKd 1 0 0\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.mtl").write_text("newmtl x\nKd 0 0 1\n")
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n")
    path = tmp_path / "s.scd"
    path.write_text(
        '(Mtllib "a.mtl") (Mtllib "a.mtl") (Mtllib "sub/a.mtl")\n(MatMesh "m.obj")\n'
        f"{LIGHTS}(G g (I c cam))\n(Render g)\n"
    )
    scene, messages = load(path)
    assert any("is read already; this Mtllib is skipped" in m for m in messages)
    assert any("replaces the one of the same name" in m for m in messages)
    # The later library wins.
    (key,) = scene.definitions["default"].palette
    assert scene.definitions[key].color == (0.0, 0.0, 1.0)


# --------------------------------------------------------------------------------------
# The student's city (../shared)


@pytest.mark.shared
def test_the_city_loads_and_renders():
    scene_file = MZINGER / "tests" / "city.scd"
    if not scene_file.is_file():
        pytest.skip(f"the student file {scene_file} is not available")
    # Its paths are relative to the repository's root, not to the scene file.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        scene = load_scene(scene_file, include_path=[MZINGER])
        world = flatten(scene)
    triangles = world.of_kind("triangle")
    assert triangles.count == 11826
    textured = world.textures.of_material[triangles.material] >= 0
    assert 0.5 < textured.mean() < 1  # the 'def' group has no map
    assert np.isfinite(triangles.uv[textured]).all()
    image = raytracer.render(world, size=(16, 16), spp=1, depth=0)
    assert np.isfinite(image).all() and image.max() > 0.2


def test_map_files_are_found_beside_the_library_then_as_the_scene_finds_files(tmp_path):
    (tmp_path / "lib").mkdir()
    checker(tmp_path / "lib" / "near.png")
    checker(tmp_path / "maps" / "far.png")
    (tmp_path / "lib" / "a.mtl").write_text(
        "newmtl near\nmap_Kd near.png\nnewmtl far\nmap_Kd maps/far.png\n"
    )
    path = tmp_path / "s.scd"
    path.write_text('(Mtllib "lib/a.mtl")\n(G g)\n(Render g)\n')
    d = load_scene(path).definitions
    assert d["near (a.mtl)"].texture == tmp_path / "lib" / "near.png"
    assert d["far (a.mtl)"].texture == tmp_path / "maps" / "far.png"

"""The world's placement table: which instance put each primitive and light there."""

from __future__ import annotations

from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import flatten
from tests.helpers import REPO

DATA = REPO / "tests" / "data" / "explain"


def test_primitives_and_lights_name_their_instances():
    world = flatten(
        parse_scene(
            "(Material m (color 1 1 1) (ml 1)) (Sphere s (material m))\n"
            "(Light p (type 2) (color 1 1 1)) (Light d (type 1) (color 1 1 1)) (Camera c)\n"
            "(G pair (I left s (T -1 0 0)) (I right s (T 1 0 0)))\n"
            "(G g (I c1 c) (I p1 p) (I p2 p (T 0 3 0)) (I d1 d) (I a pair) (I b pair (T 0 0 5)))\n"
            "(Render g)"
        )
    )
    placement = world.placement
    names = [placement.primitive("sphere", i)[0].name for i in range(4)]
    # The instance that placed the sphere itself, group by group in file order.
    assert names == ["left", "right", "left", "right"]
    assert str(placement.primitive("sphere", 1)[0].where) == "<string>:3:31"
    assert placement.primitive("sphere", 4) is None
    assert [placement.light("point", i).name for i in range(2)] == ["p1", "p2"]
    assert placement.light("directional", 0).name == "d1"
    assert placement.light("area", 0) is None


def test_a_mesh_triangle_knows_its_number_in_its_instance():
    world = flatten(load_scene(DATA / "room.scd"))
    triangles = world.of_kind("triangle")
    assert triangles.count == 8
    inst, part = world.placement.primitive("triangle", 5)
    assert (inst.name, inst.target, part) == ("wedge1", "wedge", 5)
    lines = (DATA / "room.scd").read_text().splitlines()
    assert lines[inst.where.line - 1][inst.where.col - 1 :].startswith("(I wedge1 wedge")


def test_the_placement_survives_a_change_of_precision():
    world = flatten(load_scene(DATA / "room.scd")).astype("float32")
    assert world.placement.primitive("torus", 0)[0].name == "ring1"

"""Meshes end to end: Include, flatten, the BVH, the integrator and the image.

Not about one module: the mesh kind (:mod:`raytracer.shapes.mesh_set`) through the whole
renderer. Rays are component-major, as :func:`raytracer.cast_rays` takes them.

The course's dunkit.scd and teapot.scd (skipped without ``../shared``), and a closed mesh
written here, which must show no leaks: every camera ray whose line passes inside the
mesh's inscribed sphere hits it, every one outside its circumscribed sphere misses.
"""

from pathlib import Path

import numpy as np
import pytest

from raytracer import cast_rays, flatten, load_scene, render, render_full
from raytracer.world.model import World
from tests.helpers import SHARED, sphere_mesh

SCENES = SHARED / "cs148" / "scenes"


def course(name):
    path = SCENES / name
    if not path.is_file():
        pytest.skip(f"the course file {path} is not available")
    return path


def triangles(world: World):
    """The world's :class:`~raytracer.shapes.mesh_set.TriangleSet`."""
    (found,) = [s for s in world.shapes if s.kind == "triangle"]
    return found


def first_triangle_id(world: World) -> int:
    """The global id of the world's first triangle (after every sphere)."""
    return dict(zip((s.kind for s in world.shapes), world.first_ids(), strict=True))["triangle"]


def pixel_rays(world: World, size):
    """The ray through the centre of every pixel, as ``render`` at 1 spp traces it.

    Returns ``(eye (3,), directions (3, W*H))``.
    """
    width, height = size
    rig = world.camera
    x, y = np.meshgrid(np.arange(width), np.arange(height))
    u = ((x + 0.5) / width).ravel()[:, None]
    v = (1 - (y + 0.5) / height).ravel()[:, None]
    point = (1 - u) * ((1 - v) * rig.lower_left + v * rig.upper_left) + u * (
        (1 - v) * rig.lower_right + v * rig.upper_right
    )
    return rig.eye, (point - rig.eye).T


# --------------------------------------------------------------------------------------
# The course's scenes


@pytest.mark.shared
@pytest.mark.parametrize("name", ["dunkit.scd", "teapot.scd"])
def test_course_mesh_scenes_render_and_show_the_mesh(name):
    world = flatten(load_scene(course(name)))
    assert world.primitive_counts()["triangle"] > 0
    size = (48, 48)
    image = render(world, size=size, spp=1, depth=3)
    assert image.shape == (48, 48, 3) and np.isfinite(image).all()
    eye, d = pixel_rays(world, size)
    hits = cast_rays(world, eye, d)
    on_mesh = (hits.prim >= first_triangle_id(world)).reshape(48, 48)
    # The mesh covers a good part of the frame, and every pixel it covers is lit (its
    # material has ambient and the scene an ambient light): not the black background.
    assert on_mesh.sum() > 100
    assert np.all(image[on_mesh].sum(axis=1) > 0)
    assert np.all(image[hits.prim.reshape(48, 48) < 0] == 0)
    if name == "teapot.scd":
        # A pixel known to be on the pot: the middle of its body, below the image centre,
        # about 12 in front of the eye; the corner is background.
        body = 30 * 48 + 24
        assert hits.prim[body] >= 0 and 8 < hits.t[body] < 13
        assert image[30, 24].sum() > 0 and hits.prim[0] == -1


@pytest.mark.shared
def test_teapot_bvh_matches_brute_force():
    # The BVH only decides which (triangle, ray) pairs are tested; the pair kernel gives the
    # very distances of the dense one, so the image is the same bit for bit.
    world = flatten(load_scene(course("teapot.scd")))
    options = {"size": (16, 16), "spp": 1, "depth": 1}
    tree = render_full(world, accelerate=True, **options).image
    brute = render_full(world, accelerate=False, **options).image
    assert np.array_equal(tree, brute)


# --------------------------------------------------------------------------------------
# A closed mesh of our own


def write_obj(path, v, faces):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")


def inradius(v, faces):
    p = v[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.abs(np.sum(n * p[:, 0], axis=1)).min()


SCENE = """
(Material m (color 1 1 1) (ma 1) (ml 0.5) (ms 0.5) (msp 20) (mr 0))
(Material red (color 1 0 0) (ma 1) (ml 0) (ms 0) (mr 0))
(Include ball "ball.obj" (material m))
(Light amb (type 0) (color 0.3 0.3 0.3))
(Light sun (type 1) (color 0.8 0.8 0.8))
(Camera cam (l -1) (r 1) (b -1) (t 1) (n 3))
{defs}
(G g (I c cam) (I a amb) (I s sun (R 30 1 1 0))
     (I one ball (S 2.5 2.5 2.5) (R 37 1 2 3) (T 0.3 -0.2 -12))
     {extra})
(Render g)
"""
CENTRE, RADIUS = np.array([0.3, -0.2, -12.0]), 2.5


@pytest.fixture
def ball(tmp_path):
    v, faces = sphere_mesh()
    write_obj(tmp_path / "ball.obj", v, faces)

    def scene(extra="", defs=""):
        path = tmp_path / "ball.scd"
        path.write_text(SCENE.replace("{extra}", extra).replace("{defs}", defs))
        return load_scene(path)

    return scene, inradius(v, faces)


def line_distance(eye, d, point):
    """Distance of ``point (3,)`` from each line ``eye + t d``, ``d (3, N)``."""
    d = d / np.linalg.norm(d, axis=0, keepdims=True)
    f = (point - eye)[:, None]
    return np.linalg.norm(f - np.sum(f * d, axis=0, keepdims=True) * d, axis=0)


def test_closed_mesh_has_no_leaks(ball):
    scene, r_in = ball
    world = flatten(scene())
    size = (96, 96)
    eye, d = pixel_rays(world, size)
    hits = cast_rays(world, eye, d)
    dist = line_distance(eye, d, CENTRE)
    inside = dist < RADIUS * r_in * (1 - 1e-9)
    outside = dist > RADIUS * (1 + 1e-9)
    assert inside.sum() > 1000
    leaks = inside & (hits.prim < 0)
    assert not leaks.any(), f"{leaks.sum()} rays through the mesh's interior missed it"
    assert np.all(hits.prim[outside] < 0)
    # And in the image: every pixel over the interior is lit, every one clear of it black.
    image = render(world, size=size, spp=1, depth=0).reshape(-1, 3)
    assert np.all(image[inside].sum(axis=1) > 0)
    assert np.all(image[outside] == 0)
    # The hits lie on the mesh: between the inscribed and the circumscribed spheres.
    r = np.linalg.norm(hits.point[:, hits.prim >= 0] - CENTRE[:, None], axis=0)
    assert np.all(r >= RADIUS * r_in * (1 - 1e-12)) and np.all(r <= RADIUS * (1 + 1e-12))


def test_closed_mesh_seen_from_inside_has_no_leaks(ball):
    scene, _ = ball
    world = flatten(scene())
    rng = np.random.default_rng(5)
    d = rng.normal(size=(3, 20000))
    origins = CENTRE[:, None] + rng.normal(size=(3, 20000)) * 0.3
    hits = cast_rays(world, origins, d)
    assert np.all(hits.prim >= 0)


def test_mesh_matches_the_sphere_it_approximates(ball):
    scene, r_in = ball
    world = flatten(scene())
    size = (64, 64)
    eye, d = pixel_rays(world, size)
    mesh = cast_rays(world, eye, d)
    # The same place as a real sphere, in a second scene: the silhouettes agree except
    # in the thin ring between the mesh's inscribed and circumscribed spheres.
    with_sphere = scene()
    text = (
        Path(with_sphere.path)
        .read_text()
        .replace(
            "(I one ball (S 2.5 2.5 2.5) (R 37 1 2 3) (T 0.3 -0.2 -12))",
            "(I one orb (T 0.3 -0.2 -12))",
        )
    )
    text = text.replace(
        '(Include ball "ball.obj" (material m))', "(Sphere orb (radius 2.5) (material m))"
    )
    Path(with_sphere.path).write_text(text)
    sphere = cast_rays(flatten(load_scene(with_sphere.path)), eye, d)
    dist = line_distance(eye, d, CENTRE)
    ring = (dist >= RADIUS * r_in * (1 - 1e-9)) & (dist <= RADIUS * (1 + 1e-9))
    same = (mesh.prim >= 0) == (sphere.prim >= 0)
    assert np.all(same | ring)
    both = (mesh.prim >= 0) & (sphere.prim >= 0)
    assert both.sum() > 500
    # Depths agree to within the mesh's sagitta, where rays meet the surface at under 30
    # degrees from the normal (the gap along a ray grows as 1 / cos).
    central = both & (dist < 0.5 * RADIUS)
    assert central.sum() > 100
    gap = RADIUS * (1 - r_in) / np.cos(np.pi / 6)
    assert np.all(np.abs(mesh.t[central] - sphere.t[central]) <= gap)


def test_closed_mesh_bvh_matches_brute_force(ball):
    scene, _ = ball
    world = flatten(scene(extra="(I two ball (T 1 1 -15))"))
    options = {"size": (32, 32), "spp": 1, "depth": 2}
    tree = render_full(world, accelerate=True, **options).image
    brute = render_full(world, accelerate=False, **options).image
    assert np.array_equal(tree, brute)


def test_smooth_shading_changes_the_shading_not_the_silhouette(ball):
    scene, _ = ball
    flat_world, smooth_world = flatten(scene(), smooth=False), flatten(scene(), smooth=True)
    assert triangles(flat_world).vertex_normals is None
    assert triangles(smooth_world).vertex_normals is not None
    options = {"size": (48, 48), "spp": 1, "depth": 0}
    flat, smooth = render(flat_world, **options), render(smooth_world, **options)
    assert np.isfinite(smooth).all()
    covered_flat, covered_smooth = flat.sum(axis=2) > 0, smooth.sum(axis=2) > 0
    assert np.array_equal(covered_flat, covered_smooth)
    assert covered_flat.sum() > 200
    assert not np.array_equal(flat, smooth)
    # Smooth shading varies gently: its second differences along rows are much smaller
    # than those of flat facets, whose brightness jumps at every edge.
    assert bumpiness(smooth) < 0.5 * bumpiness(flat)
    eye, d = pixel_rays(flat_world, (48, 48))
    hits_flat, hits_smooth = cast_rays(flat_world, eye, d), cast_rays(smooth_world, eye, d)
    assert np.array_equal(hits_flat.prim, hits_smooth.prim)
    assert np.array_equal(hits_flat.t, hits_smooth.t)


def bumpiness(image):
    """Mean absolute second difference of the brightness along rows, over covered pixels."""
    g = image.sum(axis=2)
    covered = g > 0
    both = covered[:, 2:] & covered[:, 1:-1] & covered[:, :-2]
    return np.abs(g[:, 2:] - 2 * g[:, 1:-1] + g[:, :-2])[both].mean()


def test_a_mesh_instanced_twice_gets_both_materials_and_distinct_ids(ball):
    scene, _ = ball
    world = flatten(
        scene(
            extra="(I two ball (T 8 0 -14)) (I three redball (T -8 0 -14))",
            defs='(Include redball "ball.obj" (material red))',
        )
    )
    count = len(sphere_mesh()[1])
    mesh = triangles(world)
    assert mesh.count == 3 * count and world.primitive_counts() == {"triangle": 3 * count}
    m, red = world.materials.names.index("m"), world.materials.names.index("red")
    assert mesh.material.tolist() == [m] * (2 * count) + [red] * count
    eye = world.camera.eye
    targets = np.array([CENTRE, [8.0, 0, -14], [-8.0, 0, -14]])
    hits = cast_rays(world, eye, (targets - eye).T)
    assert hits.prim[0] < count <= hits.prim[1] < 2 * count <= hits.prim[2]
    # Instances two and three are the same unit mesh, moved.
    two, three = mesh.vertices[count : 2 * count], mesh.vertices[2 * count :]
    np.testing.assert_allclose(two - [8.0, 0, -14], three - [-8.0, 0, -14], atol=1e-14)

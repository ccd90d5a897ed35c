"""Helpers shared by the tests: paths, hand-built worlds and meshes, random scenes and
rays, scenes of one primitive kind, and the check of a render against the reference tracer.

Test modules import what they share from here (or from ``tests.reference_tracer``, the
independent scalar tracer); no test module imports another.
"""

from __future__ import annotations

import subprocess
import sys
from itertools import product
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.scene import parse_scene
from raytracer.shapes.sphere_set import SphereSet
from raytracer.world.model import CameraRig, LightSet, MaterialTable, World, flatten
from tests import reference_tracer

# --------------------------------------------------------------------------------------
# Paths

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"
# The course files (tests that read them skip without them: see conftest.py).
SHARED = REPO.parent / "shared"


# --------------------------------------------------------------------------------------
# Worlds of unit spheres built straight from their maps


def make_world(world_from_object, dtype=np.float64) -> World:
    """A world of unit spheres under ``(S, 3, 4)`` maps: no triangles, one material,
    no lights, the camera at the origin."""
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    linear_inv = np.linalg.inv(w[:, :, :3])
    offset = -np.einsum("sij,sj->si", linear_inv, w[:, :, 3])
    world = World(
        shapes=(
            SphereSet(
                w,
                np.concatenate([linear_inv, offset[:, :, None]], axis=2),
                np.zeros(len(w), np.intp),
            ),
        ),
        materials=MaterialTable(("m",), np.ones((1, 3)), *[np.zeros(1)] * 8),
        lights=LightSet(np.zeros(3)),
        camera=CameraRig(*[np.zeros(3)] * 5),
    )
    return world.astype(dtype)


# --------------------------------------------------------------------------------------
# Closed triangle meshes: an octahedron and its subdivisions


def octahedron():
    """Vertices (+-1, 0, 0), (0, +-1, 0), (0, 0, +-1) and 8 faces, wound outward."""
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    faces = []
    for a, b, c in product((0, 1), (2, 3), (4, 5)):
        f = [a, b, c]
        if np.dot(np.cross(v[b] - v[a], v[c] - v[a]), v[a] + v[b] + v[c]) < 0:
            f = [a, c, b]
        faces.append(f)
    return v, np.array(faces)


def subdivide(v, faces, levels, *, project):
    """Split every face into four; midpoints are shared, so the mesh stays closed.

    With ``project``, the vertices are pushed onto the unit sphere afterwards.
    """
    v = [tuple(p) for p in v]
    index = {p: i for i, p in enumerate(v)}

    def mid(i, j):
        p = tuple((np.array(v[i]) + np.array(v[j])) / 2)
        if p not in index:
            index[p] = len(v)
            v.append(p)
        return index[p]

    for _ in range(levels):
        out = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            out += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        faces = np.array(out)
    v = np.array(v)
    if project:
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, np.asarray(faces)


def sphere_mesh(levels=3):
    """An octahedron split ``levels`` times and pushed onto the unit sphere: closed."""
    return subdivide(*octahedron(), levels, project=True)


# --------------------------------------------------------------------------------------
# Renders against the reference tracer, on the issues' bar

ACCEPT_TOLERANCE, ACCEPT_SHARE = 2e-3, 0.98  # the issues' bar


def check_against_reference(image, reference, size, pixels=None) -> np.ndarray:
    """Check the bar for ``image`` (the whole render) against ``reference``.

    ``reference`` is the whole image, or with ``pixels`` (a list of ``(x, y)``) just
    those pixels, ``(P, 3)``. Returns the per-pixel max abs differences.
    """
    assert image.shape == (size[1], size[0], 3)
    assert not np.isnan(image).any() and np.isfinite(image).all()
    if pixels is not None:
        columns, rows = np.array(pixels).T
        image = image[rows, columns]
    diff = np.abs(image - reference).max(axis=-1)
    share = np.mean(diff <= ACCEPT_TOLERANCE)
    worst = np.unravel_index(np.argmax(diff), diff.shape)
    where = pixels[worst[0]] if pixels is not None else worst[::-1]
    assert share >= ACCEPT_SHARE, (
        f"only {share:.1%} of {diff.size} pixels within {ACCEPT_TOLERANCE}; "
        f"worst {diff.max():.3g} at (x, y) {where}"
    )
    return diff


def sample_pixels(size, count, box=None, seed=0) -> list[tuple[int, int]]:
    """About ``count`` pixels ``(x, y)`` drawn over the image, and as many inside ``box``.

    ``box`` is ``(x0, y0, x1, y1)``, inclusive; the draws are the same on every run. Pixels
    on the image's two diagonals are left out: in the course's room (square images, the
    camera on its axis) the seams where the walls meet lie in the planes x = +-y, and so do
    samples of those pixels, which the reference, with its plain epsilons, may draw dark
    (its docstring says so; SPEC.md section 3 lights them).
    """
    rng = np.random.default_rng(seed)
    width, height = size
    chosen = {divmod(int(i), height) for i in rng.choice(width * height, count, replace=False)}
    if box is not None:
        x0, y0, x1, y1 = box
        w, h = x1 - x0 + 1, y1 - y0 + 1
        inside = rng.choice(w * h, min(count, w * h), replace=False)
        chosen |= {(x0 + int(i) // h, y0 + int(i) % h) for i in inside}
    return sorted((x, y) for x, y in chosen if x != y and x + y != width - 1)


# --------------------------------------------------------------------------------------
# Random scenes of spheres and ellipsoids, and rays at them (the aggregate's tests)


def normalize(v):
    return v / np.linalg.norm(v, axis=0)


def random_rotations(rng, n):
    q, r = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]


def random_scene(rng, count, ellipsoid_share, radius_exp, spread_exp, duplicate_share):
    """``(S, 3, 4)`` maps: round spheres (axis-aligned or rotated) and ellipsoids.

    Radii ``10**U(radius_exp)``, centres ``+- 10**U(spread_exp)`` per axis (so the
    scene mixes tiny and huge, overlapping and nested spheres); a share of the spheres
    are exact copies of earlier ones (ties), some concentric ones share a centre.
    """
    maps = []
    for _ in range(count):
        if maps and rng.random() < duplicate_share:
            maps.append(maps[rng.integers(len(maps))].copy())
            continue
        r = 10.0 ** rng.uniform(*radius_exp)
        centre = rng.choice([-1.0, 1.0], 3) * 10.0 ** rng.uniform(*spread_exp, 3)
        if maps and rng.random() < 0.1:
            centre = maps[rng.integers(len(maps))][:, 3].copy()  # concentric
        kind = rng.random()
        if kind < ellipsoid_share:
            linear = random_rotations(rng, 1)[0] * (r * 10.0 ** rng.uniform(-1.5, 1.5, 3))
        elif kind < (1 + ellipsoid_share) / 2:
            linear = r * np.eye(3)
        else:
            linear = r * random_rotations(rng, 1)[0]
        maps.append(np.concatenate([linear, centre[:, None]], axis=1))
    return np.array(maps)


def node_boxes(aggregate: Aggregate):
    """Every node box of every BVH in the aggregate, ``(lo, hi)`` each ``(K, 3)``."""
    boxes = [(p.bvh.lo, p.bvh.hi) for p in aggregate.parts if p.tree]
    return np.concatenate([b[0] for b in boxes]), np.concatenate([b[1] for b in boxes])


def random_rays(rng, n, maps, boxes, dtype):
    """``(origins, directions)``, ``(3, n)`` each, of five kinds (a fifth each).

    Random rays through the scene; rays aimed at sphere centres (coincident spheres
    tie there); axis-parallel rays with randomly signed zero components; rays with
    near-zero components (1e-200, -5e-324); and rays starting exactly on a node-box
    face (or one float either side of it), travelling inside the face plane (HC11).
    """
    centres = maps[:, :, 3].T
    extent = np.abs(centres).max() + np.abs(maps[:, :, :3]).sum(axis=2).max()
    o = rng.uniform(-1.5, 1.5, (3, n)) * extent
    d = random = normalize(rng.normal(size=(3, n)))
    kind = np.arange(n) % 5
    aim = centres[:, rng.integers(len(maps), size=n)]
    d = np.where(kind == 1, normalize(aim - o), d)
    axis = rng.integers(0, 3, n)
    axial = np.where(rng.random((3, n)) < 0.5, 0.0, -0.0)
    axial[axis, np.arange(n)] = rng.choice([-1.0, 1.0], n)
    d = np.where(kind == 2, axial, d)
    tiny = random.copy()
    tiny[axis, np.arange(n)] = rng.choice([1e-200, -5e-324, 0.0, -0.0], n)
    d = np.where(kind == 3, normalize(tiny), d)
    # Origins on node-box faces, moving inside the face plane.
    lo, hi = boxes
    node = rng.integers(len(lo), size=n)
    face = np.where(rng.random(n) < 0.5, lo[node, axis], hi[node, axis])
    step = rng.integers(-1, 2, n)  # one float below, on, or above the face
    face = np.where(step < 0, np.nextafter(face, -np.inf), face)
    face = np.where(step > 0, np.nextafter(face, np.inf), face)
    on_face = kind == 4
    inside = lo[node] + rng.random((n, 3)) * (hi[node] - lo[node])
    o = np.where(on_face, inside.T, o)
    o[axis[on_face], np.flatnonzero(on_face)] = face[on_face]
    planar = random.copy()
    planar[axis, np.arange(n)] = np.where(rng.random(n) < 0.5, 0.0, -0.0)
    planar = normalize(planar)
    d = np.where(on_face, planar, d)
    return o.astype(dtype), d.astype(dtype)


segments = st.sampled_from(["open", "t_min", "t_max", "both"])


def make_segments(rng, kind, n, dtype):
    t_min = np.zeros(n)
    t_max = np.full(n, np.inf)
    if kind in ("t_min", "both"):
        t_min = np.where(rng.random(n) < 0.5, 10.0 ** rng.uniform(-16, 2, n), 0.0)
    if kind in ("t_max", "both"):
        t_max = t_min + 10.0 ** rng.uniform(-3, 4, n)
    return t_min.astype(dtype), t_max.astype(dtype)


# --------------------------------------------------------------------------------------
# Scenes of one primitive kind (the section 9 kinds' tests)


def one_kind_scene(definition: str, *instances: str) -> str:
    """A scene with one material ``m``, the definition and the instances given, and a camera."""
    body = " ".join(instances)
    return (
        f"(Material m (color 1 1 1) (ml 1)) {definition} (Camera c)"
        f" (G g (I c1 c) {body}) (Render g)"
    )


def kind_set(text: str, kind: str):
    """The world's set of ``kind`` for a scene's text."""
    return flatten(parse_scene(text)).of_kind(kind)


def cols(*vectors) -> np.ndarray:
    """Vectors as a component-major ``(3, N)`` float64 array."""
    return np.array(vectors, dtype=np.float64).reshape(-1, 3).T


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=0)


def cast(text: str, origins, directions):
    """``cast_rays`` on a scene's text: ``(t, normal facing the ray, outward sign)``."""
    hit = raytracer.cast_rays(flatten(parse_scene(text)), cols(*origins), cols(*directions))
    return hit.t, hit.normal, hit.outward


def assert_matches_reference(text: str, size=(40, 40), depth=3, close_share=0.99):
    """Render ``text`` and the reference tracer's image of it: close pixels, no NaN."""
    scene = parse_scene(text)
    image = raytracer.render(scene, size=size, spp=1, depth=depth)
    expected = reference_tracer.render_reference(scene, size=size, spp=1, depth=depth)
    assert np.isfinite(image).all()
    close = np.abs(image - expected).max(axis=2) <= 1e-6
    assert close.mean() >= close_share, f"{(~close).sum()} of {close.size} pixels differ"
    return image


def assert_bvh_renders_as_brute_force(text: str):
    scene = parse_scene(text)
    aggregate = Aggregate(flatten(scene))
    assert any(part.tree for part in aggregate.parts), "these many should get a BVH"
    fast = raytracer.render(scene, size=(24, 24), spp=1, depth=2)
    brute = raytracer.render(scene, size=(24, 24), spp=1, depth=2, accelerate=False)
    assert np.array_equal(fast, brute)


def lattice(target: str, n: int = 25) -> str:
    """``n`` instances of ``target`` on a slanted grid, squashed, turned and stretched."""
    return " ".join(
        f"(I i{i} {target} (S .25 {0.2 + 0.03 * i} .3) (R {11 * i} 1 0 1)"
        f" (T {i % 5 - 2} {i // 5 - 2} {-(i % 3)}))"
        for i in range(n)
    )


def gallery(definitions: str, instances: str) -> str:
    """A lit room for renders: a floor, a mirror ball, glass, three kinds of light."""
    return f"""
(Material floor (color .8 .7 .5) (ma .2) (ml .7) (ms .3) (msp 20) (mr .3))
(Material red (color .9 .3 .2) (ma .2) (ml .6) (ms .4) (msp 40) (mr .2))
(Material glass (color .9 .9 1) (ma .05) (ml .1) (ms .5) (msp 60) (mt .8) (mtn 1.4))
(Sphere ball (material red))
(Sphere ground (radius 1) (material floor))
{definitions}
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .4 .4 .4))
(Camera c (l -.4) (r .4) (b -.4) (t .4) (n 1))
(G g (I c1 c (T 0 1 6) (R -8 1 0 0))
     (I a1 amb) (I p1 lamp (T 2 4 3)) (I s1 sun (R -60 1 0 0) (R 20 0 1 0))
     (I floor1 ground (S 8 .05 8) (T 0 -1.05 0))
     (I b1 ball (S .5 .5 .5) (T 0 -.3 -2.5))
     {instances})
(Render g)
"""


# --------------------------------------------------------------------------------------
# Scenes

CAMERA = "(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))"

# Two mirror spheres almost touching (inter-reflections), a half mirror (mr defaults to
# ms), matte spheres, a wall behind the objects and one behind the camera.
MIRRORS = (
    """
(Material mirror (color .9 .9 .9) (ma .05) (ml .1) (ms .3) (msp 50) (mr .8))
(Material matte (color .8 .5 .2) (ma .2) (ml .7) (mr 0))
(Material back (color .3 .7 .6) (ma .3) (ml .6) (mr 0))
(Material half (color .2 .6 .9) (ma .1) (ml .5) (ms .5) (msp 20))
(Sphere mball (radius 1.5) (material mirror))
(Sphere mat (material matte))
(Sphere hb (radius 1.2) (material half))
(Sphere wall (radius 50) (material back))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .6 .6 .6))
(Light lamp (type 2) (color 2 2 2) (falloff 1) (deaddistance 1))
"""
    + CAMERA
    + """
(G g (I c1 cam) (I a1 amb) (I d1 sun (R -40 1 0 0)) (I p1 lamp (T 0 4 -3))
  (I s1 mball (T -1.51 .3 -5)) (I s2 mball (T 1.51 -.3 -5))
  (I s3 mat (T 0 2.3 -6.5)) (I s4 hb (T 0 -2.2 -6.5)) (I s5 mat (T .3 .2 -3) (S .4 .4 .4))
  (I w1 wall (T 0 0 -62)) (I w2 wall (T 0 0 56)))
(Render g)
"""
)


# --------------------------------------------------------------------------------------
# The command line in a subprocess, and what its hostile-input tests check of it

SCENE = """(Material m (color .8 .3 .2) (ma .2) (ml .7) (ms .3) (msp 20) (mr .2))
(Sphere s (material m))
(Light a (type 0) (color .3 .3 .3))
(Light p (type 2) (color 1 1 1))
(Camera c (l -1) (r 1) (b -1) (t 1) (n 1))
(G g (I c1 c) (I a1 a) (I p1 p (T 3 3 0)) (I s1 s (T 0 0 -4)) {more})
(Render g)
"""

# A render that takes far longer than any signal test waits: many mirror
# spheres at a large size and many samples.
SLOW_SCENE = SCENE.format(
    more=" ".join(f"(I m{i} s (S .3 .3 .3) (T {i % 7 - 3} {i // 7 - 3} -6))" for i in range(49))
)
SLOW_ARGS = ("--size", "1600x1600", "--spp", "16", "--depth", "6", "--workers", "2", "--quiet")
INTERRUPTED = "raytracer: interrupted; no image written\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def scene_with(tmp_path: Path, more: str = "", head: str = "", name: str = "s.scd") -> Path:
    """The clean scene; ``head`` goes after its sphere (line 3 on), ``more`` into its group."""
    first, second, rest = SCENE.format(more=more).split("\n", 2)
    return write(tmp_path / name, f"{first}\n{second}\n{head}{rest}")


def run(*args, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """``python -m raytracer ARGS``; fails the test if it hangs."""
    return subprocess.run(
        [sys.executable, "-m", "raytracer", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def assert_clean(stderr: str) -> None:
    """No traceback and no raw NumPy warning: every problem in the tool's own words."""
    assert "Traceback" not in stderr, stderr
    assert "encountered in" not in stderr, stderr
    assert "RuntimeWarning" not in stderr, stderr
    assert "Process ForkPoolWorker" not in stderr, stderr


def assert_error(done, *, status=1, starts: str | None = None, has: str = "") -> str:
    """One line on stderr, the exit status, and no traceback."""
    assert done.returncode == status, done.stderr
    assert_clean(done.stderr)
    assert done.stderr.count("\n") == 1, done.stderr
    if starts is not None:
        assert done.stderr.startswith(starts), done.stderr
    assert has in done.stderr, done.stderr
    return done.stderr


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.endswith(".part"))


# --------------------------------------------------------------------------------------
# Glass scenes against the reference tracer (refraction and tinted glass)

INLINE_SIZE = (20, 20)  # the inline scenes, every pixel


def compare(scene, size, *, pixels=None, spp=4, depth=3, **options) -> np.ndarray:
    """Render with both tracers and check the issue's bar; return the per-pixel differences.

    ``pixels`` (a list of ``(x, y)``) limits the comparison, and the reference's work, to
    those pixels; the renderer's whole image is checked for NaN. ``options`` go to both.
    """
    reference = reference_tracer.render_reference(
        scene, size=size, spp=spp, depth=depth, pixels=pixels, **options
    )
    image = raytracer.render(scene, size=size, spp=spp, depth=depth, **options)
    assert reference.max() > 0.05, "the scene must show something"
    return check_against_reference(image, reference, size, pixels)


COMMON = """
(Camera cam (l -.5) (r .5) (b -.5) (t .5) (n 1))
(Light amb (type 0) (color .2 .2 .25))
(Light lamp (type 2) (color 4 4 4) (falloff 1) (deaddistance .5))
(Light sun (type 1) (color .5 .5 .45))
(Material glass (color .9 .95 1) (ma 0) (ml .05) (ms .5) (msp 60) (msm 0) (mr .1)
  (mt .85) (mtn 1.5))
(Material water (color .8 .9 1) (ma .02) (ml .1) (ms .3) (msp 30) (mr 0) (mt .7) (mtn 1.33))
(Material flint (color 1 1 1) (ma 0) (ml 0) (ms .4) (msp 80) (mr .05) (mt .9) (mtn 2.4))
(Material crystal (color .9 1 .95) (ma .1) (ml 0) (ms .3) (msp 50) (mr 0) (mt .9) (mtn 1.6))
(Material red (color .9 .2 .15) (ma .2) (ml .7) (ms .2) (msp 20) (mr 0))
(Material green (color .2 .8 .3) (ma .2) (ml .6) (ms .3) (msp 40) (mr 0))
(Material blue (color .2 .3 .9) (ma .2) (ml .6) (ms .1) (msp 10) (mr 0))
(Material stone (color .8 .75 .6) (ma .3) (ml .6) (ms 0) (mr 0))
(Sphere glass_ball (material glass))
(Sphere water_ball (material water))
(Sphere flint_ball (material flint))
(Sphere crystal_ball (material crystal))
(Sphere red_ball (material red))
(Sphere green_ball (material green))
(Sphere blue_ball (material blue))
(Sphere stone_ball (material stone))
(G room (I f stone_ball (S 50 50 50) (T 0 -51.2 -5)) (I w stone_ball (S 50 50 50) (T 0 0 -62))
  (I r red_ball (S .5 .5 .5) (T -.4 -.2 -7.5)) (I gr green_ball (S .7 .7 .7) (T 1.3 -.4 -8))
  (I b blue_ball (S .4 .4 .4) (T -1.3 .7 -7)))
(G lights (I a amb) (I l lamp (T 1 3 -1)) (I d sun (R -40 1 0 0) (R 20 0 1 0)))
"""


INLINE = {
    # A glass ball and a water ball before the room: both bend it, both cast lighter shadows.
    "glass_balls": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 glass_ball (S .8 .8 .8) (T -.5 -.2 -4)) (I g2 water_ball (S .6 .6 .6) (T .9 .3 -5)))
""",
    # A flattened, tilted ellipsoid of index 2.4: much of what enters it is totally
    # reflected at its far side.
    "tir_ellipsoid": """
(G g (I c cam) (I li lights) (I o room)
  (I e flint_ball (S 1.6 .5 .9) (R 35 0 0 1) (R 20 1 0 0) (T 0 0 -4.5)))
""",
    # A water ball seen through a glass ball, off the axis so both are also seen apart.
    "glass_through_glass": """
(G g (I c cam) (I li lights) (I o room)
  (I g1 glass_ball (T -.2 0 -3.5)) (I g2 water_ball (S .5 .5 .5) (T .6 .2 -6)))
""",
    # The camera inside a ball of index 1.6, off its centre: about half the camera rays meet
    # the wall past the critical angle (sin up to .76/1.15 > 1/1.6). A water ball outside.
    # No mirror term: the rays trapped inside are costly enough for the reference.
    "camera_inside_glass": """
(G g (I c cam) (I li lights) (I o room)
  (I shell crystal_ball (S 1.15 1.15 1.15) (T .7 0 -.3))
  (I g2 water_ball (S .6 .6 .6) (T -.7 .2 -5)))
""",
}


def children_of(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.add(int(entry.name))
    return found


def alive(pids: set[int]) -> set[int]:
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out

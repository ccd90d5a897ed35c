"""Hostile input, signals and resource bombs, through the real command line (issue 18).

Every case runs ``python -m raytracer`` in a subprocess, as a user (or a fuzzer)
would, and checks the contract of issue 18: a clear message (located where the
scene is at fault) or a correct render, the right exit status, no traceback and
no NumPy warning on stderr, nothing left behind (no ``.part`` file, no worker
process) and nothing clobbered, in bounded time. The unit tests of the pieces
are beside their modules (test_files.py, test_outputs.py, test_limits.py,
test_world.py, test_transforms.py, scene/test_scene_limits.py).
"""

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from tests.helpers import (
    INTERRUPTED,
    SCENE,
    SLOW_ARGS,
    SLOW_SCENE,
    alive,
    assert_clean,
    assert_error,
    children_of,
    leftovers,
    run,
    scene_with,
    write,
)

# A clean scene: no warnings, so that stderr holds only what a case is about.
# --------------------------------------------------------------------------------------
# 1-2. Huge and tiny numbers: a located error outside the supported range, a
# correct render inside it, never a traceback or a NumPy warning


def test_a_huge_vertex_is_a_located_error_in_the_obj(tmp_path):
    write(tmp_path / "m.obj", "v 0 0 0\nv 1 0 0\nv -1 1e308 0\nf 1 2 3\n")
    scene = scene_with(tmp_path, "(I x1 x (T 0 0 -3))", '(Include x "m.obj" (material m))\n')
    done = run(scene, tmp_path / "o.png", "--size", "16x16", "--quiet")
    assert_error(done, starts=f"{tmp_path / 'm.obj'}:3:6: coordinate 1e+308 is outside")
    assert not (tmp_path / "o.png").exists()


def test_a_sphere_at_1e308_among_32_is_a_located_error(tmp_path):
    spheres = " ".join(f"(I x{i} s (T {i} 0 -20))" for i in range(31))
    scene = scene_with(tmp_path, spheres + " (I far s (T 1e308 0 0))")
    done = run(scene, tmp_path / "o.png", "--size", "16x16", "--quiet")
    assert_error(done, starts=f"{scene}:6:", has="number 1e+308 is outside the supported range")


@pytest.mark.parametrize(
    ("definition", "instance", "message"),
    [
        ("(Sphere big (radius 1e300) (material m))", "(I b big)", "number 1e+300 is outside"),
        ("", "(I b s (S 1e200 1 1))", "number 1e+200 is outside"),
        ("", "(I b s (Xform 1e308 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1))", "number 1e+308 is outside"),
        ("", "(I b s {1e40*1e40})", "expected a sub-command"),  # a stray expression
        ("", "(I b s (T 0 0 {1e40*1e40}))", "number 1e+80 is outside"),
        # Composed beyond the range: each number is fine, the product is not.
        ("", "(I b s (S 1e30 1e30 1e30) (S 1e30 1e30 1e30))", "beyond the supported range"),
        ("", "(I b s (S 1e-30 1e-30 1e-30) (S 1e-30 1e-30 1e-30))", "smaller than the supported"),
    ],
)
def test_huge_geometry_is_a_located_error_not_a_silent_blank(
    tmp_path, definition, instance, message
):
    scene = scene_with(tmp_path, instance, definition + "\n")
    done = run(scene, tmp_path / "o.png", "--size", "16x16", "--quiet")
    assert_error(done, starts=f"{scene}:", has=message)


@pytest.mark.parametrize(
    ("odd", "plain"),
    [("(R 30 1e-200 0 0)", "(R 30 1 0 0)"), ("(R 30 1e200 1e200 0)", "(R 30 1 1 0)")],
)
def test_a_rotation_about_a_huge_or_tiny_axis_rotates(tmp_path, odd, plain):
    images = []
    for i, rotation in enumerate((odd, plain)):
        scene = scene_with(
            tmp_path, f"(I e s (S .5 1 .3) {rotation} (T 0 0 -2.5))", name=f"{i}.scd"
        )
        out = tmp_path / f"{i}.npy"
        done = run(scene, out, "--size", "24x24", "--quiet", "--workers", "1")
        assert done.returncode == 0 and done.stderr == "", done.stderr
        images.append(np.load(out))
    np.testing.assert_array_equal(images[0], images[1])


def test_the_edges_of_the_range_render_without_numeric_warnings(tmp_path):
    # The whole scene scaled to 1e-45 and to 1e45 (the range is 1e-50 .. 1e50).
    for k in ("1e-45", "1e45"):
        text = SCENE.replace("(T 0 0 -4)", f"(T 0 0 -4) (S {k} {k} {k})").replace(
            "(T 3 3 0)", f"(T 3 3 0) (S {k} {k} {k})"
        )
        text = text.replace("(I c1 c)", f"(I c1 c (S {k} {k} {k}))")
        scene = write(tmp_path / "s.scd", text.format(more=""))
        done = run(scene, tmp_path / f"{k}.npy", "--size", "24x24", "--quiet")
        assert done.returncode == 0 and done.stderr == "", done.stderr
    small, large = np.load(tmp_path / "1e-45.npy"), np.load(tmp_path / "1e45.npy")
    assert (small > 0).any()
    np.testing.assert_allclose(small, large, atol=1e-6)


# --------------------------------------------------------------------------------------
# 3. Special files: only regular files are read, of bounded size


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.scd"
    os.mkfifo(path)
    return path


def test_a_fifo_as_the_scene_is_refused_without_blocking(tmp_path, fifo):
    done = run(fifo, tmp_path / "o.png", timeout=30)
    assert_error(done, has=f"cannot read scene file '{fifo}': it is a named pipe (FIFO)")


def test_a_fifo_as_an_include_is_refused_at_the_include(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    scene = scene_with(tmp_path, "(I x1 x)", '(Include x "pipe.obj" (material m))\n')
    done = run(scene, tmp_path / "o.png", timeout=30)
    assert_error(done, starts=f"{scene}:3:12: mesh file 'pipe.obj'", has="a named pipe (FIFO)")


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_a_device_as_the_scene_or_an_include_is_refused(tmp_path, device):
    if not Path(device).exists():
        pytest.skip(f"no {device} here")
    done = run(device, tmp_path / "o.png", timeout=30)
    assert_error(done, has=f"cannot read scene file '{device}': it is a character device")
    scene = scene_with(tmp_path, "(I x1 x)", f'(Include x "{device}" (material m))\n')
    done = run(scene, tmp_path / "o.png", timeout=30)
    assert_error(done, starts=f"{scene}:3:12: mesh file '{device}' is a character device")


def test_a_folder_as_an_include_is_refused(tmp_path):
    (tmp_path / "dir.obj").mkdir()
    scene = scene_with(tmp_path, "(I x1 x)", '(Include x "dir.obj" (material m))\n')
    assert_error(run(scene, tmp_path / "o.png"), starts=f"{scene}:3:12:", has="is a folder")


def test_files_beyond_the_size_limits_are_refused_unread(tmp_path):
    # Sparse files: their size is what counts, and nothing is read.
    big = tmp_path / "big.scd"
    with open(big, "wb") as f:
        f.truncate(100 * 2**20)
    done = run(big, tmp_path / "o.png", timeout=30)
    assert_error(done, has=f"scene file '{big}' is too large: 100 MiB, and the limit is 4 MiB")
    with open(tmp_path / "big.obj", "wb") as f:
        f.truncate(3 * 2**30)
    scene = scene_with(tmp_path, "(I x1 x)", '(Include x "big.obj" (material m))\n')
    done = run(scene, tmp_path / "o.png", timeout=30)
    assert_error(done, starts=f"{scene}:3:12: mesh file 'big.obj' is too large: 3 GiB")


# --------------------------------------------------------------------------------------
# 4. Amplification bombs: counted after instancing, before anything is built


def nested(levels: int, fan: int, leaf: str) -> str:
    """Groups g0 .. g{levels-1}, each ``fan`` instances of the one before; g0 of ``leaf``."""
    lines = ["(G g0 " + " ".join(f"(I i{j} {leaf} (T {j} 0 0))" for j in range(fan)) + ")"]
    for k in range(1, levels):
        lines.append(f"(G g{k} " + " ".join(f"(I i{j} g{k - 1})" for j in range(fan)) + ")")
    return "\n".join(lines) + "\n"


def test_a_mesh_instanced_ten_thousand_times_is_counted_by_its_triangles(tmp_path):
    # 3,200 triangles x 10^4 instances = 32 million, from a scene file of 1.3 kB; the
    # first group beyond the limit is g2, 3,200 x 10^3.
    rows = [f"v {x} {y} 0" for y in range(41) for x in range(41)]
    quads = [
        f"f {y * 41 + x + 1} {y * 41 + x + 2} {(y + 1) * 41 + x + 2} {(y + 1) * 41 + x + 1}"
        for y in range(40)
        for x in range(40)
    ]
    write(tmp_path / "grid.obj", "\n".join(rows + quads) + "\n")
    head = '(Material q (color 1 1 1) (ma 1))\n(Include grid "grid.obj" (material q))\n'
    head += nested(4, 10, "grid")
    scene = scene_with(tmp_path, "(I bomb g3)", head)
    assert scene.stat().st_size < 2000
    started = time.perf_counter()
    done = run(scene, tmp_path / "o.png")
    assert time.perf_counter() - started < 30
    assert_error(
        done,
        starts=f"{scene}:7:1: group 'g2' expands to 3,200,000 objects after instancing",
        has="more than the limit of 1,000,000; --max-primitives sets the limit",
    )


def test_ten_million_sphere_instances_are_refused_at_once(tmp_path):
    scene = scene_with(tmp_path, "(I bomb g6)", nested(7, 10, "s"))
    started = time.perf_counter()
    done = run(scene, tmp_path / "o.png")
    assert time.perf_counter() - started < 30
    assert_error(done, starts=f"{scene}:9:1: group 'g6' expands to 10,000,000 objects")
    # The limit is a flag: g2 (line 5), 1,000 spheres, is the first beyond 100.
    done = run(scene, tmp_path / "o.png", "--max-primitives", "100")
    assert_error(done, starts=f"{scene}:5:1: group 'g2' expands to 1,000", has="limit of 100;")


@pytest.mark.slow
def test_parsing_memory_stays_proportional_to_the_file(tmp_path):
    # A scene just under the 4 MiB limit, of the densest kind: a transform every
    # 10 bytes. Parsing it must stay well under the 3 GB a hostile file got to.
    transforms = " ".join(["(T 0 0 1)"] * 380_000)
    scene = write(tmp_path / "dense.scd", SCENE.format(more=f"(I x s {transforms})"))
    assert scene.stat().st_size < 4 * 2**20
    probe = (
        "import resource, sys; from raytracer.scene import load_scene; "
        "load_scene(sys.argv[1]); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, str(scene)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    peak = int(done.stdout) * 1024  # ru_maxrss is in KiB on Linux
    assert peak < 1.5 * 2**30, peak


# --------------------------------------------------------------------------------------
# 5. Signals: one line, 130 or 143, no worker left, no .part file, the old output kept


@pytest.fixture
def old_output(tmp_path):
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous render")
    return out


def interrupt(tmp_path, out, delay: float, signum: int, *, group: bool = False):
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    proc = subprocess.Popen(
        [sys.executable, "-m", "raytracer", str(scene), str(out), *SLOW_ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=group,
    )
    time.sleep(delay)
    workers = children_of(proc.pid)
    if group:
        os.killpg(proc.pid, signum)  # Ctrl-C in a terminal reaches the whole group
    else:
        proc.send_signal(signum)
    try:
        _, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, stderr, workers


@pytest.mark.slow
@pytest.mark.parametrize(
    ("delay", "signum", "status"),
    [
        (0.1, signal.SIGINT, 130),  # while Python imports NumPy
        (2.0, signal.SIGINT, 130),  # while workers render
        (2.0, signal.SIGTERM, 143),
        (0.1, signal.SIGTERM, 143),
    ],
    ids=["SIGINT-0.1s", "SIGINT-2s", "SIGTERM-2s", "SIGTERM-0.1s"],
)
def test_a_signal_stops_the_render_cleanly(tmp_path, old_output, delay, signum, status):
    code, stderr, workers = interrupt(tmp_path, old_output, delay, signum)
    assert code == status, stderr
    assert stderr == INTERRUPTED, stderr
    assert old_output.read_bytes() == b"the previous render"
    assert leftovers(tmp_path) == []
    assert alive(workers) == set()


@pytest.mark.slow
def test_ctrl_c_to_the_process_group_leaves_workers_silent(tmp_path, old_output):
    code, stderr, workers = interrupt(tmp_path, old_output, 2.5, signal.SIGINT, group=True)
    assert code == 130 and stderr == INTERRUPTED, stderr
    assert alive(workers) == set()
    assert old_output.read_bytes() == b"the previous render" and leftovers(tmp_path) == []


@pytest.mark.slow
def test_the_time_limit_stops_the_render_and_writes_nothing(tmp_path, old_output):
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    started = time.perf_counter()
    done = run(scene, old_output, *SLOW_ARGS, "--time-limit", "1.5")
    assert time.perf_counter() - started < 30
    assert_error(done, has="raytracer: time limit of 1.5 s reached; no image written")
    assert old_output.read_bytes() == b"the previous render" and leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------
# 6. The failure contract around outputs: checked before the render


def test_stats_equal_to_the_output_is_refused_and_the_image_kept(tmp_path, old_output):
    scene = scene_with(tmp_path)
    done = run(scene, old_output, "--stats", old_output)
    assert_error(done, has=f"the --stats file '{old_output}' is the same file as the image")
    assert old_output.read_bytes() == b"the previous render"


def test_stats_in_a_missing_folder_is_refused_before_the_render(tmp_path):
    scene = scene_with(tmp_path)
    out, stats = tmp_path / "o.png", tmp_path / "no" / "stats.json"
    done = run(scene, out, "--stats", stats)
    assert_error(done, has=f"cannot write the --stats file '{stats}': folder")
    assert not out.exists() and leftovers(tmp_path) == []


def test_a_scene_given_as_its_own_output_is_refused(tmp_path):
    scene = scene_with(tmp_path, name="self.png")
    before = scene.read_bytes()
    done = run("self.png", "self.png", cwd=tmp_path)
    assert_error(done, has="the image 'self.png' is the scene file 'self.png'")
    assert scene.read_bytes() == before


def test_an_output_that_is_an_input_by_another_name_is_refused(tmp_path):
    scene = scene_with(tmp_path)
    os.link(scene, tmp_path / "hard.png")
    assert_error(run(scene, tmp_path / "hard.png"), has="is the scene file")
    write(tmp_path / "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = scene_with(tmp_path, "(I x1 x (T 0 0 -3))", '(Include x "m.obj" (material m))\n')
    done = run(scene, tmp_path / "o.png", "--stats", tmp_path / "m.obj")
    assert_error(done, has="is a file the scene reads")
    assert (tmp_path / "m.obj").read_text().startswith("v 0 0 0")


def test_an_unwritable_output_is_found_before_the_render_and_named_as_given(tmp_path):
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    started = time.perf_counter()
    done = run(scene, "/proc/out.png", *SLOW_ARGS)
    assert time.perf_counter() - started < 20  # not after a long render
    message = assert_error(done, starts="raytracer: cannot write the image '/proc/out.png': ")
    assert ".part" not in message


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write to read-only folders")
def test_a_read_only_folder_is_found_before_the_render(tmp_path):
    scene = scene_with(tmp_path)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        assert_error(
            run(scene, locked / "o.png"), has=f"cannot write the image '{locked / 'o.png'}'"
        )
    finally:
        locked.chmod(stat.S_IRWXU)


def test_a_symlinked_output_is_written_through(tmp_path):
    scene = scene_with(tmp_path)
    (tmp_path / "renders").mkdir()
    target = tmp_path / "renders" / "latest.png"
    target.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(target)
    done = run(scene, link, "--size", "8x8", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert link.is_symlink() and link.resolve() == target
    assert iio.imread(target).shape == (8, 8, 3)
    assert leftovers(tmp_path) == []


def test_stats_and_image_are_written_together(tmp_path, old_output):
    scene = scene_with(tmp_path)
    done = run(scene, old_output, "--size", "8x8", "--quiet", "--stats", tmp_path / "st.json")
    assert done.returncode == 0, done.stderr
    assert iio.imread(old_output).shape == (8, 8, 3)
    assert (tmp_path / "st.json").read_text().startswith("{")
    assert leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------
# 7. Degenerate requests


@pytest.mark.parametrize(
    ("camera", "col", "message"),
    [
        ("(Camera c (l 1) (r 1))", 20, "camera 'c' has a viewport of no width"),
        ("(Camera c (b .5) (t .5))", 21, "camera 'c' has a viewport of no height"),
        ("(Camera c (n 0))", 14, "camera 'c' has (n 0)"),
    ],
)
def test_a_degenerate_camera_is_a_located_error(tmp_path, camera, col, message):
    text = SCENE.format(more="").replace("(Camera c (l -1) (r 1) (b -1) (t 1) (n 1))", camera)
    scene = write(tmp_path / "s.scd", text)
    assert_error(run(scene, tmp_path / "o.png"), starts=f"{scene}:5:{col}: {message}")


def test_a_huge_size_is_refused_up_front_with_the_memory_it_needs(tmp_path):
    scene = scene_with(tmp_path)
    started = time.perf_counter()
    done = run(scene, tmp_path / "o.png", "--size", "100000x100000")
    assert time.perf_counter() - started < 20
    assert done.returncode == 2, done.stderr
    assert_clean(done.stderr)
    assert "a 100000x100000 image needs 224 GiB for its pixels alone" in done.stderr


def test_too_many_workers_are_cut_to_the_cores_with_a_warning(tmp_path):
    scene = scene_with(tmp_path)
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet", "--workers", "1000")
    assert done.returncode == 0
    assert done.stderr.startswith("raytracer: warning: --workers 1000 is more than the ")
    assert done.stderr.count("\n") == 1


def test_a_negative_light_colour_is_a_located_warning(tmp_path):
    scene = write(
        tmp_path / "s.scd", SCENE.format(more="").replace("(color 1 1 1)", "(color 1 -1 1)")
    )
    done = run(scene, tmp_path / "o.npy", "--size", "8x8", "--quiet")
    assert done.returncode == 0
    assert done.stderr.startswith(
        f"{scene}:4:26: warning: light 'p' has a negative colour (1 -1 1)"
    )
    assert_clean(done.stderr)


# --------------------------------------------------------------------------------------
# 8. --safe: scene files from others


@pytest.fixture
def submission(tmp_path):
    """A course server's layout: submissions/ holds the scene, assets/ the shared meshes."""
    (tmp_path / "submissions").mkdir()
    (tmp_path / "assets").mkdir()
    write(tmp_path / "assets" / "tri.obj", "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n")
    write(tmp_path / "secret.obj", "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n")
    return tmp_path


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("/etc/passwd", "--safe: mesh file '/etc/passwd' is an absolute path"),
        ("../secret.obj", "--safe: mesh file '../secret.obj' goes up a folder with '..'"),
        ("link.obj", "--safe: mesh file 'link.obj' leads out of"),
        ("pipe.obj", "mesh file 'pipe.obj'"),
        ("nothere.obj", "mesh file 'nothere.obj' not found; looked in"),
    ],
)
def test_safe_mode_reads_only_files_inside_the_allowed_folders(submission, name, message):
    folder = submission / "submissions"
    (folder / "link.obj").symlink_to(submission / "secret.obj")
    os.mkfifo(folder / "pipe.obj")
    scene = scene_with(folder, "(I x1 x (T 0 0 -3))", f'(Include x "{name}" (material m))\n')
    done = run(scene, folder / "o.png", "--safe", "--include-path", submission / "assets")
    assert_error(done, starts=f"{scene}:3:12: {message}")
    assert not (folder / "o.png").exists()


def test_safe_mode_renders_files_from_the_include_path(submission):
    folder = submission / "submissions"
    scene = scene_with(folder, "(I x1 x (T 0 0 -3))", '(Include x "tri.obj" (material m))\n')
    args = (scene, folder / "o.png", "--safe", "--include-path", submission / "assets")
    done = run(*args, "--size", "8x8", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    done = run(*args, "--spp", "256")
    assert done.returncode == 2 and "--safe allows at most 64 samples per pixel" in done.stderr


# --------------------------------------------------------------------------------------
# The last line of defence: a NumPy warning is never shown in NumPy's words


def test_a_floating_point_warning_that_gets_through_is_one_sentence(capsys):
    from raytracer.cli import messages

    messages._numeric["reported"] = False
    for _ in range(3):
        messages.show_warning(
            RuntimeWarning("overflow encountered in multiply"), RuntimeWarning, "", 0
        )
    err = capsys.readouterr().err
    assert err == (
        "raytracer: warning: floating-point trouble while rendering (overflow encountered in"
        " NumPy): the scene goes beyond what the renderer supports (docs/robustness.md), and"
        " some pixels may be wrong\n"
    )


@pytest.mark.slow
def test_a_background_job_that_ignores_ctrl_c_keeps_ignoring_it(tmp_path, old_output):
    # A shell starts background jobs with SIGINT ignored; the render must not take it back.
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    proc = subprocess.Popen(
        [sys.executable, "-m", "raytracer", str(scene), str(old_output), *SLOW_ARGS],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)  # ignored
    time.sleep(0.5)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143 and stderr == INTERRUPTED, stderr
    assert old_output.read_bytes() == b"the previous render" and leftovers(tmp_path) == []

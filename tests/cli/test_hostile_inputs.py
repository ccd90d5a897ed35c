"""Hostile input, round 3 (issue 25): resource bombs, command-line numbers, frames and outputs.

As in test_hostile.py, the cases run the real command line in a subprocess and
check the contract: one located line naming the cause (and the fix), the exit
status, no traceback and no NumPy warning, nothing written, in bounded time. The
bomb cases run under an address-space limit of 3 GB, so that a regression fails
here with a MemoryError instead of taking the machine's memory. Every hostile
file is made in the test's own folder.
"""

import io
import os
import resource
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from raytracer.core.errors import Location, SceneError
from raytracer.world import textures
from tests.helpers import (
    SCENE,
    SLOW_SCENE,
    alive,
    assert_clean,
    assert_error,
    children_of,
    leftovers,
    write,
)

ADDRESS_SPACE = 3 * 2**30


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def run(*args, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """``python -m raytracer ARGS`` in at most 3 GB of address space; fails the test if it hangs."""
    return subprocess.run(
        [sys.executable, "-m", "raytracer", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        preexec_fn=_limit_memory,
    )


def png(width: int, height: int, *, depth: int = 8, color: int = 2, rows: bytes | None = None):
    """A PNG file whose header says ``width`` x ``height``; ``rows``: its filtered scanlines.

    Without ``rows`` the data is a few zero bytes: a small file that declares a huge
    image (a decompression bomb needs nothing more to be refused from its header).
    """

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    rows = zlib.compress(b"\0" * 1000 if rows is None else rows)
    header = struct.pack(">IIBBBBB", width, height, depth, color, 0, 0, 0)
    return b"".join(
        [
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", header),
            chunk(b"IDAT", rows),
            chunk(b"IEND", b""),
        ]
    )


def textured_scene(tmp_path: Path, texture: str, name: str = "s.scd") -> Path:
    """The clean scene with its sphere's material textured by ``texture``."""
    text = SCENE.format(more="").replace("(Material m ", f'(Material m (texture "{texture}") ')
    return write(tmp_path / name, text)


# --------------------------------------------------------------------------------------
# 1. Image decompression bombs and the kinds of pixels a texture may have


@pytest.mark.parametrize(
    ("width", "height", "color"),
    [(100_000, 100_000, 2), (2**31 - 1, 2**31 - 1, 6), (6000, 6000, 0), (40_000, 1000, 3)],
)
def test_a_png_declaring_a_huge_image_is_refused_from_its_header(tmp_path, width, height, color):
    (tmp_path / "t.png").write_bytes(png(width, height, color=color))
    scene = textured_scene(tmp_path, "t.png")
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet", timeout=60)
    assert_error(
        done, starts=f"{scene}:1:", has=f"texture file '{tmp_path / 't.png'}' is too large"
    )
    assert "scale it down" in done.stderr
    assert not (tmp_path / "o.png").exists() and leftovers(tmp_path) == []


def test_a_gif_declaring_a_huge_screen_is_refused(tmp_path):
    frame = Image.new("P", (2, 2))
    buffer = io.BytesIO()
    frame.save(buffer, format="GIF")
    data = bytearray(buffer.getvalue())
    data[6:10] = struct.pack("<HH", 65535, 65535)  # the logical screen: 4.3 billion pixels
    (tmp_path / "t.gif").write_bytes(bytes(data))
    scene = textured_scene(tmp_path, "t.gif")
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet", timeout=60)
    assert_error(done, starts=f"{scene}:1:", has="is too large")


def test_the_scene_s_textures_share_one_budget(tmp_path, monkeypatch):
    for name in ("a.png", "b.png"):
        Image.new("RGB", (4, 4), (10, 20, 30)).save(tmp_path / name)
    materials = [
        type("M", (), {"texture": tmp_path / n, "texture_where": Location("s.scd", i + 1, 5)})()
        for i, n in enumerate(("a.png", "b.png"))
    ]
    assert textures.table(materials) is not None  # 32 texels of the default budget
    monkeypatch.setattr(textures, "MAX_TEXTURE_PIXELS", 20)
    with pytest.raises(SceneError, match="16 pixels, and the limit is 20 for the scene's") as info:
        textures.table(materials)
    assert info.value.where == Location("s.scd", 2, 5)  # the second texture is the one refused


def test_an_animated_texture_gives_its_first_frame_only(tmp_path):
    frames = [Image.new("RGB", (2, 2), (255, 0, 0))] + [
        Image.new("RGB", (2, 2), (0, 0, 255 - i % 2)) for i in range(3000)
    ]
    frames[0].save(tmp_path / "t.gif", save_all=True, append_images=frames[1:])
    image = textures.load_image(tmp_path / "t.gif")
    assert image.shape == (2, 2, 3) and image[0, 0].tolist() == [1.0, 0.0, 0.0]


def test_a_grey_apng_reads_as_its_grey_first_frame(tmp_path):
    first, second = Image.new("L", (5, 3), 77), Image.new("L", (5, 3), 200)
    first.save(tmp_path / "t.png", save_all=True, append_images=[second])
    image = textures.load_image(tmp_path / "t.png")
    assert image.shape == (3, 5, 3)
    np.testing.assert_array_equal(image, np.full((3, 5, 3), 77 / 255))


def test_a_cmyk_jpeg_reads_in_its_colours_not_black(tmp_path):
    Image.new("CMYK", (8, 8), (0, 255, 255, 0)).save(tmp_path / "t.jpg", quality=95)
    image = textures.load_image(tmp_path / "t.jpg")
    np.testing.assert_allclose(image.reshape(-1, 3).mean(axis=0), [1, 0, 0], atol=0.05)


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        # A palette with a transparent entry: its colours, the alpha dropped.
        (
            lambda p: Image.new("P", (2, 1), 1).save(p, transparency=0),
            None,
        ),
        # 16-bit colour: Pillow reads its top 8 bits.
        (
            lambda p: p.write_bytes(
                png(1, 1, depth=16, color=2, rows=b"\0" + struct.pack(">HHH", 40000, 65535, 0))
            ),
            [156 / 255, 1.0, 0.0],
        ),
        # 16-bit grey with alpha: the grey, alpha dropped.
        (
            lambda p: p.write_bytes(
                png(1, 1, depth=16, color=4, rows=b"\0" + struct.pack(">HH", 40000, 9))
            ),
            [156 / 255] * 3,
        ),
        (lambda p: Image.new("LA", (1, 1), (100, 3)).save(p), [100 / 255] * 3),
    ],
)
def test_palettes_alpha_and_16_bit_colour_convert(tmp_path, make, expected):
    make(tmp_path / "t.png")
    image = textures.load_image(tmp_path / "t.png")
    assert image.shape[2] == 3 and image.dtype == np.float64
    if expected is not None:
        np.testing.assert_allclose(image[0, 0], expected)


def test_32_bit_integer_pixels_are_refused_with_the_reason(tmp_path):
    Image.new("I", (2, 2), 70000).save(tmp_path / "t.tif")
    scene = textured_scene(tmp_path, "t.tif")
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet")
    assert_error(done, starts=f"{scene}:1:", has="pixels of a kind not read (Pillow mode 'I')")
    assert "save it as 8-bit RGB" in done.stderr


def test_a_textured_scene_renders_under_the_memory_limit(tmp_path):
    Image.new("RGB", (64, 32), (200, 100, 50)).save(tmp_path / "t.png")
    scene = textured_scene(tmp_path, "t.png")
    done = run(scene, tmp_path / "o.png", "--size", "16x16", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert_clean(done.stderr)


# --------------------------------------------------------------------------------------
# 2. Material bombs


def test_a_library_of_too_many_materials_is_refused_at_the_first_one_too_many(tmp_path):
    from raytracer.core.limits import MAX_MATERIALS

    names = "".join(f"newmtl m{i}\n" for i in range(MAX_MATERIALS + 5))
    write(tmp_path / "many.mtl", names)
    scene = write(tmp_path / "s.scd", '(Mtllib "many.mtl")\n' + SCENE.format(more=""))
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet")
    at = f"{tmp_path / 'many.mtl'}:{MAX_MATERIALS + 1}:1: too many materials"
    assert_error(done, starts=at, has="merge materials or split the library")
    assert not (tmp_path / "o.png").exists()


def test_the_material_limit_holds_for_the_libraries_together(tmp_path, monkeypatch):
    from raytracer.scene import load_scene, mtl

    monkeypatch.setattr(mtl, "MAX_MATERIALS", 5)
    write(tmp_path / "a.mtl", "".join(f"newmtl a{i}\n" for i in range(3)))
    write(tmp_path / "b.mtl", "".join(f"newmtl b{i}\n" for i in range(3)))
    scene = write(
        tmp_path / "s.scd", '(Mtllib "a.mtl")\n(Mtllib "b.mtl")\n' + SCENE.format(more="")
    )
    with pytest.raises(
        SceneError, match="may define 5 in all, and this newmtl is one more"
    ) as info:
        load_scene(scene)
    assert info.value.where == Location(str(tmp_path / "b.mtl"), 3, 1)


# --------------------------------------------------------------------------------------
# 3. The command line's numbers: each option's range, one line before any work


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--seed", str(2**64), "expected 0 to 18,446,744,073,709,551,615"),
        ("--seed", "-1", "expected 0 to"),
        ("--time-limit", "1e300", "expected more than 0 and at most 10,000,000 seconds"),
        ("--time-limit", "1e10", "at most 10,000,000 seconds"),
        ("--time-limit", "nan", "expected more than 0"),
        ("--spp", str(10**16), "expected at most 1,048,576 samples per pixel (1024 x 1024)"),
        ("--spp", "9" * 5000, "expected a whole number, got '9999"),
        ("--light-samples", str(10**20), "expected at most 1,048,576 light samples"),
        ("--depth", str(10**12), "expected 0 to 1,000 bounces"),
        ("--workers", "0", "expected at least 1 worker processes"),
        ("--memory", str(10**20), "expected 1 to 1,048,576 MiB"),
        ("--memory", "0", "expected 1 to 1,048,576 MiB"),
        ("--max-primitives", str(10**30), "expected 1 to 1,000,000,000 objects"),
        ("--size", f"{10**20}x1", "expected sides of 1 to 1,000,000 pixels"),
        ("--time", "1e308", "expected a magnitude up to 1e+50"),
        ("--time", "inf", "expected a magnitude up to 1e+50"),
        ("--fps", "1e-300", "expected 0.01 to 1,000 frames per second"),
        ("--fps", "0", "expected 0.01 to 1,000 frames per second"),
        ("--frames", "0:1:1000000000", "expected at most 100,000 frames"),
        ("--frames", "-1e308:1e308:3", "frame times must have magnitudes up to 1e+50"),
    ],
)
def test_every_numeric_option_has_a_range_checked_first(tmp_path, capsys, option, value, message):
    from raytracer.cli.main import main

    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    with pytest.raises(SystemExit) as info:
        main([str(scene), str(tmp_path / "o_{frame}.png"), f"{option}={value}", "--quiet"])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert err.count("\n") == 1 and err.startswith(f"raytracer: error: argument {option}: ")
    assert message in err and len(err) < 300, err
    assert list(tmp_path.iterdir()) == [scene]


def test_the_largest_seed_renders_and_one_more_is_refused(tmp_path):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    args = ("--jitter", "--size", "8x8", "--quiet")
    done = run(scene, tmp_path / "o.png", "--seed", 2**64 - 1, *args)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    done = run(scene, tmp_path / "p.png", "--seed", 2**64, *args)
    assert_error(done, status=2, starts="raytracer: error: argument --seed: expected 0 to")
    assert not (tmp_path / "p.png").exists()


def test_safe_mode_caps_the_frames(tmp_path):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = run(scene, tmp_path / "o_{frame}.png", "--safe", "--frames", "0:1:5000", "--quiet")
    assert_error(done, status=2, has="argument --frames: --safe allows at most 1,000 frames")


def test_out_of_memory_advice_names_the_options_raised():
    from argparse import Namespace

    from raytracer.cli.main import _describe

    text = _describe(MemoryError(), Namespace(frames="0:1:50", light_samples=65536, spp=4))
    assert text == (
        "out of memory; try fewer --frames, fewer --light-samples, or a smaller --memory or --size"
    )


@pytest.mark.parametrize("frames", ["-1:1:3", "-2.5:-1e-3:2"])
def test_negative_frame_times_are_legal(tmp_path, frames):
    scene = write(tmp_path / "s.scd", SCENE.format(more="(I m s (T {t} 0 -6))"))
    done = run(scene, tmp_path / "o_{frame}.npy", "--frames", frames, "--size", "8x8", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    count = int(frames.rsplit(":", 1)[1])
    assert sorted(p.name for p in tmp_path.glob("o_*.npy")) == [
        f"o_{i:04d}.npy" for i in range(count)
    ]
    done = run(scene, tmp_path / "t.npy", "--time", "-1e-3", "--size", "8x8", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr


# --------------------------------------------------------------------------------------
# 4. Frames, the cluster and the outputs: the same checks as one image, before any work


@pytest.mark.parametrize("mode", [("--frames", "0:1:2"), ("--scheduler", "local")])
def test_a_fifo_or_a_device_as_the_scene_is_refused_in_every_mode(tmp_path, mode):
    fifo = tmp_path / "pipe.scd"
    os.mkfifo(fifo)
    out = tmp_path / ("o_{frame}.png" if mode[0] == "--frames" else "o.png")
    done = run(fifo, out, *mode, "--size", "8x8", "--quiet", timeout=60)
    assert_error(done, has=f"cannot read scene file '{fifo}': it is a named pipe (FIFO)")
    if Path("/dev/zero").exists():
        done = run("/dev/zero", out, *mode, "--size", "8x8", "--quiet", timeout=60)
        assert_error(done, has="cannot read scene file '/dev/zero': it is a character device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.scd"]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("o_{frame:c}.png", "it gives the name 'o_\\x00.png', which is not a file name"),
        ("o_{frame:>999999999}.png", "is wider than the 255 bytes a file name may have"),
        ("o_%0999999999d.png", "is wider than the 255 bytes a file name may have"),
        ("o_{frame:s}.png", "bad frame field in 'o_{frame:s}.png'"),
        ("x" * 250 + "{frame:08d}.png", "gives names of more than 255 bytes"),
    ],
)
def test_frame_fields_that_give_no_file_name_are_refused(tmp_path, name, message):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = run(scene, tmp_path / name, "--frames", "0:1:2", "--size", "8x8", "--quiet")
    assert_error(done, starts="raytracer: bad frame field in", has=message)
    assert len(done.stderr) < 400
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


def test_output_names_up_to_255_bytes_are_written_and_longer_ones_refused(tmp_path):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    for length in (241, 255):
        name = "n" * (length - 4) + ".png"
        done = run(scene, tmp_path / name, "--size", "8x8", "--quiet")
        assert done.returncode == 0 and done.stderr == "", done.stderr
        assert (tmp_path / name).is_file()
    frames = "f" * 247 + "{frame}.png"  # 255 bytes once filled in
    done = run(scene, tmp_path / frames, "--frames", "0:1:2", "--size", "8x8", "--quiet")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    done = run(scene, tmp_path / ("n" * 252 + ".png"), "--size", "8x8", "--quiet")
    assert_error(done, has="its name is 256 bytes long, and a file name may have at most 255")
    assert len(done.stderr) < 400 and leftovers(tmp_path) == []


def test_a_huge_file_name_in_a_library_is_shortened_in_the_message(tmp_path):
    write(tmp_path / "m.mtl", "newmtl a\nmap_Kd " + "n" * 2_000_000 + ".png\n")
    scene = write(tmp_path / "s.scd", '(Mtllib "m.mtl")\n' + SCENE.format(more=""))
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet")
    assert_error(done, starts=f"{tmp_path / 'm.mtl'}:2:8: texture name 'nnn")
    assert "(2,000,004 characters)" in done.stderr and len(done.stderr) < 500


@pytest.mark.parametrize(
    ("out", "extra", "message"),
    [
        ("o.jpg", ("--size", "65501x2"), "a JPEG image is at most 65,500 pixels wide and tall"),
        ("o_{frame}.jpg", ("--size", "2x70000", "--frames", "0:1:2"), "a JPEG image is at most"),
        ("o.gif", ("--size", "70000x2", "--frames", "0:1:2"), "a GIF image is at most 65,535"),
        ("o.gif", ("--fps", "500", "--frames", "0:1:2"), "at most 100 frames a second"),
        ("o.gif", ("--size", "4000x4000", "--frames", "0:1:100000"), "fewer --frames"),
    ],
)
def test_what_an_encoder_cannot_hold_is_refused_before_rendering(tmp_path, out, extra, message):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = run(scene, tmp_path / out, "--quiet", *extra, timeout=60)
    assert_error(done, starts="raytracer: cannot write", has=message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


def test_a_gif_at_the_fastest_rate_plays_every_frame(tmp_path):
    scene = write(tmp_path / "s.scd", SCENE.format(more="(I m s (T {6 * t - 3} 0 -6))"))
    done = run(scene, tmp_path / "o.gif", "--frames", "0:1:3", "--fps", "100", "--size", "16x16")
    assert done.returncode == 0, done.stderr
    with Image.open(tmp_path / "o.gif") as gif:
        assert gif.n_frames == 3 and gif.info["duration"] == 10


@pytest.mark.parametrize("mode", [(), ("--scheduler", "local", "--workers", "1")])
def test_a_frame_that_would_overwrite_a_texture_is_refused_before_rendering(tmp_path, mode):
    if mode:
        pytest.importorskip("distributed")
    Image.new("RGB", (4, 4), (200, 100, 50)).save(tmp_path / "t_0001.png")
    before = (tmp_path / "t_0001.png").read_bytes()
    scene = textured_scene(tmp_path, "t_0001.png")
    args = ("--frames", "0:1:3", "--size", "8x8", "--quiet", *mode)
    done = run(scene, tmp_path / "t_{frame}.png", *args)
    assert_error(done, has="frame 1 '")
    assert "is a file the scene reads" in done.stderr
    assert (tmp_path / "t_0001.png").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd", "t_0001.png"]


@pytest.mark.parametrize("obstacle", ["folder", "dangling", "same"])
def test_every_frame_path_is_checked_before_the_first_frame_renders(tmp_path, obstacle):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    third = tmp_path / "o_0002.png"
    if obstacle == "folder":
        third.mkdir()
        message = "cannot write frame 2"
    elif obstacle == "dangling":
        third.symlink_to(tmp_path / "missing" / "x.png")
        message = "cannot write frame 2"
    else:
        third.symlink_to(tmp_path / "o_0000.png")
        message = "frame 2 '"
    done = run(scene, tmp_path / "o_{frame}.png", "--frames", "0:1:3", "--size", "8x8", "--quiet")
    assert_error(done, starts=f"raytracer: {message}")
    assert not (tmp_path / "o_0000.png").exists() and not (tmp_path / "o_0001.png").exists()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("mode", [(), ("--scheduler", "local")])
@pytest.mark.parametrize("name", ["o_{frame}.png", "o.gif"])
def test_one_image_is_named_by_one_rule_in_every_mode(tmp_path, mode, name):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = run(scene, tmp_path / name, *mode, "--size", "8x8", "--quiet")
    assert_error(done, has="without --frames there is one image: give --frames A:B:N")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


def test_safe_mode_estimates_the_work_of_all_frames_before_starting(tmp_path):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    args = ("--safe", "--frames", "0:1:1000", "--size", "2048x2048", "--spp", "16", "--quiet")
    done = run(scene, tmp_path / "o_{frame}.png", *args)
    assert_error(done, status=2, has="--safe allows at most 1,073,741,824 camera samples in all")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


# --------------------------------------------------------------------------------------
# 5. The Dask handshake: bounded, and garbage is "not a Dask scheduler" (loopback only)


@pytest.fixture
def server():
    """``server(answer)``: a loopback TCP server whose connections get ``answer(conn)``."""
    import socket
    import threading

    servers = []

    def start(answer):
        listener = socket.create_server(("127.0.0.1", 0))
        servers.append(listener)

        def serve():
            while True:
                try:
                    conn, _ = listener.accept()
                except OSError:
                    return
                threading.Thread(target=answer, args=(conn,), daemon=True).start()

        threading.Thread(target=serve, daemon=True).start()
        return listener.getsockname()[1]

    yield start
    for listener in servers:
        listener.close()


def _silent(conn):
    time.sleep(30)
    conn.close()


def _http(conn):
    conn.recv(1024)
    conn.sendall(b"HTTP/1.0 400 Bad Request\r\nContent-Type: text/html\r\n\r\n<html></html>")
    conn.close()


def _bytes(conn):
    try:
        conn.sendall(b"\xff" * 100_000)
    except OSError:
        pass
    conn.close()


@pytest.mark.parametrize(
    ("answer", "message"),
    [
        (_silent, "accepted the connection but did not answer as a Dask scheduler within 2 s"),
        (_http, "is not a Dask scheduler: it answered b'HTTP/1.0'"),
        (_bytes, "is not a Dask scheduler: it answered b'\\xff\\xff"),
    ],
)
def test_a_server_that_is_not_a_dask_scheduler_is_told_apart_in_time(server, answer, message):
    pytest.importorskip("distributed")
    from raytracer.jobs.cluster import ClusterError, connect

    port = server(answer)
    started = time.monotonic()
    with pytest.raises(ClusterError) as info:
        with connect(f"tcp://127.0.0.1:{port}", timeout=2):
            pass
    assert time.monotonic() - started < 5
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("inproc://127.0.0.1/1/2", "'inproc' is not a network address"),
        ("ucx://127.0.0.1:8786", "'ucx' is not a network address"),
        ("tcp://127.0.0.1:99999", "the port must be a number from 1 to 65535"),
        ("tcp://127.0.0.1:0", "the port must be a number from 1 to 65535"),
        ("127.0.0.1:http", "the port must be a number from 1 to 65535"),
        ("tcp://", "it is not of the form HOST:PORT"),
    ],
)
def test_malformed_scheduler_addresses_fail_at_once_in_one_line(tmp_path, address, message):
    pytest.importorskip("distributed")
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    started = time.monotonic()
    done = run(scene, tmp_path / "o.png", "--scheduler", address, "--size", "8x8", "--quiet")
    assert time.monotonic() - started < 30  # no 10 s wait: (the imports take some)
    assert_error(done, starts="raytracer: cannot use the Dask scheduler address", has=message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


def test_the_cli_says_not_a_dask_scheduler_for_an_http_server(tmp_path, server):
    pytest.importorskip("distributed")
    port = server(_http)
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = run(scene, tmp_path / "o.png", "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet")
    assert_error(done, starts=f"raytracer: tcp://127.0.0.1:{port} is not a Dask scheduler")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]


# --------------------------------------------------------------------------------------
# Signals during --scheduler local: at start-up (the cluster half started) and while
# rendering, one line, 130 or 143, nothing written, no process left


@pytest.mark.slow
@pytest.mark.cluster
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [2.0, 6.0, 12.0])
def test_a_signal_stops_a_local_cluster_render_cleanly(tmp_path, signum, delay):
    pytest.importorskip("distributed")
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous render")
    args = ("--size", "1600x1600", "--spp", "16", "--depth", "6", "--workers", "2", "--quiet")
    proc = subprocess.Popen(
        [sys.executable, "-m", "raytracer", scene, out, *args, "--scheduler", "local"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    family = children_of(proc.pid)
    family |= {grandchild for child in family for grandchild in children_of(child)}
    proc.send_signal(signum)
    try:
        _, stderr = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 128 + signum, stderr
    assert stderr == "raytracer: interrupted; no image written\n", stderr
    assert out.read_bytes() == b"the previous render" and leftovers(tmp_path) == []
    deadline = time.monotonic() + 10  # the workers' own shutdown, after the parent's
    while alive(family) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert alive(family) == set()


# --------------------------------------------------------------------------------------
# The study: the same checks, limits and signal handling as the renderer


def study(*args, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """``python -m raytracer.study ARGS`` in at most 3 GB of address space."""
    return subprocess.run(
        [sys.executable, "-m", "raytracer.study", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        preexec_fn=_limit_memory,
    )


@pytest.mark.parametrize(
    ("extra", "status", "message"),
    [
        (("--size", "100000x100000"), 2, "argument --size: a 100000x100000 image needs 224 GiB"),
        (("--size", f"{10**30}x2"), 2, "argument --size: expected sides of 1 to 1,000,000"),
        (("--repeat", "0"), 2, "argument --repeat: expected 1 to 1,000 renders"),
        # Under the 3 GB limit: one image fits, a study's kept images do not.
        (("--size", "2000x2000"), 1, "settings at 2000x2000 keeps"),
    ],
)
def test_the_study_checks_its_size_before_any_render(tmp_path, extra, status, message):
    scene = write(tmp_path / "s.scd", SCENE.format(more=""))
    done = study(scene, "--out", tmp_path / "st", "--quiet", *extra, timeout=60)
    assert_error(done, status=status, has=message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.scd"]  # no folder left behind


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [0.2, 3.0])
def test_a_signal_stops_the_study_in_one_line(tmp_path, signum, delay):
    scene = write(tmp_path / "slow.scd", SLOW_SCENE)
    proc = subprocess.Popen(
        [sys.executable, "-m", "raytracer.study", scene, "--out", tmp_path / "st", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, stderr
    assert stderr.count("\n") == 1 and "interrupted" in stderr, stderr
    assert_clean(stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slow.scd"]


def test_a_megabyte_token_in_a_library_is_shortened_in_its_warning(tmp_path):
    write(tmp_path / "m.mtl", "newmtl a\n" + "k" * 1_000_000 + " 1 2 3\n")
    scene = write(tmp_path / "s.scd", '(Mtllib "m.mtl")\n' + SCENE.format(more=""))
    done = run(scene, tmp_path / "o.png", "--size", "8x8", "--quiet")
    assert done.returncode == 0, done.stderr
    assert done.stderr.startswith(f"{tmp_path / 'm.mtl'}:2:1: warning: unknown MTL key 'kkk")
    assert "(1,000,003 characters)" in done.stderr and len(done.stderr) < 500


def test_textures_are_kept_in_their_8_bits_and_read_as_the_same_floats(tmp_path):
    data = np.random.default_rng(4).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    Image.fromarray(data).save(tmp_path / "t.png")
    where = Location("s.scd", 1, 1)
    material = type("M", (), {"texture": tmp_path / "t.png", "texture_where": where})()
    table = textures.table([material])
    assert table.images[0].dtype == np.uint8
    floats = textures.load_image(tmp_path / "t.png")
    u, v = np.random.default_rng(5).random((2, 200)) * 3 - 1
    np.testing.assert_array_equal(
        textures.bilinear(table.images[0], u, v), textures.bilinear(floats, u, v)
    )
    np.testing.assert_array_equal(table.mean(0), floats.reshape(-1, 3).mean(axis=0))


@pytest.mark.cluster
@pytest.mark.slow
def test_frames_of_a_large_texture_on_a_local_cluster_fit_in_3_gb(tmp_path):
    pytest.importorskip("distributed")
    Image.new("RGB", (5000, 6000), (200, 100, 50)).save(tmp_path / "t.png")
    scene = write(
        tmp_path / "s.scd",
        SCENE.format(more="(I m s (T {t} 0 -6))").replace(
            "(Material m ", '(Material m (texture "t.png") '
        ),
    )
    args = ("--frames", "0:1:3", "--size", "16x16", "--workers", "2", "--quiet")
    done = run(scene, tmp_path / "o_{frame}.png", *args, "--scheduler", "local", timeout=240)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert sorted(p.name for p in tmp_path.glob("o_*.png")) == [f"o_{i:04d}.png" for i in range(3)]

"""Animations (issue 17): frame times, output names, writers, failures that leave nothing.

Every frame must be bit-identical to the single image ``--time t`` renders at its time.
The images are tiny (16x16 or smaller, 1 spp): these tests check plumbing, not pictures.
"""

import os
import re
import sys

import numpy as np
import pytest

import raytracer
from raytracer.cli.main import main
from raytracer.io.animations import Output, check_output, write_frames
from raytracer.io.framenames import frame_name
from raytracer.jobs.frames import (
    FrameError,
    FrameRange,
    frame_times,
    iter_frames,
    render_frames,
)

# A ball that moves right as t grows, lit from the front.
MOVING = """(Material red (color .9 .2 .2) (ma .3) (ml .7) (ms .3) (msp 20))
(Sphere ball (radius 1) (material red))
(Light amb (type 0) (color .3 .3 .3))
(Light sun (type 1) (color .7 .7 .7))
(Camera eye (l -1) (r 1) (b -1) (t 1) (n 1))
(G world
    (I cam eye)
    (I a amb)
    (I s sun)
    (I b ball (T {2 * t - 1} 0 -4)))
(Render world)
"""

# The same, but its x divides by zero at t = 0.5 (line 10, the '/' at column 21).
DIVIDES = MOVING.replace("(T {2 * t - 1} 0 -4)", "(T {1 / (t - .5)} 0 -4)")

# The same, but flattened to nothing (a singular transform) at t = 0.5: an error only the
# flattener sees, after earlier frames have rendered.
FLATTENS = MOVING.replace("(T {2 * t - 1} 0 -4)", "(S {2 * t - 1} 1 1) (T 0 0 -4)")

SMALL = {"size": (12, 10), "spp": 1, "workers": 1}
CLI_SMALL = ["--size", "12x10", "--spp", "1", "--workers", "1", "--quiet"]


@pytest.fixture
def moving(tmp_path):
    path = tmp_path / "moving.scd"
    path.write_text(MOVING)
    return path


def files_in(folder):
    """Every entry of a folder, hidden ones included, but for scene files."""
    return sorted(p.name for p in folder.iterdir() if p.suffix != ".scd")


# --------------------------------------------------------------------------------------
# Frame times and names


def test_frame_times_are_evenly_spaced_and_include_both_ends():
    assert FrameRange.parse("0:1:5").times().tolist() == [0, 0.25, 0.5, 0.75, 1]
    assert frame_times("2:-2:3").tolist() == [2, 0, -2]
    assert frame_times("3:3:1").tolist() == [3]
    assert frame_times([0.1, 0.7]).tolist() == [0.1, 0.7]
    # 48 frames over one second: the last is exactly B, the others A + i (B - A) / 47.
    times = frame_times("0:1:48")
    assert times[-1] == 1.0 and times[1] == pytest.approx(1 / 47, rel=1e-15)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0:1", "expected A:B:N"),
        ("0:x:3", "numbers for the times"),
        ("0:1:2.5", "whole number of frames"),
        ("0:1:0", "at least 1"),
        ("0:inf:3", "finite"),
    ],
)
def test_bad_frame_ranges_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        FrameRange.parse(text)


def test_frame_names():
    assert frame_name("out_{frame}.png", 3) == "out_0003.png"
    assert frame_name("out_{frame:02d}.png", 3) == "out_03.png"
    assert frame_name("out_%04d.png", 12) == "out_0012.png"
    assert frame_name("out_%d.png", 12) == "out_12.png"
    assert frame_name("out_{frame}.png", 12345) == "out_12345.png"


def test_the_output_kind_follows_the_name(tmp_path):
    assert check_output(tmp_path / "f_{frame}.png", 3).kind == "frames"
    assert check_output(tmp_path / "f_%03d.npy", 3).kind == "frames"
    assert check_output(tmp_path / "a.gif", 3).kind == "gif"
    assert check_output(tmp_path / "one.png", 1).kind == "image"
    names = check_output(tmp_path / "f_{frame:02d}.png", 3).names(3)
    assert [p.name for p in names] == ["f_00.png", "f_01.png", "f_02.png"]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("one.png", "holds one image but there are 12 frames"),
        ("f_{frame}.bmp", "cannot tell the image format"),
        ("f_{frame:q}.png", "bad frame field"),
        ("f_{frame:.0e}.png", "the same name"),  # 10 and 11 are both 1e+01
        ("no/such/f_{frame}.png", "does not exist"),
        ("{frame}/f.png", "must be in the file name"),
    ],
)
def test_bad_outputs_are_refused_before_rendering(tmp_path, name, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        check_output(tmp_path / name, 12)


def test_an_mp4_needs_an_even_size(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    with pytest.raises(ValueError, match="even width and height, got 13x10"):
        check_output(tmp_path / "a.mp4", 3, size=(13, 10))


def test_an_mp4_without_the_video_extra_names_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # None: ImportError
    with pytest.raises(ModuleNotFoundError, match=r"raytracer\[video\]"):
        check_output(tmp_path / "a.mp4", 3)


# --------------------------------------------------------------------------------------
# Frames are the images of their times


def test_every_frame_is_bit_identical_to_the_render_of_its_time(moving):
    frames = list(iter_frames(moving, "0:1:3", **SMALL))
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.time for f in frames] == [0.0, 0.5, 1.0]
    for frame in frames:
        alone = raytracer.render(raytracer.load_scene(moving, time=frame.time), **SMALL)
        assert np.array_equal(frame.image, alone)
        assert frame.stats.rays["camera"] == 12 * 10
    assert not np.array_equal(frames[0].image, frames[2].image)  # it does move


def test_frames_do_not_depend_on_the_workers(moving):
    one = list(render_frames(moving, "0:1:2", size=(48, 48), spp=4, workers=1))
    two = list(render_frames(moving, "0:1:2", size=(48, 48), spp=4, workers=2))
    assert all(np.array_equal(a, b) for a, b in zip(one, two, strict=True))


def test_cli_frames_equal_single_time_renders(moving, tmp_path):
    out = tmp_path / "f_{frame}.npy"
    assert main([str(moving), str(out), "--frames", "0:1:3", *CLI_SMALL]) == 0
    assert files_in(tmp_path) == ["f_0000.npy", "f_0001.npy", "f_0002.npy"]
    for i, t in enumerate(frame_times("0:1:3")):
        single = tmp_path / f"t{i}.npy"
        assert main([str(moving), str(single), "--time", repr(float(t)), *CLI_SMALL]) == 0
        assert np.array_equal(np.load(tmp_path / f"f_{i:04d}.npy"), np.load(single))


def test_a_function_of_time_can_stand_for_the_scene(moving):
    def scene_at(t):
        return raytracer.load_scene(moving, time=t)

    (image,) = render_frames(scene_at, [0.25], **SMALL)
    assert np.array_equal(image, raytracer.render(scene_at(0.25), **SMALL))


# --------------------------------------------------------------------------------------
# Writers


def test_numbered_png_frames_are_written(moving, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "frame_%03d.png"
    assert main([str(moving), str(out), "--frames", "0:1:4", *CLI_SMALL]) == 0
    assert files_in(tmp_path) == [f"frame_{i:03d}.png" for i in range(4)]
    first = iio.imread(tmp_path / "frame_000.png")
    assert first.shape == (10, 12, 3) and first.dtype == np.uint8


def test_a_gif_holds_every_frame(moving, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "moving.gif"
    assert main([str(moving), str(out), "--frames", "0:1:5", "--fps", "10", *CLI_SMALL]) == 0
    assert files_in(tmp_path) == ["moving.gif"]
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (5, 10, 12)
    assert iio.immeta(out, index=0)["duration"] == 100  # ms: 10 fps
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def test_an_mp4_holds_every_frame(moving, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "moving.mp4"
    args = [str(moving), str(out), "--frames", "0:1:6", "--fps", "12", *CLI_SMALL]
    args[args.index("12x10")] = "16x8"
    assert main(args) == 0
    assert files_in(tmp_path) == ["moving.mp4"]
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 (ISO base media) file
    # (imageio_ffmpeg.read_frames would leave pipes open: count with ffmpeg instead.)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert (frames, seconds) == (6, pytest.approx(0.5, abs=0.05))


def test_one_frame_to_one_image(moving, tmp_path):
    out = tmp_path / "still.npy"
    assert main([str(moving), str(out), "--frames", "0.5:0.5:1", *CLI_SMALL]) == 0
    alone = raytracer.render(raytracer.load_scene(moving, time=0.5), **SMALL)
    assert np.array_equal(np.load(out), alone.astype(np.float32))


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --------------------------------------------------------------------------------------
# Failures leave nothing behind


def test_a_failing_expression_is_reported_with_its_frame_and_time(tmp_path, capsys):
    bad = tmp_path / "divides.scd"
    bad.write_text(DIVIDES)
    out = tmp_path / "f_{frame}.png"
    assert main([str(bad), str(out), "--frames", "0:1:3", *CLI_SMALL]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"{bad}:10:21: division by zero (frame 1 of 3, at t = 0.5)"
    assert files_in(tmp_path) == []


def test_a_failing_expression_fails_before_any_frame_renders(tmp_path, monkeypatch):
    bad = tmp_path / "divides.scd"
    bad.write_text(DIVIDES)
    rendered = []

    # A reader that counts the frames it reads: the check reads only the failing one.
    def load(path, time):
        rendered.append(time)
        return raytracer.load_scene(path, time=time)

    with pytest.raises(FrameError) as info:
        list(iter_frames(bad, "0:1:3", load=load, **SMALL))
    assert rendered == [0.5]
    assert (info.value.frame, info.value.time, info.value.where.line) == (1, 0.5, 10)


@pytest.mark.parametrize("name", ["f_{frame}.png", "a.gif", "a.mp4"])
def test_a_frame_that_fails_after_others_rendered_leaves_nothing(tmp_path, capsys, name):
    if name.endswith(".mp4"):
        pytest.importorskip("imageio_ffmpeg")
    bad = tmp_path / "flattens.scd"
    bad.write_text(FLATTENS)
    (tmp_path / "a.gif").write_bytes(b"an older animation")  # must stay as it was
    args = [str(bad), str(tmp_path / name), "--frames", "0:1:3", *CLI_SMALL]
    args[args.index("12x10")] = "12x12"
    assert main(args) == 1
    err = capsys.readouterr().err
    assert f"{bad}:" in err and "(frame 1 of 3, at t = 0.5)" in err
    assert files_in(tmp_path) == ["a.gif"]
    assert (tmp_path / "a.gif").read_bytes() == b"an older animation"


@pytest.mark.parametrize("kind", ["frames", "gif", "mp4", "image"])
def test_an_interrupted_write_leaves_nothing(moving, tmp_path, kind):
    if kind == "mp4":
        pytest.importorskip("imageio_ffmpeg")
    name = {"frames": "f_{frame}.png", "gif": "a.gif", "mp4": "a.mp4", "image": "a.png"}[kind]
    output = Output(tmp_path / name, kind)

    def interrupted():
        yield from iter_frames(moving, [0.0, 0.5], size=(16, 16), spp=1, workers=1)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_frames(output, interrupted())
    assert files_in(tmp_path) == []


def test_a_cluster_without_the_extra_names_it(moving, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # None: ImportError
    args = [str(moving), str(tmp_path / "f_{frame}.png"), "--frames", "0:1:2", *CLI_SMALL]
    assert main([*args, "--scheduler", "local"]) == 1
    err = capsys.readouterr().err
    assert "needs dask.distributed" in err and "pip install 'raytracer[cluster]'" in err
    assert files_in(tmp_path) == []

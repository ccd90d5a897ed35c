"""Rendering on Dask (issue 17): bit-identical to the local render, and robust to faults.

One ``LocalCluster`` of two worker processes (one thread each) serves the module. Images
are small, but have several tiles per frame, so that tiles of a frame land on different
workers. Skipped without dask.distributed (the ``cluster`` extra).
"""

import os
import signal
import socket
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import raytracer  # noqa: E402
from raytracer.cli.main import main  # noqa: E402
from raytracer.core.settings import RenderSettings  # noqa: E402
from raytracer.jobs.cluster import ClusterError, connect, shipped_bytes  # noqa: E402
from raytracer.jobs.frames import iter_frames, render_frames  # noqa: E402
from raytracer.jobs.render import prepare_job, tile_grid  # noqa: E402
from tests.helpers import SCENES  # noqa: E402

pytestmark = pytest.mark.cluster

# 48x40 at 9 spp: 17,280 sample rays, two tiles a frame.
SETTINGS = {"size": (48, 40), "spp": 9, "workers": 2}
# An area light, jittered: the samples' offsets are keyed by their place in the image.
JITTERED = {
    "size": (40, 32),
    "spp": 16,
    "workers": 2,
    "jitter": True,
    "seed": 3,
    "light_samples": 4,
}


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


@pytest.fixture(scope="module")
def orbit():
    return SCENES / "orbit.scd"


def test_the_frames_have_several_tiles():
    assert len(tile_grid(RenderSettings(**SETTINGS))) == 2
    assert len(tile_grid(RenderSettings(**JITTERED))) == 2


def test_frames_on_the_cluster_are_bit_identical_to_the_local_render(client, orbit):
    here = list(render_frames(orbit, "0:1:4", **{**SETTINGS, "workers": 1}))
    there = list(iter_frames(orbit, "0:1:4", scheduler=client, **SETTINGS))
    assert [f.index for f in there] == [0, 1, 2, 3]
    assert set().union(*(f.workers for f in there)) <= set(client.nthreads())
    for local, frame in zip(here, there, strict=True):
        assert np.array_equal(local, frame.image)
    assert there[0].stats.rays["camera"] == 48 * 40 * 9


def test_jittered_area_lights_are_bit_identical_too(client):
    panel = SCENES / "panel.scd"
    here = raytracer.render(panel, **{**JITTERED, "workers": 1})
    (there,) = render_frames(panel, [0.0], scheduler=client, **JITTERED)
    assert np.array_equal(here, there)


def test_a_worker_with_two_threads_gives_each_its_own_copy(orbit):
    """Threads share a worker's memory; the BVH's light-buffer caches are not thread-safe."""
    here = list(render_frames(orbit, "0:1:3", **{**SETTINGS, "workers": 1}))
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as threaded,
    ):
        there = list(render_frames(orbit, "0:1:3", scheduler=threaded, **SETTINGS))
    assert all(np.array_equal(a, b) for a, b in zip(here, there, strict=True))


def test_a_killed_worker_costs_only_its_tasks(client, orbit):
    here = list(render_frames(orbit, "0:1:6", **{**SETTINGS, "workers": 1}))
    before = client.run(os.getpid)
    frames = iter_frames(orbit, "0:1:6", scheduler=client, **SETTINGS)
    images = [next(frames).image]
    # Tiles of later frames are queued on both workers: kill one of them outright.
    victim = sorted(before.values())[0]
    os.kill(victim, signal.SIGKILL)
    images += [frame.image for frame in frames]
    assert all(np.array_equal(a, b) for a, b in zip(here, images, strict=True))
    client.wait_for_workers(2, timeout=30)  # the nanny restarts it, for the next tests
    assert victim not in client.run(os.getpid).values()


def test_an_interrupt_cancels_the_tasks(client, orbit):
    frames = iter_frames(orbit, "0:1:8", scheduler=client, **SETTINGS)
    next(frames)
    with pytest.raises(KeyboardInterrupt):
        frames.throw(KeyboardInterrupt)  # Ctrl-C while the frame is being written

    def ours(dask_scheduler):
        return [key for key in dask_scheduler.tasks if str(key).startswith("raytracer-tile")]

    deadline = time.monotonic() + 10
    while client.run_on_scheduler(ours) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert client.run_on_scheduler(ours) == []


def test_a_scheduler_that_cannot_be_reached_is_an_error_within_the_timeout():
    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    with pytest.raises(
        ClusterError, match=rf"cannot reach a Dask scheduler at .*:{port} within 1 s"
    ):
        with connect(f"tcp://127.0.0.1:{port}", timeout=1):
            pass
    assert time.monotonic() - start < 10


def test_cli_on_a_local_cluster_of_another_shape(orbit, tmp_path):
    """``--scheduler local --workers 1``: one worker, and the same bytes as the pool of two."""
    args = ["--frames", "0:1:3", "--size", "48x40", "--spp", "9", "--quiet"]
    pool, dask = tmp_path / "pool_{frame}.npy", tmp_path / "dask_{frame}.npy"
    assert main([str(orbit), str(pool), *args, "--workers", "2"]) == 0
    assert main([str(orbit), str(dask), *args, "--workers", "1", "--scheduler", "local"]) == 0
    for i in range(3):
        a, b = np.load(tmp_path / f"pool_{i:04d}.npy"), np.load(tmp_path / f"dask_{i:04d}.npy")
        assert np.array_equal(a, b)


def test_what_is_shipped_to_each_worker_is_small(orbit):
    job = prepare_job(raytracer.flatten(raytracer.load_scene(orbit)), RenderSettings())
    assert 1_000 < shipped_bytes(job) < 100_000


def test_the_study_runs_its_settings_as_tasks(client, tmp_path):
    from raytracer.study import run_study_full, summarize

    mirrors = SCENES / "mirrors.scd"
    study = run_study_full(
        mirrors, quick=True, grid=True, size=(12, 12), scheduler=client, reference={"spp": 4}
    )
    workers = set(client.nthreads())
    assert len(study.rows) == 18  # spp 1/4/16 x depth 0/1/3 x float32/64
    assert {row["worker"] for row in study.rows} <= workers
    assert {row["knob"] for row in study.rows} == {"grid"}
    # The same errors as the study run here: the renders are the same.
    here = run_study_full(mirrors, quick=True, grid=True, size=(12, 12), reference={"spp": 4})
    for a, b in zip(study.rows, here.rows, strict=True):
        assert (a["value"], a["rays"], a["psnr"]) == (b["value"], b["rays"], b["psnr"])
    assert "Grid: every combination of spp 1/4/16 x depth 0/1/3" in summarize(study)

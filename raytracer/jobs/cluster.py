"""Rendering on a Dask cluster: every tile of every frame is a task (``--scheduler``).

The cluster renders exactly what this machine would: a frame's job (the world in
the render's precision, its plan and its BVH, :func:`raytracer.jobs.render.prepare_job`)
is built here and scattered to the cluster once (each worker fetches it once, from a
worker that has it, when its first tile needs it), and each tile of
:func:`raytracer.jobs.render.tile_grid` is a task that calls
:func:`raytracer.jobs.render.render_job_tile`, the function the local pool calls, box
filter included. The tiles are cut from the render settings alone, never from
the cluster's shape, and a tile's pixels depend only on the job and the tile
(jitter is keyed by each sample's place in the image, :mod:`raytracer.core.sampling`),
so the image is bit-identical to the local render for any number of workers,
whichever worker renders which tile, and whatever order they finish in.

Frames are pipelined: while the tiles of one frame run, the next frames' jobs are
scattered and their tiles queued (earlier frames first, by task priority), and
frames are handed back in order.

Faults:

* a worker that dies costs only its tasks: Dask runs them again elsewhere, and
  the job is still on the other workers that fetched it (a new worker fetches it
  from them). If every copy of a job is lost (its only holder died), it is
  scattered again from here and the frame's missing tiles resubmitted;
* a scheduler that cannot be reached, or that has no workers, is a
  :class:`ClusterError` after ``timeout`` seconds (:data:`CONNECT_TIMEOUT`);
* Ctrl-C (or any error) cancels every task of the render before it is raised.

Needs ``dask.distributed``, the optional ``cluster`` extra; without it every entry
point raises a :class:`ClusterError` that says so.
"""

from __future__ import annotations

import logging
import math
import pickle
import queue
import signal
import sys
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import CancelledError
from contextlib import contextmanager
from copy import deepcopy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.core.settings import RenderSettings
from raytracer.core.stats import Stats
from raytracer.integrator.camera import Tile
from raytracer.jobs.cluster_address import ClusterError

#: Seconds to wait for a scheduler to answer, and for it to have a worker.
CONNECT_TIMEOUT = 10.0
#: How often the frame's job may be scattered again after every copy was lost.
MAX_RESCATTERS = 3
#: Most frames in flight at once (each holds its job here and on every worker).
MAX_FRAMES_IN_FLIGHT = 8
#: Most bytes of texture images the frames in flight may hold (one frame at least).
MAX_TEXTURE_BYTES_IN_FLIGHT = 2**30

INSTALL = "pip install 'raytracer[cluster]'"


def require_distributed():
    """The ``distributed`` module; a :class:`ClusterError` naming the extra without it."""
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "rendering on a Dask cluster (--scheduler) needs dask.distributed, the "
            f"'cluster' extra: {INSTALL}"
        ) from None
    return distributed


@contextmanager
def connect(scheduler: Any, *, workers: int = 1, timeout: float | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` for ``scheduler``, closed (with its cluster) on exit.

    Parameters
    ----------
    scheduler : "local", str or distributed.Client
        ``"local"``: start a ``LocalCluster`` of ``workers`` processes with one
        thread each (NumPy code holds the GIL between calls: processes scale,
        threads do not). An address such as ``tcp://host:8786``: connect to that
        scheduler. A ``Client``: use it as it is (it is not closed on exit).
    workers : int
        Processes of a local cluster.
    timeout : float or None
        Seconds to wait for the scheduler and for a first worker
        (default :data:`CONNECT_TIMEOUT`).

    Raises
    ------
    ClusterError
        Without dask.distributed, or when the scheduler does not answer or has no
        worker within ``timeout``.
    """
    distributed = require_distributed()
    timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    cluster = None
    address = str(scheduler)
    if address == "local":
        with signals_deferred():
            cluster = distributed.LocalCluster(
                n_workers=int(workers),
                threads_per_worker=1,
                processes=True,
                # Any free port: the default, 8787, may be taken by another cluster here.
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )
            client = distributed.Client(cluster, timeout=timeout)
    else:
        # The address's form and a bounded handshake first (raytracer/jobs/cluster_address.py):
        # Dask's client may wait forever on a silent server, or allocate what garbage asks.
        from raytracer.jobs.cluster_address import AddressError, parse_address, probe

        try:
            parsed = parse_address(address)
        except AddressError as error:
            raise ClusterError(str(error)) from None
        started = time.monotonic()
        if parsed.scheme == "tcp":
            probe(parsed, timeout)
        left = max(1.0, timeout - (time.monotonic() - started))
        try:
            client = distributed.Client(parsed.url, timeout=left)
        except Exception as error:  # OSError, or garbage from a server that is not Dask
            raise ClusterError(
                f"cannot reach a Dask scheduler at {address} within {timeout:g} s "
                f"({type(error).__name__}: {error}); start one with 'dask scheduler' and "
                "workers with 'dask worker ADDRESS' (docs/cluster.md)"
            ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise ClusterError(
                f"the Dask scheduler at {address} has no workers after {timeout:g} s; start "
                f"some with 'dask worker {client.scheduler.address}' (docs/cluster.md)"
            ) from None
        yield client
    finally:
        with signals_deferred():  # a second Ctrl-C must not stop the workers' shutdown
            # A local scheduler logs, with a traceback, each message it can no longer
            # send to the client it is closing with: noise at the end of a stopped run.
            quiet = cluster is not None and sys.exc_info()[0] is not None
            if quiet:
                logging.disable(logging.CRITICAL)
            try:
                client.close()
                if cluster is not None:
                    cluster.close()
            finally:
                if quiet:
                    logging.disable(logging.NOTSET)


@contextmanager
def signals_deferred():
    """Hold SIGINT, SIGTERM and SIGALRM while a local cluster starts or stops; then act on them.

    Dask's ``LocalCluster`` cannot be stopped half-started (a signal raised inside
    it ends in Dask's own ``AssertionError: Status.init`` and can leave a worker
    behind), so a signal that comes meanwhile is kept and raised again, to this
    process's own handler, once the block is done. SIGINT is also blocked, not
    just caught: the worker processes started meanwhile inherit the blocked
    mask, so a Ctrl-C in a terminal (which reaches the whole process group)
    leaves them to this process, which cancels the tasks and closes the cluster.
    SIGTERM keeps its default in them (a caught signal is reset when a process
    is started), so that Dask can still stop them.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def defer(signum: int, frame) -> None:
        caught.append(signum)

    wanted = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)
    previous = {s: signal.getsignal(s) for s in wanted}
    for s in wanted:
        if previous[s] is not signal.SIG_IGN:
            signal.signal(s, defer)
    masked = hasattr(signal, "pthread_sigmask")
    if masked:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if masked:  # a SIGINT that came meanwhile reaches defer() here
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
    if caught:
        signal.raise_signal(caught[0])  # now to the handler it was meant for


def scatter(client, data: Any, *, attempts: int = 5, timeout: float | None = None):
    """Put ``data`` on the cluster once; its future, the handle tasks take it by.

    It goes to one worker; every other worker fetches it from a worker that has
    it when its first task needs it (Dask's peer-to-peer transfer), so each worker
    receives it once. Not ``broadcast=True``: the scheduler's broadcast stalls for
    its connect timeout (30 s) when a worker dies while it runs. A scatter that
    fails while workers come and go is tried again, up to ``attempts`` times.
    """
    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    for attempt in range(attempts):
        try:
            [future] = client.scatter([data], hash=False, timeout=timeout)
            return future
        except Exception as error:  # KeyError, TimeoutError, CommClosedError, ...
            if attempt + 1 == attempts:
                raise ClusterError(
                    f"cannot send the scene to the cluster's workers ({attempts} attempts; "
                    f"{type(error).__name__}: {error})"
                ) from error
            time.sleep(0.1 * (attempt + 1))
    raise AssertionError("unreachable")


def shipped_bytes(job: Any) -> int:
    """Bytes of ``job`` as pickled for the wire (protocol 5): what each worker receives.

    Examples
    --------
    >>> shipped_bytes(b"x" * 1000) > 1000
    True
    """
    return len(pickle.dumps(job, protocol=5))


# --------------------------------------------------------------------------------------
# Tasks (they run on the workers)

# Per-thread copies of a job, for workers with more than one thread: the light-buffer
# caches inside an aggregate are filled while tiles render, and are not thread-safe.
_thread = threading.local()


def _own_copy(job):
    """``job`` itself on a one-thread worker; else this thread's private copy of it."""
    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        threads = 1
    if threads <= 1:
        return job
    copies = getattr(_thread, "copies", None)
    if copies is None:
        copies = _thread.copies = OrderedDict()
    key = id(job)
    if key not in copies or copies[key][0] is not job:
        # Keep the original too, so that its id is not reused while the copy lives.
        copies[key] = (job, deepcopy(job))
        while len(copies) > 2:
            copies.popitem(last=False)
    return copies[key][1]


def worker_address() -> str:
    """The address of the Dask worker running this task, or "local" outside one."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def render_tile_task(job, tile: Tile) -> tuple[NDArray, Stats, str]:
    """Render one tile of a scattered job: its pixels, its stats, the worker's address."""
    from raytracer.jobs.render import render_job_tile

    _, images, stats = render_job_tile(_own_copy(job), tile)
    return images["beauty"], stats, worker_address()


# --------------------------------------------------------------------------------------
# Frames on a cluster


@dataclass
class _InFlight:
    """A frame whose tiles are on the cluster."""

    index: int
    time: float
    job: Any
    job_future: Any
    image: NDArray
    started: float
    stats: Stats
    tiles: dict[str, Tile] = field(default_factory=dict)  # task key -> tile, still to come
    workers: set[str] = field(default_factory=set)
    rescatters: int = 0


class _Frames:
    """The frames of one render on a cluster: a feeder thread ships, the caller collects.

    The feeder reads each frame's scene, builds its job, scatters it and submits
    its tiles, at most ``window`` frames ahead of the one the caller waits for
    (scattering waits on the network; meanwhile the workers render and this
    thread's caller collects). Finished tasks arrive on ``events`` through their
    done-callbacks; the caller assembles the tiles and hands frames back in order.
    """

    def __init__(self, client, world_at, times, settings, tiles, window) -> None:
        self.client, self.world_at, self.times = client, world_at, list(times)
        self.settings, self.tiles = settings, tiles
        self.run = uuid.uuid4().hex[:8]
        self.events: queue.Queue = queue.Queue()
        self.stop = threading.Event()
        self.window = window
        self.slots = threading.Semaphore(window)
        self.lock = threading.Lock()  # guards frames, owner, live
        self.frames: dict[int, _InFlight] = {}
        self.owner: dict[str, _InFlight] = {}  # task key -> its frame, for tasks still wanted
        self.live: dict[str, Any] = {}  # task key -> future, to cancel on the way out
        self.feeder = threading.Thread(target=self._feed, name="raytracer-feeder", daemon=True)

    # The feeder thread

    def _feed(self) -> None:
        from raytracer.jobs.render import prepare_job

        try:
            for index, t in enumerate(self.times):
                while not self.slots.acquire(timeout=0.1):
                    if self.stop.is_set():
                        return
                if self.stop.is_set():
                    return
                started = time.perf_counter()
                stats = Stats()
                job = prepare_job(self.world_at(index, float(t)), self.settings, stats=stats)
                if index == 0:
                    self._fit_window(job)
                job_future = scatter(self.client, job)
                image = np.zeros((self.settings.height, self.settings.width, 3))
                frame = _InFlight(index, float(t), job, job_future, image, started, stats)
                with self.lock:
                    if self.stop.is_set():  # closed while this frame was on its way
                        self._cancel([job_future])
                        return
                    self.frames[index] = frame
                    self._submit(frame, enumerate(self.tiles))
        except BaseException as error:
            if not self.stop.is_set():
                self.events.put(("error", error))

    def _fit_window(self, job) -> None:
        """Fewer frames in flight when each holds large textures (here and on every worker).

        Every frame in flight keeps its job here and on each worker that renders
        it, so the window holds at most :data:`MAX_TEXTURE_BYTES_IN_FLIGHT` of
        texture images (one frame at least): the scene's texture budget then
        holds per process, as for a render on this machine.
        """
        table = getattr(job.world, "textures", None)
        held = sum(image.nbytes for image in table.images) if table is not None else 0
        if not held:
            return
        fits = max(1, MAX_TEXTURE_BYTES_IN_FLIGHT // held)
        for _ in range(max(0, self.window - fits)):
            self.slots.acquire()  # free now: only this first frame holds a slot

    def _submit(self, frame: _InFlight, items) -> None:
        """Queue tiles of a frame as tasks (called with the lock held)."""
        for n, tile in items:
            key = f"raytracer-tile-{self.run}-{frame.index}-{n}-{frame.rescatters}"
            future = self.client.submit(
                render_tile_task,
                frame.job_future,
                tile,
                key=key,
                pure=False,
                priority=-frame.index,  # earlier frames first
            )
            frame.tiles[key] = tile
            self.owner[key] = frame
            self.live[key] = future
            future.add_done_callback(self._done)

    def _done(self, future) -> None:
        # Runs in the client's event-loop thread. After close(), a future that ends
        # (cancelled) is dropped rather than kept alive in the queue.
        if not self.stop.is_set():
            self.events.put(("task", future))

    # The caller's side

    def __iter__(self):
        from raytracer.jobs.render import Frame

        self.feeder.start()
        for index in range(len(self.times)):
            while True:
                with self.lock:
                    frame = self.frames.get(index)
                    if frame is not None and not frame.tiles:
                        del self.frames[index]
                        break
                self._collect()
            frame.job_future.release()
            self.slots.release()
            seconds = time.perf_counter() - frame.started
            workers = tuple(sorted(frame.workers))
            image = frame.image
            if self.settings.mistake is not None:  # as render_full does
                from raytracer.integrator.mistakes import finish

                image = finish(self.settings.mistake, image)
            yield Frame(
                frame.index, frame.time, image, frame.stats, frame.job.plan, seconds, workers
            )

    def _next_event(self):
        # A timeout, so that Ctrl-C is seen promptly on every platform.
        while True:
            try:
                return self.events.get(timeout=0.2)
            except queue.Empty:
                continue

    def _collect(self) -> None:
        """Wait for a task to finish; assemble it and every other one finished meanwhile."""
        events = [self._next_event()]
        while True:
            try:
                events.append(self.events.get_nowait())
            except queue.Empty:
                break
        finished = []
        for kind, item in events:
            if kind == "error":
                raise item
            with self.lock:
                frame = self.owner.pop(item.key, None)
                if frame is None:  # replaced by a resubmission, or cancelled by us
                    continue
                if item.status == "cancelled":  # every copy of its job was lost
                    self._rescatter(frame)
                    continue
                self.live.pop(item.key, None)
                finished.append((item, frame, frame.tiles.pop(item.key)))
        if not finished:
            return
        try:
            # One round trip for all of them; raises a task's error.
            results = self.client.gather([future for future, _, _ in finished])
        except CancelledError:
            # A result was lost with its worker, and its job with it: redo those tiles.
            results = []
            for future, frame, tile in finished:
                if future.status != "cancelled":
                    results.append(future.result())
                    continue
                results.append(None)
                with self.lock:
                    frame.tiles[future.key] = tile
                    self._rescatter(frame)
        for (_, frame, tile), result in zip(finished, results, strict=True):
            if result is None:
                continue
            pixels, stats, worker = result
            frame.image[tile.y0 : tile.y0 + tile.height, tile.x0 : tile.x0 + tile.width] = pixels
            frame.stats.merge(stats)
            frame.workers.add(worker)

    def _rescatter(self, frame: _InFlight) -> None:
        """Ship a frame's job again and resubmit its missing tiles (lock held)."""
        frame.rescatters += 1
        if frame.rescatters > MAX_RESCATTERS:
            raise ClusterError(
                f"frame {frame.index} (t = {frame.time!r}): the cluster lost its data "
                f"{MAX_RESCATTERS + 1} times (are workers dying, e.g. out of memory?)"
            )
        missing = list(frame.tiles.items())
        for key, _ in missing:
            self.owner.pop(key, None)
            self.live.pop(key, None)
        frame.tiles.clear()
        frame.job_future = scatter(self.client, frame.job)
        number = {tile: n for n, tile in enumerate(self.tiles)}
        self._submit(frame, [(number[tile], tile) for _, tile in missing])

    def close(self) -> None:
        """Stop the feeder and cancel every task and job of this render still on the cluster."""
        with self.lock:  # the feeder submits nothing after this
            self.stop.set()
            wanted = [*self.live.values(), *(f.job_future for f in self.frames.values())]
            self.owner.clear()
            self.live.clear()
            self.frames.clear()
        # Finished tasks nobody collected: their futures would keep their results on
        # the cluster for as long as they live.
        while True:
            try:
                kind, item = self.events.get_nowait()
            except queue.Empty:
                break
            if kind == "task":
                wanted.append(item)
        self._cancel(wanted)
        self.feeder.join(timeout=CONNECT_TIMEOUT)

    def _cancel(self, futures) -> None:
        try:
            self.client.cancel(futures, force=True)
        except Exception:  # the client may be gone already; closing it cancels too
            pass


def cluster_frames(
    world_at: Callable[[int, float], Any],
    times: Sequence[float],
    settings: RenderSettings,
    *,
    scheduler: Any,
    timeout: float | None = None,
) -> Iterator[Any]:
    """Render frames on a Dask cluster; yields :class:`raytracer.jobs.frames.Frame` in order.

    Parameters
    ----------
    world_at : callable
        ``world_at(index, time) -> World``, the frame's world (read here).
    times : sequence of float
    settings : RenderSettings
        ``workers`` is the size of a ``"local"`` cluster, and cuts the tiles as
        for the local pool.
    scheduler : "local", str or distributed.Client
        See :func:`connect`.
    timeout : float or None
        See :func:`connect`.
    """
    from raytracer.jobs.render import tile_grid

    require_distributed()
    tiles = tile_grid(settings)
    with connect(scheduler, workers=settings.workers, timeout=timeout) as client:
        threads = max(1, sum(client.nthreads().values()))
        # Enough frames queued that every thread has a tile and one to follow.
        window = min(MAX_FRAMES_IN_FLIGHT, max(3, math.ceil(2 * threads / len(tiles))))
        frames = _Frames(client, world_at, times, settings, tiles, window)
        try:
            yield from frames
        finally:
            # Ctrl-C, an error or an early stop: nothing of this render keeps running.
            frames.close()

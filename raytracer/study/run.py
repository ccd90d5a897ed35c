"""Running a study: render every setting, time it, and make one row per point.

The world is flattened once and not timed. The reference is rendered once; then
every distinct setting of the sweep is rendered ``repeat`` times in this process,
in rounds over all settings, and its median wall and CPU times kept. Each row of
the result holds a setting, its times and ray counts, and its errors
(:func:`raytracer.study.metrics.compare`) against the reference, with the keys of
:data:`COLUMNS`.

On a Dask cluster (``scheduler``), the world is scattered once to every worker
and each setting (the reference too) is one task: its ``repeat`` renders run back
to back on one worker, in that worker's single process, and the row's ``worker``
column names the worker that measured it (``local`` for a study run here).
"""

from __future__ import annotations

import math
import statistics
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.core.stats import RAY_KINDS
from raytracer.jobs.render import as_world, render_full
from raytracer.scene.model import Scene
from raytracer.study.metrics import compare
from raytracer.study.sweep import (
    BASELINE,
    QUICK_REFERENCE,
    REFERENCE,
    SETTING_COLUMNS,
    Setting,
    for_scene,
    grid_label,
    sweep,
)
from raytracer.study.sweep import grid as grid_points
from raytracer.world.model import World

DEFAULT_SIZE = (128, 128)
QUICK_SIZE = (32, 32)
DEFAULT_REPEAT = 3

# The columns of a row, in CSV order.
COLUMNS = (
    "knob",
    "value",
    *SETTING_COLUMNS,
    "seconds",
    "cpu_seconds",
    "rays",
    "camera_rays",
    "shadow_rays",
    "bounce_rays",
    "refraction_rays",
    "rays_per_second",
    "psnr",
    "ssim",
    "max_abs",
    "mean_abs",
    "frac_8bit",
    "worker",
)


@dataclass
class Measurement:
    """A setting rendered ``repeat`` times: its image, median times and ray counts.

    ``cpu_seconds`` is the CPU time of this process alone (not of worker
    processes): on a machine shared with other work it varies less than wall time.
    """

    image: NDArray
    seconds: float
    runs: list[float]
    rays: dict[str, int]
    cpu_seconds: float = math.nan
    cpu_runs: list[float] = field(default_factory=list)
    #: Who measured it: ``"local"`` (this process) or a Dask worker's address.
    worker: str = "local"


def measure(
    world: World,
    setting: Setting,
    *,
    size: tuple[int, int],
    repeat: int = 1,
    workers: int = 1,
) -> Measurement:
    """Render ``setting`` ``repeat`` times in this process.

    Parameters
    ----------
    world : World
        The flattened scene (flattening is not timed).
    setting : Setting
    size : (int, int)
        ``(width, height)``.
    repeat : int
        Renders to take the median wall time of.
    workers : int
        Worker processes per render (1: this process; pool start-up is then timed too).

    Returns
    -------
    Measurement
        ``image (H, W, 3) float64`` of the last render (renders are deterministic),
        the median and every run's seconds, and rays per kind with ``total``.
    """
    settings = setting.render_settings(size=size, workers=workers)
    runs, cpu_runs = [], []
    for _ in range(max(1, repeat)):
        start, cpu = time.perf_counter(), time.process_time()
        result = render_full(world, settings)
        runs.append(time.perf_counter() - start)
        cpu_runs.append(time.process_time() - cpu)
    rays = {kind: int(result.stats.rays.get(kind, 0)) for kind in RAY_KINDS}
    rays["total"] = int(result.stats.total_rays)
    return Measurement(
        result.image,
        statistics.median(runs),
        runs,
        rays,
        statistics.median(cpu_runs),
        cpu_runs,
    )


@dataclass
class Study:
    """A finished study: the rows and what they were measured against.

    Attributes
    ----------
    rows : list of dict
        One per knob and value, with the keys of :data:`COLUMNS`.
    source : str
        The scene's name (its path when it came from a file).
    size : (int, int)
        ``(width, height)`` of every render.
    repeat, workers : int
    quick : bool
    reference : Setting or None
        The reference's setting (None when an image was given).
    reference_seconds : float
        Time of the one reference render (nan when an image was given).
    reference_rays : int
    primitives : dict
        Primitives per kind, ``world.primitive_counts()`` (e.g. ``{"sphere": S,
        "triangle": T}``), to tell whether the default builds a BVH.
    warnings : list of warnings.WarningMessage
        Everything warned while loading and rendering, each distinct one once.
    bvh_difference : dict
        For each BVH value studied, ``(max_abs, frac_8bit)`` of its image against
        the baseline's (BVH default): the BVH must change nothing but time, and
        rounding in the traversal may change the last bits only.
    area_lights : int
        The scene's area lights; with none, the light samples are no knob (and
        every row's ``light_samples`` is None).
    grid : bool
        Every combination of the knobs (:func:`~raytracer.study.sweep.grid`) rather
        than one knob at a time.
    scheduler : str or None
        The Dask scheduler the settings ran on (None: in this process).
    tint_glass : bool
        Every setting and the reference were rendered with tinted glass.
    """

    rows: list[dict]
    source: str
    size: tuple[int, int]
    repeat: int
    workers: int
    quick: bool
    reference: Setting | None
    reference_seconds: float
    reference_rays: int
    primitives: dict[str, int]
    warnings: list[warnings.WarningMessage] = field(default_factory=list)
    bvh_difference: dict[str, tuple[float, float]] = field(default_factory=dict)
    area_lights: int = 0
    grid: bool = False
    scheduler: str | None = None
    tint_glass: bool = False


def run_study(
    scene: Scene | World | str | Path,
    *,
    size: tuple[int, int] | None = None,
    repeat: int | None = None,
    quick: bool = False,
    workers: int = 1,
    reference: Mapping[str, Any] | NDArray | None = None,
    grid: bool = False,
    scheduler: Any = None,
    tint_glass: bool = False,
) -> list[dict]:
    """Render a scene across the accuracy knobs; one row of measurements per setting.

    Parameters
    ----------
    scene : Scene, World, str or Path
        The scene, its flattened world, or a ``.scd`` path.
    size : (int, int) or None
        ``(width, height)``; None: 128x128, or 32x32 with ``quick``.
    repeat : int or None
        Renders per setting, of which the median time is kept; None: 3, or 1 with
        ``quick``.
    quick : bool
        Few settings (spp 1/4/16, depth 0/1/3, both precisions, jitter off/on, BVH
        off/default, light samples 1/4/16) and a cheaper reference (64 spp, depth
        6, 64 light samples).
    workers : int
        Worker processes per render; 1 (the default) keeps every setting on one
        core so that times compare like with like.
    reference : mapping, (H, W, 3) array or None
        None: the converged reference (256 spp, depth 8, 256 light samples,
        float64, regular; 64 spp, depth 6, 64 light samples with ``quick``). A
        mapping overrides fields of it, e.g. ``{"spp": 1024}``. An array is used
        as the reference image itself.
    grid : bool
        Every combination of spp x depth x light samples x precision
        (:func:`~raytracer.study.sweep.grid`) instead of one knob at a time; rows
        then have ``knob`` ``"grid"`` and ``value`` the setting's short label.
    scheduler : None, "local", str or distributed.Client
        Run the settings as tasks on a Dask cluster (:func:`raytracer.jobs.cluster.connect`;
        ``"local"``: a LocalCluster of ``workers`` processes), each on one
        worker, which the ``worker`` column names. None: in this process.
    tint_glass : bool
        Render every setting and the reference with tinted glass
        (:attr:`~raytracer.core.settings.RenderSettings.tint_glass`).

    Returns
    -------
    list of dict
        Rows with the keys of :data:`COLUMNS`: ``knob`` and ``value`` (the knob
        varied and its value), the setting (``spp, depth, dtype, jitter, bvh,
        light_samples``; the light samples are a knob, 1/4/16/64, only where the
        scene has an area light, and None in every row where it has none),
        ``seconds`` (median wall time), ``cpu_seconds`` (median CPU time of this
        process), ``rays`` (total; also ``camera_rays``, ``shadow_rays``,
        ``bounce_rays``, ``refraction_rays``), ``rays_per_second``, and the errors
        of :func:`~raytracer.study.metrics.compare` (``psnr`` is inf where the
        image equals the reference), and ``worker``.

    Warns
    -----
    Whatever loading and rendering warn (e.g. SceneWarning, RenderWarning for
    float32 on a large scene), each distinct warning once, after the study.
    :func:`run_study_full` records them instead.
    """
    study = run_study_full(
        scene,
        size=size,
        repeat=repeat,
        quick=quick,
        workers=workers,
        reference=reference,
        grid=grid,
        scheduler=scheduler,
        tint_glass=tint_glass,
    )
    for caught in study.warnings:
        warnings.warn(caught.message, caught.category, stacklevel=2)
    return study.rows


def check_study_memory(size: tuple[int, int], settings: int) -> None:
    """Refuse, before any render, a study whose images would not fit in memory.

    Every setting's image is kept until the metrics are done, with the reference
    and a render in progress: ``settings + 2`` images of 24 bytes a pixel.

    Raises
    ------
    ValueError
        Naming the memory they would need and ``--size``.

    Examples
    --------
    >>> check_study_memory((128, 128), 20)
    """
    from raytracer.core.limits import (
        BYTES_PER_PIXEL,
        IMAGE_MEMORY_SHARE,
        human_bytes,
        usable_memory,
    )

    width, height = size
    need = (settings + 2) * BYTES_PER_PIXEL * width * height
    memory = usable_memory()
    if memory is not None and need > IMAGE_MEMORY_SHARE * memory:
        raise ValueError(
            f"a study of {settings} settings at {width}x{height} keeps {settings + 2} images"
            f" ({BYTES_PER_PIXEL} bytes a pixel): {human_bytes(need)}, more than half of the"
            f" {human_bytes(memory)} of memory this process may use; choose a smaller --size"
        )


def run_study_full(
    scene: Scene | World | str | Path,
    *,
    size: tuple[int, int] | None = None,
    repeat: int | None = None,
    quick: bool = False,
    workers: int = 1,
    reference: Mapping[str, Any] | NDArray | None = None,
    progress: Callable[[str], None] | None = None,
    grid: bool = False,
    scheduler: Any = None,
    timeout: float | None = None,
    tint_glass: bool = False,
) -> Study:
    """:func:`run_study`, returning the reference used and the warnings recorded too.

    Parameters
    ----------
    scene, size, repeat, quick, workers, reference, grid, scheduler, tint_glass
        As for :func:`run_study`.
    timeout : float or None
        Seconds to wait for a Dask scheduler (:func:`raytracer.jobs.cluster.connect`).
    progress : callable or None
        Called with a line of text as each render finishes (e.g. ``print``).

    Returns
    -------
    Study
        The rows, the reference, and every distinct warning (recorded, not issued).
    """
    size = tuple(int(v) for v in (size or (QUICK_SIZE if quick else DEFAULT_SIZE)))
    repeat = int(repeat if repeat is not None else (1 if quick else DEFAULT_REPEAT))
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat}")
    say = progress or (lambda line: None)
    # Record every warning (parsing, flattening, float32 checks): a study renders
    # the same world dozens of times and must neither crash on nor repeat them.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        world = as_world(scene)
        # Light samples are a knob only where there is an area light to sample.
        area_lights = world.lights.sampled_count()
        points = (grid_points if grid else sweep)(quick=quick, area_lights=area_lights > 0)
        if tint_glass:  # not a knob: every setting and the reference alike
            points = [(knob, replace(s, tint_glass=True)) for knob, s in points]
            if reference is None or isinstance(reference, Mapping):
                reference = {"tint_glass": True, **(reference or {})}
        # The baseline is in every knob's sweep: render each distinct setting once.
        settings = list(dict.fromkeys(setting for _, setting in points))
        check_study_memory(size, len(settings))
        if scheduler is None:
            ref_setting, ref_image, ref_seconds, ref_rays = _reference(
                world, reference, quick=quick, size=size, workers=workers
            )
            if ref_setting is not None:
                say(f"reference: {ref_setting.describe()}: {ref_seconds:.2f} s, {ref_rays:,} rays")
            measured = _measure_here(world, settings, size, repeat, workers, say)
        else:
            ref_setting, ref_image = _reference_setting(world, reference, quick=quick, size=size)
            on_cluster = _measure_on_cluster(
                world, ref_setting, settings, size, repeat, scheduler, workers, timeout, say
            )
            ref_seconds, ref_rays = math.nan, 0
            if ref_setting is not None:
                # The reference is measured once, even where it is also a setting.
                m = on_cluster.reference
                ref_image, ref_seconds, ref_rays = m.image, m.runs[0], m.rays["total"]
            measured = on_cluster.measured
        errors = {setting: compare(m.image, ref_image) for setting, m in measured.items()}
        rows = [_row(knob, s, measured[s], errors[s]) for knob, s in points]
    baseline = replace(for_scene(BASELINE, area_lights=area_lights > 0), tint_glass=tint_glass)
    bvh_difference = {}
    if baseline in measured:
        base = measured[baseline].image
        for setting, m in measured.items():
            if setting == replace(baseline, bvh=setting.bvh):
                d = compare(m.image, base)
                bvh_difference[setting.bvh] = (d["max_abs"], d["frac_8bit"])
    return Study(
        rows=rows,
        source=world.source,
        size=size,
        repeat=repeat,
        workers=workers,
        quick=quick,
        reference=ref_setting,
        reference_seconds=ref_seconds,
        reference_rays=ref_rays,
        primitives=dict(world.primitive_counts()),
        warnings=_distinct(caught),
        bvh_difference=bvh_difference,
        area_lights=area_lights,
        grid=grid,
        scheduler=None if scheduler is None else _scheduler_name(scheduler),
        tint_glass=tint_glass,
    )


def _measure_here(world, settings, size, repeat, workers, say) -> dict[Setting, Measurement]:
    """Every setting rendered ``repeat`` times in this process, in rounds over all of them."""
    measured: dict[Setting, Measurement] = {}
    # Repeats go round the whole sweep rather than back to back: a burst of load
    # from other processes then slows one run of several settings, which the
    # median drops, instead of every run of one setting.
    for round_ in range(repeat):
        for setting in settings:
            m = measure(world, setting, size=size, repeat=1, workers=workers)
            if setting in measured:
                measured[setting].runs += m.runs
                measured[setting].cpu_runs += m.cpu_runs
            else:
                measured[setting] = m
            say(
                f"[{round_ + 1}/{repeat}] {setting.describe()}: {m.seconds:.3f} s, "
                f"{m.rays['total']:,} rays"
            )
    for m in measured.values():
        m.seconds = statistics.median(m.runs)
        m.cpu_seconds = statistics.median(m.cpu_runs)
    return measured


@dataclass
class _ClusterMeasurements:
    measured: dict[Setting, Measurement]
    reference: Measurement | None


def _measure_on_cluster(
    world, reference, settings, size, repeat, scheduler, workers, timeout, say
) -> _ClusterMeasurements:
    """The reference (if a setting) and every setting as one task each on a Dask cluster.

    The world is scattered once to every worker; each task renders its setting
    ``repeat`` times (the reference once) on one worker, in one process, and
    returns the measurement, the worker's address and the warnings it recorded,
    which are issued again here.
    """
    from raytracer.jobs.cluster import connect, require_distributed, scatter

    distributed = require_distributed()
    tasks = [(setting, repeat) for setting in settings]
    if reference is not None:
        tasks.insert(0, (reference, 1))
    results: list[Measurement | None] = [None] * len(tasks)
    with connect(scheduler, workers=workers, timeout=timeout) as client:
        world_future = scatter(client, world)
        futures = {
            # Earlier tasks first: the reference, which every row needs, leads.
            client.submit(measure_task, world_future, s, size, runs, pure=False, priority=-n): n
            for n, (s, runs) in enumerate(tasks)
        }
        try:
            for future in distributed.as_completed(futures):
                m, caught = future.result()
                n = futures[future]
                results[n] = m
                for category, text in caught:
                    warnings.warn(text, category, stacklevel=2)
                what = "reference" if reference is not None and n == 0 else "setting"
                say(
                    f"{what} {tasks[n][0].describe()}: {m.seconds:.3f} s, "
                    f"{m.rays['total']:,} rays, on {m.worker}"
                )
        finally:
            client.cancel([*futures, world_future], force=True)
    ref = results.pop(0) if reference is not None else None
    return _ClusterMeasurements(dict(zip(settings, results, strict=True)), ref)


# Whether this process has rendered yet (see measure_task).
_warm: list[bool] = []


def measure_task(world: World, setting: Setting, size, repeat: int):
    """A study's task on a Dask worker: :func:`measure` in the worker's process.

    Returns the :class:`Measurement` (its ``worker`` the worker's address) and the
    warnings raised meanwhile, as ``(category, text)`` pairs.
    """
    from raytracer.jobs.cluster import worker_address

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if not _warm:
            # A worker's first render pays for lazy imports and cold caches: not this
            # setting's cost (a study run here pays it in the reference, untimed).
            measure(world, setting, size=(2, 2), repeat=1, workers=1)
            _warm.append(True)
        m = measure(world, setting, size=size, repeat=repeat, workers=1)
    m.worker = worker_address()
    return m, [(w.category, str(w.message)) for w in caught]


def _scheduler_name(scheduler: Any) -> str:
    """A scheduler as text: ``"local"``, an address, or a Client's scheduler address."""
    if isinstance(scheduler, str):
        return scheduler
    info = getattr(scheduler, "scheduler", None)
    return str(getattr(info, "address", scheduler))


def _reference_setting(world, reference, *, quick, size):
    """The reference's setting and no image, or (a reference given as an image) None and it."""
    if reference is not None and not isinstance(reference, Mapping):
        image = np.asarray(reference, dtype=np.float64)
        if image.shape != (size[1], size[0], 3):
            raise ValueError(
                f"reference image has shape {image.shape}, expected {(size[1], size[0], 3)}"
            )
        return None, image
    default = for_scene(
        QUICK_REFERENCE if quick else REFERENCE, area_lights=world.lights.sampled_count() > 0
    )
    return replace(default, **dict(reference or {})), None


def _reference(world, reference, *, quick, size, workers):
    """The reference image: given, or rendered once from a (possibly overridden) setting."""
    setting, image = _reference_setting(world, reference, quick=quick, size=size)
    if setting is None:
        return None, image, math.nan, 0
    m = measure(world, setting, size=size, repeat=1, workers=workers)
    return setting, m.image, m.seconds, m.rays["total"]


def _row(knob: str, setting: Setting, m: Measurement, errors: dict[str, float]) -> dict:
    value = grid_label(setting.__dict__) if knob == "grid" else getattr(setting, knob)
    row = {"knob": knob, "value": value, **{k: getattr(setting, k) for k in SETTING_COLUMNS}}
    row.update(
        seconds=m.seconds,
        cpu_seconds=m.cpu_seconds,
        rays=m.rays["total"],
        camera_rays=m.rays["camera"],
        shadow_rays=m.rays["shadow"],
        bounce_rays=m.rays["bounce"],
        refraction_rays=m.rays["refraction"],
        rays_per_second=m.rays["total"] / m.seconds if m.seconds > 0 else math.nan,
    )
    row.update(errors)
    row["worker"] = m.worker
    return row


def _distinct(caught: Iterable[warnings.WarningMessage]) -> list[warnings.WarningMessage]:
    seen, out = set(), []
    for w in caught:
        key = (w.category, str(w.message))
        if key not in seen:
            seen.add(key)
            out.append(w)
    return out

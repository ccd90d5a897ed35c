"""The public render: settings in, an ``(H, W, 3)`` image out, tile by tile.

A tile is the unit of memory, progress and parallel work. Tiles are sized from a
memory budget (:func:`tile_grid`), so a 1920x1080 image at 16 spp needs no more
memory than a small one, and they are rendered in worker processes when asked
(``workers > 1``). A tile's pixels depend only on the world, the settings and
the tile itself, so the image is the same for any number of workers.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.aggregate import Aggregate
from raytracer.core.errors import RenderWarning
from raytracer.core.interrupts import held, worker_init
from raytracer.core.limits import check_float32_range
from raytracer.core.settings import RenderSettings
from raytracer.core.stats import Stats
from raytracer.integrator import mistakes
from raytracer.integrator.camera import BLOCK, Tile
from raytracer.integrator.headroom import check_headroom
from raytracer.integrator.loop import TERMS, render_tile
from raytracer.integrator.plan import Plan, make_plan
from raytracer.scene.model import Scene
from raytracer.world.model import World, flatten

# Default memory budget per process for one tile's working set.
DEFAULT_MEMORY = 256 * 2**20
# Bytes a sample ray needs while its tile renders: ray state, hit and surface
# arrays, shading temporaries and BVH candidate lists (measured peak / rays,
# see benchmarks/bench.py).
BYTES_PER_RAY = 1200
# Fewer rays than this per tile and the per-pass overhead of NumPy calls shows.
MIN_TILE_RAYS = 1 << 14
# More than this and the arrays of one pass no longer stay in cache (see
# docs/performance.md).
MAX_TILE_RAYS = 1 << 15


@dataclass
class RenderResult:
    """An image with what it took to make it."""

    image: NDArray
    terms: dict[str, NDArray] | None
    plan: Plan
    stats: Stats
    seconds: float


@dataclass
class Frame:
    """One rendered frame.

    Attributes
    ----------
    index : int
        Its number, from 0.
    time : float
        Its value of ``t``.
    image : (H, W, 3) float64
        Linear colour, not clipped (as :func:`raytracer.render` returns).
    stats : Stats
        Rays and pass times of its tiles.
    plan : Plan
        The passes it ran.
    seconds : float
        Wall time from reading its scene to its last tile.
    workers : tuple of str
        The Dask workers that rendered its tiles (empty for a render here).
    """

    index: int
    time: float
    image: NDArray
    stats: Stats
    plan: Plan
    seconds: float
    workers: tuple[str, ...] = ()


def render(
    scene: Scene | World | str | Path,
    settings: RenderSettings | None = None,
    **options: Any,
) -> NDArray:
    """Render a scene to a linear-colour image.

    Parameters
    ----------
    scene : Scene, World, str or Path
        A parsed scene (:func:`raytracer.load_scene`), its flattened world, or a path.
    settings : RenderSettings or None
        The options (None: the defaults).
    **options
        Fields of :class:`~raytracer.core.settings.RenderSettings` to change, e.g.
        ``size=(640, 480)``, ``spp=16``, ``depth=0``, ``workers=2``.

    Returns
    -------
    (H, W, 3) float64
        Linear colour, not clipped; row 0 at the top.

    Examples
    --------
    >>> from raytracer.scene import parse_scene
    >>> scene = parse_scene('''(Material m (color 1 0 0) (ma 1))
    ...   (Sphere s (material m)) (Light a (type 0) (color 1 1 1)) (Camera c)
    ...   (G g (I c1 c) (I a1 a) (I s1 s (T 0 0 5))) (Render g)''')
    >>> image = render(scene, size=(8, 8), spp=1)
    >>> image.shape, image[4, 4].tolist(), image[0, 0].tolist()
    ((8, 8, 3), [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    """
    return render_full(scene, settings, **options).image


def render_terms(
    scene: Scene | World | str | Path, settings: RenderSettings | None = None, **options: Any
) -> dict[str, NDArray]:
    """Render and return each term of the Phong sum as its own image.

    Takes the same options as :func:`render`. The images are ``"ambient"``,
    ``"diffuse"``, ``"specular"`` (of what the camera rays hit directly),
    ``"reflection"`` (everything that arrives through a first bounce off a
    mirror), ``"refraction"`` (everything through a first transmission) and
    ``"beauty"``, their sum: the image :func:`render` returns, up to the rounding
    of adding the terms in another order (about 1e-16).
    """
    return render_full(scene, settings, terms=True, **options).terms


def render_full(
    scene: Scene | World | str | Path,
    settings: RenderSettings | None = None,
    *,
    terms: bool = False,
    **options: Any,
) -> RenderResult:
    """:func:`render`, returning the plan, the ray counts and the timings too.

    Parameters
    ----------
    scene : Scene, World, str or Path
    settings : RenderSettings or None
    terms : bool
        Also keep the per-term images (see :func:`render_terms`).
    **options
        Fields of :class:`~raytracer.core.settings.RenderSettings` to change.
    """
    started = time.perf_counter()
    settings = RenderSettings.of(settings, **options)
    if (
        terms
        and settings.mistake is not None
        and mistakes.lookup(settings.mistake).stage == "image"
    ):
        raise ValueError(
            f"the mistake {settings.mistake} changes the finished image: it has no per-term images"
        )
    stats = Stats()
    job = prepare_job(scene, settings, terms=terms, stats=stats)
    plan = job.plan
    tiles = tile_grid(settings)

    image = np.zeros((settings.height, settings.width, 3))
    term_images = {name: np.zeros_like(image) for name in TERMS} if terms else None
    # closing(): an exception here (Ctrl-C) ends the worker pool now, not whenever
    # the traceback holding the generator is let go.
    with contextlib.closing(_run(job, tiles, settings.workers, settings.progress)) as results:
        for tile, images, tile_stats in results:
            rows = slice(tile.y0, tile.y0 + tile.height)
            cols = slice(tile.x0, tile.x0 + tile.width)
            image[rows, cols] = images["beauty"]
            if term_images is not None:
                for name in TERMS:
                    term_images[name][rows, cols] = images[name]
            stats.merge(tile_stats)
    if settings.mistake is not None:
        image = mistakes.finish(settings.mistake, image)
    if term_images is not None:
        term_images["beauty"] = image
    return RenderResult(image, term_images, plan, stats, time.perf_counter() - started)


def prepare_job(
    scene: Scene | World | str | Path,
    settings: RenderSettings,
    *,
    terms: bool = False,
    stats: Stats | None = None,
) -> _Job:
    """What every tile of a render needs: the world in the settings' precision, its plan, its BVH.

    :func:`render_full` renders the job's tiles here or in a process pool;
    :mod:`raytracer.jobs.cluster` ships the same job to Dask workers, so both render
    the same tiles (:func:`tile_grid`) with the same inputs.

    Parameters
    ----------
    scene : Scene, World, str or Path
    settings : RenderSettings
    terms : bool
        The tiles keep the per-term images too.
    stats : Stats or None
        Where the time of building the aggregate is added (as ``"build"``).
    """
    world = as_world(scene)
    if settings.dtype == np.float32:
        # Before the cast, which would itself overflow out of float32's range.
        reach, feature = float32_reach(world), world.smallest_feature()
        check_float32_range(reach, feature, world.source, scale=world.coordinate_scale())
    world = world.astype(settings.dtype)
    if settings.dtype == np.float32:
        warn_if_float32_unsafe(world)
    build = Aggregate
    if settings.mistake is None:
        plan = make_plan(world, settings)
    else:
        # A catalogued bug: a changed world, plan or aggregate (raytracer.integrator.mistakes).
        world, plan, build = mistakes.prepare(settings.mistake, world, settings)
    check_headroom(world, plan, settings.dtype)
    stats = stats if stats is not None else Stats()
    with stats.timer("build"):
        # Built once here: forked workers inherit it instead of each building a BVH.
        aggregate = build(world, accelerate=settings.accelerate)
        if plan.transparent_shadows:
            aggregate.by_opacity(world.materials.mt)
    return _Job(world, aggregate, plan, settings, terms)


def as_world(scene: Scene | World | str | Path) -> World:
    """A scene given as a path, a parsed model or arrays, as arrays (a World)."""
    if isinstance(scene, World):
        return scene
    if isinstance(scene, str | Path):
        from raytracer.scene import load_scene

        scene = load_scene(scene)
    return flatten(scene)


def float32_reach(world: World) -> float:
    """The largest magnitude a float32 render of ``world`` starts from.

    Its coordinates (:meth:`World.coordinate_scale`) and the colours and
    coefficients of its materials and lights, which multiply into every pixel.
    """
    m, lights = world.materials, world.lights
    values = [world.coordinate_scale()]
    for column in (m.color, m.ma, m.ml, m.ms, m.mr, m.mt, lights.ambient, lights.colors()):
        values.append(float(np.abs(column).max(initial=0.0)))
    return max(values)


def warn_if_float32_unsafe(world: World) -> None:
    """Warn when float32 cannot resolve the scene's smallest features at its scale.

    The rule of docs/robustness.md B10: float32 is safe while
    ``u * max|coordinate| <= 1e-4 * smallest feature`` (u = 2^-24), i.e. while
    rounding of positions stays well below the size of the smallest object.
    """
    u = float(np.finfo(np.float32).eps) / 2
    scale = world.coordinate_scale()
    feature = world.smallest_feature()
    if feature > 0 and u * scale > 1e-4 * feature:
        warnings.warn(
            f"{world.source}: float32 cannot resolve this scene: coordinates reach "
            f"{scale:.3g} but its smallest object is {feature:.3g} across, so positions "
            f"round by up to {u * scale:.2g}; use float64 (the default)",
            RenderWarning,
            stacklevel=3,
        )


def tile_grid(settings: RenderSettings) -> list[Tile]:
    """Cut the image into tiles that fit the memory budget.

    A tile holds at most ``memory / BYTES_PER_RAY`` sample rays, and there are at
    least four tiles per worker when the image is big enough (so the last tile
    does not leave the other workers idle). Tiles are squares of a multiple of
    ``BLOCK`` sub-pixels where possible, in row-major order.
    """
    budget = DEFAULT_MEMORY if settings.memory is None else settings.memory
    workers = settings.workers
    spp = settings.spp
    total = settings.width * settings.height * spp
    rays = max(MIN_TILE_RAYS, min(MAX_TILE_RAYS, budget // BYTES_PER_RAY))
    if workers > 1:
        rays = min(rays, max(MIN_TILE_RAYS, total // (4 * workers)))
    side = max(1, math.isqrt(max(1, rays // spp)))
    step = max(1, BLOCK // settings.samples_per_edge)
    if side > step:
        side -= side % step
    tw, th = min(side, settings.width), min(side, settings.height)
    return [
        Tile(x, y, min(tw, settings.width - x), min(th, settings.height - y))
        for y in range(0, settings.height, th)
        for x in range(0, settings.width, tw)
    ]


# --------------------------------------------------------------------------------------
# Running tiles, here or in worker processes


@dataclass
class _Job:
    """Everything a worker needs to render tiles."""

    world: World
    aggregate: Aggregate
    plan: Plan
    settings: RenderSettings
    terms: bool


_worker_state: dict = {}


def _init_worker(job: _Job) -> None:
    _worker_state["job"] = job


def _init_pool_worker(job: _Job) -> None:
    # Ctrl-C reaches the whole process group: the parent decides, and ends the
    # pool; SIGTERM (Pool.terminate) kills a worker without a word.
    worker_init()
    _init_worker(job)


def render_job_tile(job: _Job, tile: Tile) -> tuple[Tile, dict[str, NDArray], Stats]:
    """Render one tile of a job: the tile, its images (box-filtered pixels) and its stats.

    The one function that renders a tile, in this process, in a pool worker and
    on a Dask worker (:mod:`raytracer.jobs.cluster`).
    """
    stats = Stats()
    images = render_tile(
        job.world, job.aggregate, job.plan, job.settings, tile, terms=job.terms, stats=stats
    )
    return tile, images, stats


def _render_one(tile: Tile):
    return render_job_tile(_worker_state["job"], tile)


def _run(job: _Job, tiles: list[Tile], workers: int, progress: bool | None):
    bar = _progress_bar(len(tiles), progress)
    try:
        if workers <= 1 or len(tiles) == 1:
            _init_worker(job)
            for tile in tiles:
                yield _render_one(tile)
                bar.update()
        else:
            context = multiprocessing.get_context(
                "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            )
            # Forked with SIGINT and SIGTERM held: each worker sets its own handling
            # (_init_pool_worker) before it lets them through, so a Ctrl-C never
            # reaches a half-started worker, and Pool.terminate ends them quietly.
            with held():
                pool = context.Pool(min(workers, len(tiles)), _init_pool_worker, (job,))
            with pool:
                for result in pool.imap_unordered(_render_one, tiles):
                    yield result
                    bar.update()
    finally:
        bar.close()
        _worker_state.clear()


def _progress_bar(total: int, progress: bool | None):
    """A tqdm bar over tiles on stderr, shown only after a second of rendering."""
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return NoBar()
    from tqdm.auto import tqdm  # imported only when shown: it is slow to import

    return tqdm(
        total=total,
        unit="tile",
        desc="rendering",
        delay=1.0,
        file=sys.stderr,
        leave=False,
    )


class NoBar:
    """A progress bar that shows nothing: what a render without a bar updates."""

    def update(self, n: int = 1) -> None:
        """Do nothing."""

    def close(self) -> None:
        """Do nothing."""

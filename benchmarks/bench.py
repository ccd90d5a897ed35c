"""``python -m benchmarks.bench``: measure speed, scaling, memory and the effects plan.

Run it from the repository root: ``benchmarks/`` is a developer tool beside the
package, not part of the installed ``raytracer``.

Every timing is of a whole process, ``python -m raytracer SCENE OUT ...``, as a
user would run it (start-up, parsing, rendering and writing the file included),
and is the median of ``--repeat`` runs. Ray counts come from ``--stats``. The
sections:

* **course**: the course's scene files at 512x512, 4 spp, depth 3, all cores;
* **pov-ray**: ``spheres-5`` of ``../shared/bench`` at 640x480, 9 spp, depth 3,
  one worker, against POV-Ray 3.7 on the same scene (when ``povray`` is installed;
  the command is the one in ``../shared/bench/README.md``);
* **scaling**: ``spheres-10``, ``-100`` and ``-1000`` at equal settings;
* **workers**: one worker against two on the same scene;
* **memory**: peak resident memory of the whole process tree at 1920x1080, 16 spp;
* **plan**: rays traced and time with the effects plan and with every pass forced
  on (``exhaustive``; in-process, so the two differ only by the plan);
* **kinds**: the kernels' throughput per primitive kind, in ray-primitive tests a
  second (in-process, float64, best of 3): ``intersect_all`` of 64 primitives by
  16k rays and ``intersect_pairs`` of as many (primitive, ray) pairs, in the chunks
  the renderer uses, for every registered kind (round spheres, ellipsoids,
  triangles, closed and open cylinders, cones, lenses, quadrics, tori and
  superquadrics with e, n in {0.2, 1, 2}), each built from a small generated scene
  through the parser and the flattener (:func:`kind_throughput`);
* **primitives**: ``scenes/field.scd`` (100 tori, 100 superquadrics) against the
  course's ``scene3`` (1000 spheres) at 512x512, 4 spp, depth 3, one worker, and
  their ratio (issue 15 bounds it by 6); ``scenes/primitives.scd`` beside them.

This is a measurement, not a test: the test suite checks correctness and never
asserts a timing. ``--quick`` runs a small version of every section, to check that
the script still works. ``--only SECTION[,SECTION]`` runs only the sections named
(``--only kinds,primitives``); the tables of the others are left out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

COURSE_SCENES = ("scene1", "scene2", "scene3", "scene4", "scene5", "dunkit", "teapot")
SCALING_SCENES = ("spheres-10", "spheres-100", "spheres-1000")
SECTIONS = ("course", "pov-ray", "scaling", "workers", "memory", "plan", "kinds", "primitives")
# This file is benchmarks/bench.py in the repository.
REPOSITORY = Path(__file__).resolve().parents[1]


def default_shared() -> Path:
    """The ``shared`` folder beside the repository (where the course files live)."""
    return REPOSITORY.parent / "shared"


# --------------------------------------------------------------------------------------
# Running things


def run_render(scene: Path, *args: str, repeat: int = 1) -> dict:
    """Render ``scene`` in fresh processes; median wall time and the last run's stats."""
    times, stats = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        out, stats_path = Path(tmp) / "out.png", Path(tmp) / "stats.json"
        command = [
            sys.executable,
            "-m",
            "raytracer",
            str(scene),
            str(out),
            "--quiet",
            "--stats",
            str(stats_path),
            *args,
        ]
        for _ in range(repeat):
            start = time.perf_counter()
            subprocess.run(command, check=True, stderr=subprocess.DEVNULL)
            times.append(time.perf_counter() - start)
            stats = json.loads(stats_path.read_text())
    rays = stats["rays"]["total"]
    seconds = statistics.median(times)
    return {
        "seconds": seconds,
        "runs": times,
        "rays": stats["rays"],
        "rays_per_second": rays / seconds,
    }


def run_povray(pov: Path, repeat: int = 1) -> float | None:
    """Median wall time of POV-Ray 3.7 on ``pov`` with the bench README's command."""
    povray = shutil.which("povray")
    if povray is None:
        return None
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        command = [
            povray,
            "-D",
            "-V",
            f"+I{pov}",
            f"+O{Path(tmp) / 'pov.png'}",
            "+W1920",
            "+H1440",
            "-A",
            "+WT1",
            "+FN",
        ]
        for _ in range(repeat):
            start = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True, cwd=pov.parent)
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def peak_memory(command: list[str], interval: float = 0.02) -> int:
    """Peak resident memory (bytes) of a command and all its descendants together.

    Sampled from ``/proc`` every ``interval`` seconds (Linux); elsewhere falls back
    to the largest single process, from ``getrusage``.
    """
    process = subprocess.Popen(command, stderr=subprocess.DEVNULL)
    peak = 0
    if Path("/proc").is_dir():
        while process.poll() is None:
            peak = max(peak, _tree_rss(process.pid))
            time.sleep(interval)
    process.wait()
    if peak == 0:
        import resource

        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    return peak


def _tree_rss(root: int) -> int:
    """Resident bytes of a process and its descendants, from /proc."""
    parents: dict[int, int] = {}
    rss: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            status = (entry / "status").read_text()
        except OSError:
            continue
        pid = int(entry.name)
        parents[pid] = int(stat.rsplit(")", 1)[1].split()[1])
        for line in status.splitlines():
            if line.startswith("VmRSS:"):
                rss[pid] = int(line.split()[1]) * 1024
    tree, frontier = {root}, [root]
    while frontier:
        pid = frontier.pop()
        children = [p for p, parent in parents.items() if parent == pid and p not in tree]
        tree.update(children)
        frontier.extend(children)
    return sum(rss.get(pid, 0) for pid in tree)


def plan_savings(scene: Path, size: tuple[int, int], spp: int) -> dict:
    """Rays and seconds with the effects plan and with every pass forced on.

    The world is flattened once and rendered in this process twice, with the same
    :class:`~raytracer.core.settings.RenderSettings` but ``exhaustive``, so the two
    differ only by what the plan leaves out; the images must be identical.
    """
    from raytracer.core.settings import RenderSettings
    from raytracer.jobs.render import render_full

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from raytracer.scene import load_scene
        from raytracer.world.model import flatten

        world = flatten(load_scene(scene))
        settings = RenderSettings(size=size, spp=spp, depth=3)
        out = {}
        for name, exhaustive in (("plan", False), ("forced", True)):
            result = render_full(world, settings.replace(exhaustive=exhaustive))
            out[name] = {
                "seconds": result.seconds,
                "rays": result.stats.total_rays,
                "shadow": result.stats.rays["shadow"],
                "bounce": result.stats.rays["bounce"],
                "effects": result.plan.effects,
            }
            out[name]["image"] = result.image
    same = bool((out["plan"].pop("image") == out["forced"].pop("image")).all())
    out["identical"] = same
    return out


# The kinds section: one generated scene per row, each of 64 instances of one
# definition (``p``). The row's label, its kind's registered name, the definition, and
# whether instances stretch it (an ellipsoid rather than a round sphere). Object sizes
# are about 2 across, so that the 4 x 4 x 4 grid below keeps them apart.
KIND_ROWS: tuple[tuple[str, str, str, bool], ...] = (
    ("sphere (round)", "sphere", "(Sphere p (radius 1) (material m))", False),
    ("sphere (ellipsoid)", "sphere", "(Sphere p (radius 1) (material m))", True),
    ("triangle", "triangle", '(Include p "triangle.obj" (material m))', False),
    (
        "cylinder (closed)",
        "cylinder",
        "(Cylinder p (radius .5) (bottom 0 -1 0) (top 0 1 0) (material m))",
        False,
    ),
    (
        "cylinder (open)",
        "cylinder",
        "(Cylinder p (radius .5) (bottom 0 -1 0) (top 0 1 0) (material m) (open 1))",
        False,
    ),
    ("cone", "cone", "(Cone p (radius .7) (bottom 0 -1 0) (top 0 1 0) (material m))", False),
    ("lens", "lens", "(Lens p (radius 1.5) (width .8) (material m))", False),
    # The hyperboloid of one sheet of scenes/primitives.scd, clipped to the unit box.
    ("quadric", "quadric", "(Quadric p (coeffs 1 -1 1 0 0 0 0 0 0 -.25) (material m))", False),
    ("torus", "torus", "(Torus p (major .7) (minor .25) (material m))", False),
    *(
        (
            f"superquadric e={e} n={n}",
            "superquadric",
            f"(Superquadric p (exponents {e} {n}) (material m))",
            False,
        )
        for e in ("0.2", "1", "2")
        for n in ("0.2", "1", "2")
    ),
)
KIND_PRIMITIVES = 64  # a 4 x 4 x 4 grid
KIND_BEST_OF = 3


def kind_scene(definition: str, stretch: bool, rng) -> str:
    """A scene of 64 instances of ``definition`` (named ``p``), randomly turned, on a grid.

    The instances sit 3 apart on a 4 x 4 x 4 grid round the origin, each turned about
    a random axis (and scaled by (1, 0.5, 0.8) first where ``stretch``), so that no
    kernel sees only axis-aligned primitives.
    """
    side = 4
    rows = [
        "(Material m (color .5 .5 .5))",
        "(Camera c)",
        definition,
        "(G world (I cam c (T 0 0 20))",
    ]
    scale = "(S 1 .5 .8) " if stretch else ""
    for i in range(KIND_PRIMITIVES):
        x, y, z = (3.0 * (v - (side - 1) / 2) for v in (i % side, i // side % side, i // side**2))
        axis = rng.normal(size=3)
        axis /= (axis**2).sum() ** 0.5
        angle = rng.uniform(0.0, 360.0)
        rows.append(
            f"    (I p{i} p {scale}(R {angle:.4f} {axis[0]:.5f} {axis[1]:.5f} {axis[2]:.5f}) "
            f"(T {x:g} {y:g} {z:g}))"
        )
    rows[-1] += ")"
    return "\n".join([*rows, "(Render world)"]) + "\n"


def rays_through_boxes(lo, hi, targets, distance: float, rng):
    """Rays through a uniform random point of box ``targets[k]``, from ``distance`` before it.

    ``lo``, ``hi`` are ``(P, 3)`` boxes, ``targets`` ``(M,)`` indices into them;
    directions are uniform on the sphere. Returns ``(3, M)`` origins and unit
    directions, float64, component-major as the kernels take them.
    """
    import numpy as np

    aim = lo[targets] + rng.random((len(targets), 3)) * (hi - lo)[targets]
    direction = rng.normal(size=(len(targets), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    origin = aim - distance * direction
    return np.ascontiguousarray(origin.T), np.ascontiguousarray(direction.T)


def kind_throughput(rays: int = 1 << 14, seed: int = 15) -> dict:
    """Kernel throughput of every kind, in ray-primitive tests a second (float64).

    For each row of :data:`KIND_ROWS` a scene of 64 primitives (:func:`kind_scene`) is
    read by :func:`raytracer.scene.parse_scene`, flattened by
    :func:`raytracer.world.model.flatten` and handed out as :class:`~raytracer.shapes.base.Shape`
    objects by :func:`raytracer.accel.aggregate.shapes_of`, as the renderer does. Then, best
    of :data:`KIND_BEST_OF`, in the chunks the renderer uses (:func:`raytracer.accel.dense.chunks`):

    * ``intersect_all``: ``rays`` rays, each through a random point of the bounding box
      of a random primitive, from 20 away (outside the grid), against all 64: what the
      dense test of a small set does. Most rays hit something; a test hits when the ray
      crosses that primitive, a few percent of the tests.
    * ``intersect_pairs``: ``64 * rays`` (primitive, ray) pairs, each ray through a random
      point of its own primitive's box from 5 away: the tests a BVH leaf of one
      primitive passes on, so every pair needs the full test and most of them hit.

    Every row uses the same random placements and rays (``seed``). Returns per row the
    kind, the shape class, and for each method the best seconds, the tests a second
    and the shares that hit; ``unmeasured`` lists registered kinds without a row
    (a plugin's).
    """
    import numpy as np

    from raytracer.accel.aggregate import shapes_of
    from raytracer.accel.dense import chunks
    from raytracer.scene import parse_scene
    from raytracer.shapes import registry
    from raytracer.world.model import flatten

    count = KIND_PRIMITIVES
    pairs = count * rays
    t_min, t_max = np.zeros(pairs), np.full(pairs, np.inf)
    out: dict = {
        "primitives": count,
        "rays": rays,
        "pairs": pairs,
        "best_of": KIND_BEST_OF,
        "dtype": "float64",
        "rows": {},
    }
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "triangle.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 0 1.2 0\nf 1 2 3\n")
        for label, kind, definition, stretch in KIND_ROWS:
            rng = np.random.default_rng(seed)
            text = kind_scene(definition, stretch, rng)
            world = flatten(parse_scene(text, path=Path(tmp) / "kinds.scd"))
            (shape,) = shapes_of(world)
            assert world.shapes[0].kind == kind and len(shape.ids) == count, label
            lo, hi = shape.bounds()
            origin, direction = rays_through_boxes(lo, hi, rng.integers(0, count, rays), 20.0, rng)
            prims = rng.integers(0, count, pairs)
            pair_origin, pair_direction = rays_through_boxes(lo, hi, prims, 5.0, rng)

            def dense(origin=origin, direction=direction, shape=shape) -> tuple[int, int]:
                hit_tests = hit_rays = 0
                for part in chunks(rays, count, shape):
                    hit = np.isfinite(
                        shape.intersect_all(
                            origin[:, part], direction[:, part], t_min[part], t_max[part]
                        )
                    )
                    hit_tests += int(hit.sum())
                    hit_rays += int(hit.any(axis=0).sum())
                return hit_tests, hit_rays

            def paired(
                prims=prims, origin=pair_origin, direction=pair_direction, shape=shape
            ) -> int:
                hits = 0
                for part in chunks(pairs, 1, shape):
                    t = shape.intersect_pairs(
                        prims[part], origin[:, part], direction[:, part], t_min[part], t_max[part]
                    )
                    hits += int(np.isfinite(t).sum())
                return hits

            all_seconds, (hit_tests, hit_rays) = _best_of(dense, KIND_BEST_OF)
            pair_seconds, pair_hits = _best_of(paired, KIND_BEST_OF)
            out["rows"][label] = {
                "kind": kind,
                "shape": type(shape).__name__,
                "all": {
                    "seconds": all_seconds,
                    "tests_per_second": pairs / all_seconds,
                    "rays_hit": hit_rays / rays,
                    "tests_hit": hit_tests / pairs,
                },
                "pairs": {
                    "seconds": pair_seconds,
                    "tests_per_second": pairs / pair_seconds,
                    "tests_hit": pair_hits / pairs,
                },
            }
    measured = {row[1] for row in KIND_ROWS}
    out["unmeasured"] = [k.name for k in registry.load_all() if k.name not in measured]
    return out


def _best_of(run, times: int):
    """The shortest of ``times`` runs of ``run()`` in seconds, and its last result."""
    best, result = float("inf"), None
    for _ in range(times):
        start = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - start)
    return best, result


def primitives_bench(course: Path, own: Path, *, size: str, repeat: int) -> dict:
    """The field of tori and superquadrics against scene3, and scenes/primitives.scd.

    Whole processes (:func:`run_render`) at ``size``, 4 spp, depth 3, one worker;
    ``ratio`` is field over scene3 (None without the course's files), which issue 15
    bounds by ``bound``.
    """
    args = ("--size", size, "--spp", "4", "--depth", "3", "--workers", "1")
    out: dict = {"size": size, "spp": 4, "depth": 3, "workers": 1, "bound": 6.0}
    scenes = {
        "scenes/field": own / "field.scd",
        "scene3": course / "scene3.scd",
        "scenes/primitives": own / "primitives.scd",
    }
    out["scenes"] = {
        name: run_render(path, *args, repeat=repeat)
        for name, path in scenes.items()
        if path.exists()
    }
    found = out["scenes"]
    both = "scenes/field" in found and "scene3" in found
    out["ratio"] = found["scenes/field"]["seconds"] / found["scene3"]["seconds"] if both else None
    return out


# --------------------------------------------------------------------------------------
# The sections


def bench(
    shared: Path, own: Path, *, repeat: int, quick: bool, only: frozenset[str] | None = None
) -> dict:
    """Run every section, or those in ``only``; returns a JSON-ready dict of the results."""

    def want(section: str) -> bool:
        return only is None or section in only

    size = "96x96" if quick else "512x512"
    big = ("160x120", "4") if quick else ("640x480", "9")
    # The bench README's settings for spheres-N (one worker is added where needed).
    big_args = ("--size", big[0], "--spp", big[1], "--depth", "3")
    results: dict = {"machine": machine(), "repeat": repeat, "quick": quick}
    course = shared / "cs148" / "scenes"
    bench_dir = shared / "bench"
    spheres5 = bench_dir / "spheres-5.scd"

    if want("course"):
        results["course"] = {}
        for name in COURSE_SCENES:
            path = course / f"{name}.scd"
            if path.exists():
                results["course"][name] = run_render(
                    path, "--size", size, "--spp", "4", "--depth", "3", repeat=repeat
                )
        for path in sorted(own.glob("*.scd")):
            results["course"][f"scenes/{path.stem}"] = run_render(
                path, "--size", size, "--spp", "4", "--depth", "3", repeat=repeat
            )

    if want("pov-ray") and spheres5.exists():
        ours = run_render(spheres5, *big_args, "--workers", "1", repeat=repeat)
        pov = None if quick else run_povray(bench_dir / "spheres-5.pov", repeat=repeat)
        results["pov-ray"] = {
            "ours": ours,
            "povray_seconds": pov,
            "ratio": None if pov is None else ours["seconds"] / pov,
        }

    if want("scaling"):
        scaling = {}
        for name in SCALING_SCENES:
            path = bench_dir / f"{name}.scd"
            if path.exists():
                scaling[name] = run_render(path, *big_args, "--workers", "1", repeat=repeat)
        if len(scaling) == len(SCALING_SCENES):
            scaling["ratio_1000_10"] = (
                scaling["spheres-1000"]["seconds"] / scaling["spheres-10"]["seconds"]
            )
        results["scaling"] = scaling

    workers_scene = course / "scene5.scd"
    if want("workers") and workers_scene.exists():
        one = run_render(workers_scene, "--size", size, "--workers", "1", repeat=repeat)
        two = run_render(workers_scene, "--size", size, "--workers", "2", repeat=repeat)
        results["workers"] = {
            "scene": "scene5",
            "one": one["seconds"],
            "two": two["seconds"],
            "speedup": one["seconds"] / two["seconds"],
        }

    if want("memory"):
        memory_scene = spheres5 if spheres5.exists() else own / "three_spheres.scd"
        mem_size, mem_spp = ("320x180", "4") if quick else ("1920x1080", "16")
        with tempfile.TemporaryDirectory() as tmp:
            command = [
                sys.executable,
                "-m",
                "raytracer",
                str(memory_scene),
                f"{tmp}/m.png",
                "--quiet",
                "--size",
                mem_size,
                "--spp",
                mem_spp,
            ]
            results["memory"] = {
                "scene": memory_scene.stem,
                "size": mem_size,
                "spp": mem_spp,
                "peak_bytes": peak_memory(command),
            }

    if want("plan"):
        plan_size = (48, 48) if quick else (256, 256)
        results["plan"] = {}
        for name in ("scene1", "scene3", "scene4"):
            path = course / f"{name}.scd"
            if path.exists():
                results["plan"][name] = plan_savings(path, plan_size, 4)
        for path in sorted(own.glob("*.scd")):
            results["plan"][f"scenes/{path.stem}"] = plan_savings(path, plan_size, 4)

    if want("kinds"):
        results["kinds"] = kind_throughput(rays=1 << 10 if quick else 1 << 14)

    if want("primitives"):
        results["primitives"] = primitives_bench(course, own, size=size, repeat=repeat)
    return results


def machine() -> dict:
    """What the numbers were measured on."""
    import numpy

    model = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return {
        "cpu": model or platform.processor(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
    }


# --------------------------------------------------------------------------------------
# Reporting


def report(results: dict) -> str:
    """Markdown tables of the results."""
    lines = []
    m = results["machine"]
    lines.append(
        f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, "
        f"NumPy {m['numpy']}; medians of {results['repeat']} runs.\n"
    )
    if "course" in results:
        lines.append("| scene | seconds | rays | M rays/s |")
        lines.append("| --- | ---: | ---: | ---: |")
        for name, r in results["course"].items():
            lines.append(
                f"| {name} | {r['seconds']:.2f} | {r['rays']['total']:,} | "
                f"{r['rays_per_second'] / 1e6:.2f} |"
            )
    if "pov-ray" in results:
        p = results["pov-ray"]
        if p["povray_seconds"] is not None:
            pov = f"{p['povray_seconds']:.2f} s"
        else:
            pov = "not run with --quick" if results["quick"] else "not installed"
        ratio = "" if p["ratio"] is None else f", ratio {p['ratio']:.2f}"
        lines.append(
            f"\nspheres-5, one worker: {p['ours']['seconds']:.2f} s "
            f"({p['ours']['rays']['total']:,} rays); POV-Ray 3.7: {pov}{ratio}."
        )
    s = results.get("scaling", {})
    if "ratio_1000_10" in s:
        parts = ", ".join(f"{k} {s[k]['seconds']:.2f} s" for k in SCALING_SCENES)
        lines.append(f"\nScaling: {parts}; spheres-1000 / spheres-10 = {s['ratio_1000_10']:.2f}.")
    if "workers" in results:
        w = results["workers"]
        lines.append(
            f"\nWorkers ({w['scene']}): 1 worker {w['one']:.2f} s, 2 workers "
            f"{w['two']:.2f} s, speed-up {w['speedup']:.2f}x."
        )
    if "memory" in results:
        mem = results["memory"]
        lines.append(
            f"\nPeak memory ({mem['scene']}, {mem['size']}, {mem['spp']} spp, all "
            f"processes): {mem['peak_bytes'] / 2**20:.0f} MiB."
        )
    if "plan" in results:
        lines.append(
            "\n| scene | rays (plan) | rays (all passes) | s (plan) | s (all) | same image |"
        )
        lines.append("| --- | ---: | ---: | ---: | ---: | :---: |")
        for name, r in results["plan"].items():
            lines.append(
                f"| {name} | {r['plan']['rays']:,} | {r['forced']['rays']:,} | "
                f"{r['plan']['seconds']:.2f} | {r['forced']['seconds']:.2f} | "
                f"{'yes' if r['identical'] else 'NO'} |"
            )
    if "kinds" in results:
        lines.extend(kinds_report(results["kinds"]))
    if "primitives" in results:
        lines.extend(primitives_report(results["primitives"]))
    return "\n".join(lines)


def kinds_report(k: dict) -> list[str]:
    """The kinds section's table: millions of tests a second and the shares that hit."""
    lines = [
        f"\nKernel throughput, float64, best of {k['best_of']}: intersect_all of "
        f"{k['primitives']} primitives x {k['rays']:,} rays, intersect_pairs of "
        f"{k['pairs']:,} pairs (each ray through its primitive's box).\n",
        "| primitive | all: M tests/s | rays hit | tests hit | pairs: M tests/s | pairs hit |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, r in k["rows"].items():
        a, p = r["all"], r["pairs"]
        lines.append(
            f"| {label} | {a['tests_per_second'] / 1e6:.2f} | {a['rays_hit']:.0%} | "
            f"{a['tests_hit']:.1%} | {p['tests_per_second'] / 1e6:.2f} | {p['tests_hit']:.0%} |"
        )
    if k["unmeasured"]:
        lines.append(f"\nRegistered kinds without a row: {', '.join(k['unmeasured'])}.")
    return lines


def primitives_report(p: dict) -> list[str]:
    """The primitives section's line: seconds of each scene and field / scene3."""
    found = p["scenes"]
    parts = ", ".join(
        f"{name} {r['seconds']:.2f} s ({r['rays']['total']:,} rays)" for name, r in found.items()
    )
    ratio = (
        "scene3 not found"
        if p["ratio"] is None
        else f"scenes/field / scene3 = {p['ratio']:.2f} (issue 15's bound: {p['bound']:g})"
    )
    return [
        f"\nPrimitives ({p['size']}, {p['spp']} spp, depth {p['depth']}, one worker): "
        f"{parts}; {ratio}."
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables."""
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.bench", description=__doc__.split("\n")[0]
    )
    p.add_argument("--repeat", type=int, default=3, help="runs per measurement (median; default 3)")
    p.add_argument("--quick", action="store_true", help="small sizes: checks the script works")
    p.add_argument(
        "--shared",
        type=Path,
        default=default_shared(),
        help="folder with cs148/ and bench/ (default: ../shared beside the repo)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    p.add_argument(
        "--cluster",
        action="store_true",
        help="instead of the sections above: a 48-frame animation on the local pool against "
        "--scheduler local (Dask) with the same workers, and the bytes shipped to each "
        "worker (needs the 'cluster' extra)",
    )
    p.add_argument(
        "--only",
        metavar="SECTION[,SECTION]",
        default=None,
        help=f"run only these sections, of: {', '.join(SECTIONS)} (default: all)",
    )
    args = p.parse_args(argv)
    only = None
    if args.only is not None:
        only = frozenset(name.strip() for name in args.only.split(",") if name.strip())
        unknown = sorted(only - set(SECTIONS))
        if unknown or not only:
            named = f"unknown section {', '.join(unknown)}" if unknown else "no section named"
            p.error(f"--only: {named}; the sections are {', '.join(SECTIONS)}")
        if args.cluster:
            p.error("--only selects among the sections --cluster replaces")
    own = REPOSITORY / "scenes"
    if args.cluster:
        results = cluster_bench(args.shared, own, repeat=args.repeat, quick=args.quick)
        text = cluster_report(results)
    else:
        results = bench(args.shared, own, repeat=args.repeat, quick=args.quick, only=only)
        text = report(results)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    print(text)
    return 0


# --------------------------------------------------------------------------------------
# --cluster: the local pool against Dask, and what Dask ships


def run_animation(scene: Path, *args: str, repeat: int = 1) -> dict:
    """Render an animation to numbered PNGs in fresh processes: median wall time and stats."""
    times, stats = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        command = [
            sys.executable,
            "-m",
            "raytracer",
            str(scene),
            str(Path(tmp) / "f_{frame}.png"),
            "--quiet",
            "--stats",
            str(stats_path),
            *args,
        ]
        for _ in range(repeat):
            start = time.perf_counter()
            subprocess.run(command, check=True, stderr=subprocess.DEVNULL)
            times.append(time.perf_counter() - start)
            stats = json.loads(stats_path.read_text())
    return {
        "seconds": statistics.median(times),
        "runs": times,
        "rays": stats["rays"]["total"],
        "frame_seconds": stats["frame_seconds"],
    }


def shipped(scene: Path, size: tuple[int, int], spp: int, frames: int = 1) -> dict:
    """Bytes each worker receives for a scene: its job per frame (world, plan, BVH), pickled.

    Each frame's job reaches each worker at most once (:mod:`raytracer.jobs.cluster`); a tile's
    task adds its tile (a few hundred bytes) and its result comes back as
    ``height x width x 3`` float64 pixels.
    """
    from raytracer.core.settings import RenderSettings
    from raytracer.jobs.cluster import shipped_bytes
    from raytracer.jobs.frames import frame_times
    from raytracer.jobs.render import prepare_job
    from raytracer.scene import load_scene
    from raytracer.world.model import flatten

    settings = RenderSettings(size=size, spp=spp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sizes = [
            shipped_bytes(prepare_job(flatten(load_scene(scene, time=float(t))), settings))
            for t in frame_times(f"0:1:{frames}")
        ]
        world = flatten(load_scene(scene))
        world_bytes = shipped_bytes(world)
    return {
        "job_bytes": sizes[0],
        "world_bytes": world_bytes,
        "total_bytes": sum(sizes),
        "frames": frames,
        "primitives": dict(world.primitive_counts()),
    }


def steady_state(scene: Path, frames: int, size: tuple[int, int], repeat: int) -> dict:
    """Seconds a frame in this process, start-up excluded: the pool, and a running LocalCluster.

    The Dask side also gives how busy its workers were (compute time over wall time,
    from Dask's task stream): what the per-task round trips leave of the cluster.
    """
    import logging

    import distributed

    from raytracer.jobs.frames import iter_frames

    options = {"size": size, "spp": 4, "workers": 2}
    times = f"0:1:{frames}"
    pool, dask, busy = [], [], []
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        list(iter_frames(scene, "0:1:2", scheduler=client, **options))  # workers warm
        for _ in range(repeat):
            start = time.perf_counter()
            for _frame in iter_frames(scene, times, **options):
                pass
            pool.append(time.perf_counter() - start)
            with distributed.get_task_stream(client) as stream:
                start = time.perf_counter()
                for _frame in iter_frames(scene, times, scheduler=client, **options):
                    pass
                wall = time.perf_counter() - start
            dask.append(wall)
            compute = sum(
                part["stop"] - part["start"]
                for task in stream.data
                for part in task["startstops"]
                if part["action"] == "compute"
            )
            busy.append(compute / (2 * wall))
    return {
        "pool_per_frame": statistics.median(pool) / frames,
        "dask_per_frame": statistics.median(dask) / frames,
        "ratio": statistics.median(dask) / statistics.median(pool),
        "dask_busy": statistics.median(busy),
    }


def cluster_bench(shared: Path, own: Path, *, repeat: int, quick: bool) -> dict:
    """The local pool against ``--scheduler local`` on an animation; bytes shipped per worker."""
    scene = own / "orbit.scd"
    frames = 8 if quick else 48
    size = "64x48" if quick else "160x120"
    common = ("--size", size, "--spp", "4", "--workers", "2")
    every = ("--frames", f"0:1:{frames}", *common)
    pool = run_animation(scene, *every, repeat=repeat)
    dask = run_animation(scene, *every, "--scheduler", "local", repeat=repeat)
    # One frame alone: the fixed cost (start-up: imports, the pool or the LocalCluster);
    # the difference to the whole animation, over the other frames, is the cost a frame.
    first = ("--frames", "0:0:1", *common)
    pool["one_frame"] = run_animation(scene, *first, repeat=repeat)["seconds"]
    dask["one_frame"] = run_animation(scene, *first, "--scheduler", "local", repeat=repeat)[
        "seconds"
    ]
    for r in (pool, dask):
        r["per_frame"] = (r["seconds"] - r["one_frame"]) / max(1, frames - 1)
    w, h = (int(v) for v in size.split("x"))
    results: dict = {
        "machine": machine(),
        "repeat": repeat,
        "quick": quick,
        "animation": {
            "scene": "scenes/orbit.scd",
            "frames": frames,
            "size": size,
            "spp": 4,
            "workers": 2,
            "pool": pool,
            "dask": dask,
            "ratio": dask["seconds"] / pool["seconds"],
            "ratio_per_frame": dask["per_frame"] / pool["per_frame"],
            "shipped": shipped(scene, (w, h), 4, frames),
            "steady": steady_state(scene, frames, (w, h), repeat),
        },
        "scenes": {},
    }
    course = shared / "cs148" / "scenes"
    for name in COURSE_SCENES:
        path = course / f"{name}.scd"
        if path.exists():
            results["scenes"][name] = shipped(path, (512, 512), 4)
    for path in sorted(own.glob("*.scd")):
        results["scenes"][f"scenes/{path.stem}"] = shipped(path, (512, 512), 4)
    return results


def cluster_report(results: dict) -> str:
    """The --cluster results as text and a Markdown table."""
    m, a = results["machine"], results["animation"]
    pool, dask = a["pool"], a["dask"]
    # Time to the first frame in a Dask run is mostly the cluster's start-up.
    lines = [
        f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}; medians of "
        f"{results['repeat']} runs.\n",
        f"{a['scene']}, {a['frames']} frames at {a['size']}, {a['spp']} spp, {a['workers']} "
        f"workers, numbered PNGs: local pool {pool['seconds']:.2f} s "
        f"({pool['seconds'] / a['frames']:.3f} s a frame), --scheduler local "
        f"{dask['seconds']:.2f} s ({dask['seconds'] / a['frames']:.3f} s a frame): Dask takes "
        f"{a['ratio']:.2f}x the pool's time, start-up of the LocalCluster included "
        f"({pool['rays']:,} and {dask['rays']:,} rays).",
        f"One frame alone (the fixed cost: start-up): pool {pool['one_frame']:.2f} s, Dask "
        f"{dask['one_frame']:.2f} s; each further frame: pool {pool['per_frame']:.3f} s, Dask "
        f"{dask['per_frame']:.3f} s ({a['ratio_per_frame']:.2f}x).",
        f"In one process, the cluster already running (no start-up): pool "
        f"{a['steady']['pool_per_frame']:.3f} s a frame, Dask "
        f"{a['steady']['dask_per_frame']:.3f} s ({a['steady']['ratio']:.2f}x); the Dask workers "
        f"computed {a['steady']['dask_busy']:.0%} of the time.",
        f"Shipped to each worker: {a['shipped']['job_bytes'] / 1024:.1f} KiB per frame "
        f"(world, plan and BVH), {a['shipped']['total_bytes'] / 2**20:.2f} MiB for the "
        f"{a['frames']} frames.\n",
        "| scene | primitives | world (KiB) | job: world + plan + BVH (KiB) |",
        "| --- | --- | ---: | ---: |",
    ]
    for name, r in results["scenes"].items():
        prims = ", ".join(f"{n} {kind}" for kind, n in r["primitives"].items() if n)
        lines.append(
            f"| {name} | {prims} | {r['world_bytes'] / 1024:.1f} | {r['job_bytes'] / 1024:.1f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())

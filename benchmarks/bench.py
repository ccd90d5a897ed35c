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
  on (``exhaustive``; in-process, so the two differ only by the plan).

This is a measurement, not a test: the test suite checks correctness and never
asserts a timing. ``--quick`` runs a small version of every section, to check that
the script still works.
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
    :class:`~raytracer.settings.RenderSettings` but ``exhaustive``, so the two
    differ only by what the plan leaves out; the images must be identical.
    """
    from raytracer.render import render_full
    from raytracer.settings import RenderSettings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from raytracer.scene import load_scene
        from raytracer.world import flatten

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


# --------------------------------------------------------------------------------------
# The sections


def bench(shared: Path, own: Path, *, repeat: int, quick: bool) -> dict:
    """Run every section; returns a JSON-ready dict of the results."""
    size = "96x96" if quick else "512x512"
    big = ("160x120", "4") if quick else ("640x480", "9")
    # The bench README's settings for spheres-N (one worker is added where needed).
    big_args = ("--size", big[0], "--spp", big[1], "--depth", "3")
    results: dict = {"machine": machine(), "repeat": repeat, "quick": quick}
    course = shared / "cs148" / "scenes"
    bench_dir = shared / "bench"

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

    spheres5 = bench_dir / "spheres-5.scd"
    if spheres5.exists():
        ours = run_render(spheres5, *big_args, "--workers", "1", repeat=repeat)
        pov = None if quick else run_povray(bench_dir / "spheres-5.pov", repeat=repeat)
        results["pov-ray"] = {
            "ours": ours,
            "povray_seconds": pov,
            "ratio": None if pov is None else ours["seconds"] / pov,
        }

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
    if workers_scene.exists():
        one = run_render(workers_scene, "--size", size, "--workers", "1", repeat=repeat)
        two = run_render(workers_scene, "--size", size, "--workers", "2", repeat=repeat)
        results["workers"] = {
            "scene": "scene5",
            "one": one["seconds"],
            "two": two["seconds"],
            "speedup": one["seconds"] / two["seconds"],
        }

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

    plan_size = (48, 48) if quick else (256, 256)
    results["plan"] = {}
    for name in ("scene1", "scene3", "scene4"):
        path = course / f"{name}.scd"
        if path.exists():
            results["plan"][name] = plan_savings(path, plan_size, 4)
    for path in sorted(own.glob("*.scd")):
        results["plan"][f"scenes/{path.stem}"] = plan_savings(path, plan_size, 4)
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
    mem = results["memory"]
    lines.append(
        f"\nPeak memory ({mem['scene']}, {mem['size']}, {mem['spp']} spp, all "
        f"processes): {mem['peak_bytes'] / 2**20:.0f} MiB."
    )
    lines.append("\n| scene | rays (plan) | rays (all passes) | s (plan) | s (all) | same image |")
    lines.append("| --- | ---: | ---: | ---: | ---: | :---: |")
    for name, r in results["plan"].items():
        lines.append(
            f"| {name} | {r['plan']['rays']:,} | {r['forced']['rays']:,} | "
            f"{r['plan']['seconds']:.2f} | {r['forced']['seconds']:.2f} | "
            f"{'yes' if r['identical'] else 'NO'} |"
        )
    return "\n".join(lines)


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
    args = p.parse_args(argv)
    own = REPOSITORY / "scenes"
    results = bench(args.shared, own, repeat=args.repeat, quick=args.quick)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Render every scene in several variants, and compare two sets of renders bit for bit.

A redesign (new modules, a new data layout, a faster loop) is meant to leave every image
exactly as it was. This tool checks that: render all scenes with the old checkout, render
them again with the new code, and compare the two folders. Any pixel that changed in any
render, or a scene that now fails (or fails differently), makes ``compare`` exit 1.

Usage
-----
From the repository root (``benchmarks`` is not an installed package)::

    git worktree add /tmp/base HEAD       # or any untouched checkout of the old code
    python -m benchmarks.compare_renders render /tmp/renders-base --tree /tmp/base
    python -m benchmarks.compare_renders render /tmp/renders-new
    python -m benchmarks.compare_renders compare /tmp/renders-base /tmp/renders-new

``render OUTDIR [--tree PATH] [--shared DIR] [--jobs N]``
    Renders, through the command line ``python -m raytracer SCENE OUT.npy ... --workers 1
    --quiet`` run as a subprocess, every ``scenes/*.scd`` of this checkout and every
    ``DIR/cs148/scenes/*.scd``, ``DIR/cs148/scenes/berkeley/*.scd`` and ``DIR/bench/*.scd``
    (``--shared``, default ``../shared`` beside the repository; skipped when absent). The
    scene files always come from this checkout and ``--shared``, so both sides of a
    comparison render the same inputs; only the ``raytracer`` package comes from
    ``--tree`` (default: this checkout), which is put first on ``PYTHONPATH`` and used as
    the working directory. Each scene is rendered in these variants (see ``VARIANTS``):

    - ``main``: ``--size 64x64 --spp 4 --depth 3``;
    - ``d0``: ``--size 48x48 --spp 1 --depth 0`` (no reflections, one sample);
    - ``f32``: ``--size 48x48 --spp 4 --depth 3 --dtype float32``;
    - ``smooth``: ``--size 64x64 --spp 4 --depth 3 --smooth``, scenes with a mesh (Include);
    - ``jitter``: ``--size 32x32 --spp 4 --depth 3 --jitter --seed 3``;
    - ``t15``: ``--size 48x48 --spp 4 --depth 3 --time 15``, scenes with ``{expressions}``.

    It writes ``OUTDIR/<group>-<stem>__<variant>.npy`` (group ``project``, ``cs148``,
    ``berkeley`` or ``bench``: two groups have an ``ellipsoids.scd``) and
    ``OUTDIR/manifest.json`` with every command, its exit status and its stderr. About a
    minute on two cores with the default two renders at a time.

``compare DIR_A DIR_B``
    Prints one line per render: ``identical``, or the largest absolute difference and the
    number of pixels that are not bit-identical; a render missing on one side, a scene that
    renders on one side only, a scene that fails differently (exit status or last line of
    stderr) and a change in the warnings on stderr count as differences too. Scenes that
    fail the same way on both sides are fine. Exits 0 if everything is bit-identical,
    1 otherwise.

Notes
-----
The renders are small (at most 64x64), so the whole set takes about a minute; the variants
between them reach every option that changes the image: reflections on and off, one and
several samples, both precisions, smooth mesh normals, jittered samples and animated values.
Rendering the same tree twice must give identical folders (the renderer is deterministic,
also with ``--jitter`` for a fixed ``--seed``): compare two runs of the baseline once to
make sure a difference means a change in the code.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SHARED = REPO.parent / "shared"
MANIFEST = "manifest.json"
TIMEOUT = 600  # seconds for one render; the largest here takes about 2 s


def _has_mesh(text: str) -> bool:
    return re.search(r"\(\s*Include\b", _strip_comments(text)) is not None


def _has_expression(text: str) -> bool:
    return "{" in _strip_comments(text)


def _strip_comments(text: str) -> str:
    # SPEC.md: '#' starts a comment to the end of the line, anywhere.
    return re.sub(r"#[^\n]*", "", text)


@dataclass(frozen=True)
class Variant:
    """One set of command-line options, and which scenes it applies to."""

    name: str
    args: tuple[str, ...]
    applies: Callable[[str], bool] = lambda text: True


VARIANTS = (
    Variant("main", ("--size", "64x64", "--spp", "4", "--depth", "3")),
    Variant("d0", ("--size", "48x48", "--spp", "1", "--depth", "0")),
    Variant("f32", ("--size", "48x48", "--spp", "4", "--depth", "3", "--dtype", "float32")),
    Variant("smooth", ("--size", "64x64", "--spp", "4", "--depth", "3", "--smooth"), _has_mesh),
    Variant("jitter", ("--size", "32x32", "--spp", "4", "--depth", "3", "--jitter", "--seed", "3")),
    Variant(
        "t15", ("--size", "48x48", "--spp", "4", "--depth", "3", "--time", "15"), _has_expression
    ),
)
COMMON_ARGS = ("--workers", "1", "--quiet")


@dataclass(frozen=True)
class Job:
    """One render: a scene file in one variant."""

    name: str
    scene: Path
    variant: Variant

    def command(self, outdir: Path) -> list[str]:
        """The ``python -m raytracer`` command line that writes this render."""
        out = outdir / f"{self.name}.npy"
        scene = str(self.scene)
        return [
            sys.executable,
            "-m",
            "raytracer",
            scene,
            str(out),
            *self.variant.args,
            *COMMON_ARGS,
        ]


def scene_groups(shared: Path) -> list[tuple[str, list[Path]]]:
    """The scene files to render, as ``(group, files)``; missing folders give no files."""
    folders = [
        ("project", REPO / "scenes"),
        ("cs148", shared / "cs148" / "scenes"),
        ("berkeley", shared / "cs148" / "scenes" / "berkeley"),
        ("bench", shared / "bench"),
    ]
    return [(group, sorted(folder.glob("*.scd"))) for group, folder in folders]


def plan_jobs(shared: Path) -> list[Job]:
    """Every render of every scene file, in a fixed order."""
    jobs = []
    for group, files in scene_groups(shared):
        for scene in files:
            text = scene.read_text(errors="replace")
            for variant in VARIANTS:
                if variant.applies(text):
                    jobs.append(Job(f"{group}-{scene.stem}__{variant.name}", scene, variant))
    return jobs


def _git(tree: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(tree), *args], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def _run(job: Job, outdir: Path, tree: Path, env: dict[str, str]) -> dict:
    out = outdir / f"{job.name}.npy"
    out.unlink(missing_ok=True)  # a failed render must not leave an older image behind
    command = job.command(outdir)
    started = time.perf_counter()
    try:
        # cwd=tree too: 'python -m' puts the working directory before PYTHONPATH.
        done = subprocess.run(
            command, cwd=tree, env=env, capture_output=True, text=True, timeout=TIMEOUT
        )
        returncode, stderr = done.returncode, done.stderr
    except subprocess.TimeoutExpired as e:
        returncode, stderr = -1, f"{e.stderr or ''}\ncompare_renders: timed out after {TIMEOUT} s"
    return {
        "scene": str(job.scene),
        "variant": job.variant.name,
        "args": [*job.variant.args, *COMMON_ARGS],
        "command": command,
        "returncode": returncode,
        "stderr": stderr,
        "output": out.name if out.is_file() else None,
        "seconds": round(time.perf_counter() - started, 3),
    }


def render(outdir: Path, tree: Path, shared: Path, jobs: int) -> int:
    """Render every job into ``outdir`` with the ``raytracer`` of ``tree``; returns 0."""
    outdir = outdir.resolve()
    tree = tree.resolve()
    shared = shared.resolve()
    if not (tree / "raytracer" / "__init__.py").is_file():
        print(f"compare_renders: {tree} has no raytracer package", file=sys.stderr)
        return 2
    if not shared.is_dir():
        print(f"compare_renders: note: {shared} does not exist; rendering only scenes/")
    outdir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tree), env.get("PYTHONPATH")]))
    planned = plan_jobs(shared)
    print(f"rendering {len(planned)} images with {tree} into {outdir}, {jobs} at a time")
    started = time.perf_counter()
    results: dict[str, dict] = {}
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_run, job, outdir, tree, env): job for job in planned}
        for i, future in enumerate(as_completed(futures), 1):
            job = futures[future]
            result = results[job.name] = future.result()
            status = "ok" if result["returncode"] == 0 else f"exit {result['returncode']}"
            print(f"[{i:3}/{len(planned)}] {job.name}: {status}, {result['seconds']:.2f} s")
    manifest = {
        "tree": str(tree),
        "commit": _git(tree, "rev-parse", "HEAD"),
        "dirty": bool(_git(tree, "status", "--porcelain", "--untracked-files=no")),
        "outdir": str(outdir),
        "shared": str(shared),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "machine": platform.platform(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "seconds": round(time.perf_counter() - started, 1),
        "renders": {job.name: results[job.name] for job in planned},
    }
    (outdir / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    failed = sum(r["returncode"] != 0 for r in results.values())
    print(
        f"done in {manifest['seconds']} s: {len(planned) - failed} rendered, {failed} failed; "
        f"manifest in {outdir / MANIFEST}"
    )
    return 0


def _load_manifest(folder: Path) -> dict:
    """The folder's manifest; without one, every ``.npy`` file counts as a successful render."""
    path = folder / MANIFEST
    if path.is_file():
        return json.loads(path.read_text())
    renders = {
        p.stem: {"returncode": 0, "stderr": "", "output": p.name} for p in folder.glob("*.npy")
    }
    return {"tree": None, "outdir": None, "renders": renders}


def _normalized_stderr(manifest: dict, stderr: str) -> str:
    """Stderr without the paths that legitimately differ between the two runs."""
    for key, placeholder in (("outdir", "<outdir>"), ("tree", "<tree>")):
        if manifest.get(key):
            stderr = stderr.replace(manifest[key], placeholder)
    # The project's own scenes are read from this checkout whichever tree renders.
    stderr = stderr.replace(str(REPO), "<tree>")
    return stderr.strip()


def _last_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else ""


def image_difference(a: np.ndarray, b: np.ndarray) -> str | None:
    """``None`` if ``a`` and ``b`` are bit-identical, else a description of the difference.

    Parameters
    ----------
    a, b : (H, W, C) or any-shape arrays
        Two renders.

    Returns
    -------
    str or None
        The largest absolute difference and how many pixels (all channels of one position)
        are not bit-identical; NaN equals NaN of the same bits, and -0.0 differs from 0.0.

    Examples
    --------
    >>> a = np.zeros((2, 2, 3), np.float32)
    >>> image_difference(a, a.copy()) is None
    True
    >>> b = a.copy(); b[0, 1, 2] = 0.25
    >>> image_difference(a, b)
    'max abs diff 0.25, 1 of 4 pixels differ'
    """
    if a.shape != b.shape or a.dtype != b.dtype:
        return f"shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}"
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    bits_a = a.view(np.uint8).reshape(*a.shape, -1)
    bits_b = b.view(np.uint8).reshape(*b.shape, -1)
    differs = (bits_a != bits_b).any(axis=-1)
    if not differs.any():
        return None
    pixels = differs.any(axis=-1) if differs.ndim == 3 else differs
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf, NaN: counted below
        diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
    finite = diff[np.isfinite(diff)]
    text = f"max abs diff {finite.max() if finite.size else float('nan'):.3g}"
    if finite.size < diff.size:
        text += f" ({diff.size - finite.size} values NaN or infinite)"
    return f"{text}, {int(pixels.sum())} of {pixels.size} pixels differ"


def _compare_one(name: str, ma: dict, mb: dict, dir_a: Path, dir_b: Path) -> tuple[bool, str]:
    ra, rb = ma["renders"].get(name), mb["renders"].get(name)
    if ra is None or rb is None:
        return False, f"MISSING   {name}: not rendered in {dir_b if ra is not None else dir_a}"
    err_a = _normalized_stderr(ma, ra.get("stderr", ""))
    err_b = _normalized_stderr(mb, rb.get("stderr", ""))
    code_a, code_b = ra["returncode"], rb["returncode"]
    if code_a != 0 or code_b != 0:
        if code_a == code_b and _last_line(err_a) == _last_line(err_b):
            return True, f"same fail {name}: exit {code_a} on both sides: {_last_line(err_a)}"
        return False, (
            f"FAILS     {name}: exit {code_a} vs {code_b}: "
            f"{_last_line(err_a) or '-'!r} vs {_last_line(err_b) or '-'!r}"
        )
    files = [d / f"{name}.npy" for d in (dir_a, dir_b)]
    for path in files:
        if not path.is_file():
            return False, f"MISSING   {name}: {path} does not exist"
    difference = image_difference(*(np.load(path, allow_pickle=False) for path in files))
    if difference is not None:
        return False, f"DIFFERS   {name}: {difference}"
    if err_a != err_b:
        return False, f"STDERR    {name}: image identical, stderr {err_a!r} vs {err_b!r}"
    return True, f"identical {name}"


def compare(dir_a: Path, dir_b: Path) -> int:
    """Print one line per render of ``dir_a`` and ``dir_b``; 0 if all are identical, else 1."""
    for folder in (dir_a, dir_b):
        if not folder.is_dir():
            print(f"compare_renders: {folder} is not a folder", file=sys.stderr)
            return 2
    ma, mb = _load_manifest(dir_a), _load_manifest(dir_b)
    names = sorted(set(ma["renders"]) | set(mb["renders"]))
    bad = 0
    for name in names:
        ok, line = _compare_one(name, ma, mb, dir_a, dir_b)
        bad += not ok
        print(line)
    print(
        f"{len(names)} renders: {len(names) - bad} identical (or failing the same way), "
        f"{bad} different or missing"
    )
    return 1 if bad or not names else 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.compare_renders",
        description="Render every scene in several variants; compare two sets of renders.",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("render", help="render every scene and variant into OUTDIR")
    p.add_argument("outdir", type=Path)
    p.add_argument(
        "--tree",
        type=Path,
        default=REPO,
        help="checkout whose raytracer package renders (default: this one)",
    )
    p.add_argument(
        "--shared",
        type=Path,
        default=DEFAULT_SHARED,
        help=f"the course's shared folder (default: {DEFAULT_SHARED})",
    )
    p.add_argument("--jobs", type=int, default=2, help="renders at a time (default: 2)")
    p = commands.add_parser("compare", help="compare two folders written by render")
    p.add_argument("dir_a", type=Path)
    p.add_argument("dir_b", type=Path)
    args = parser.parse_args(argv)
    if args.command == "render":
        return render(args.outdir, args.tree, args.shared, max(1, args.jobs))
    return compare(args.dir_a, args.dir_b)


if __name__ == "__main__":
    sys.exit(main())

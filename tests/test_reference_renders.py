"""Reference renders of the project's scenes: every image must stay as it was stored.

Each ``scenes/<stem>.scd`` has a stored render ``tests/data/renders/<stem>.npy`` (float32,
40x40 pixels, 4 samples per pixel, depth 3; about 19 KB). Each test renders its scene again
through the command line, ``python -m raytracer SCENE OUT.npy ...`` in a subprocess, so it
exercises the CLI and does not depend on the Python API, and compares the two images.
Exact equality is the goal; a tolerance of 1e-6 (absolute, no relative part) only absorbs
last-bit float32 noise, far below one step of an 8-bit image.

On failure the assertion message gives the largest difference, the number of differing
pixels and a folder under pytest's ``tmp_path`` holding ``actual.png``, ``expected.png``,
``diff.png`` (every channel off by more than the tolerance at least a quarter bright, the
largest difference white) and ``actual.npy``; the PNGs are clipped to [0, 1] and enlarged 8
times.

The references were made with the code at the commit that ``provenance.json`` (beside them)
names, from before the renderer's redesign; ``python -m benchmarks.compare_renders`` checks
many more scenes and options in the same way.

Regenerating
------------
Only after a change that is meant to change images (a fix in shading, a new default), never
to silence a failure that nobody has explained. Look at the new images and commit them with
the change that explains them::

    python tests/test_reference_renders.py --overwrite            # every scene
    python tests/test_reference_renders.py --overwrite clock      # only scenes/clock.scd
    python tests/test_reference_renders.py --overwrite --tree /tmp/base   # another checkout

``--tree`` renders with the ``raytracer`` package of another checkout (put first on
``PYTHONPATH``); the scene files always come from this one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"
REFERENCES = Path(__file__).resolve().parent / "data" / "renders"
PROVENANCE = REFERENCES / "provenance.json"
RENDER_ARGS = ("--size", "40x40", "--spp", "4", "--depth", "3", "--workers", "1", "--quiet")
ATOL = 1e-6  # last-bit float32 noise only; an 8-bit step is 4e-3
ENLARGE = 8  # the failure PNGs are 40x40 images: enlarge them to be seen


def scene_files() -> list[Path]:
    return sorted(SCENES.glob("*.scd"))


def render(scene: Path, out: Path, tree: Path = REPO) -> subprocess.CompletedProcess:
    """Render ``scene`` to ``out`` (.npy) with the command line of ``tree``'s raytracer."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tree), env.get("PYTHONPATH")]))
    # cwd=tree as well: 'python -m' puts the working directory before PYTHONPATH.
    return subprocess.run(
        [sys.executable, "-m", "raytracer", str(scene), str(out), *RENDER_ARGS],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _png(image: np.ndarray) -> np.ndarray:
    pixels = (np.clip(np.nan_to_num(image), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return pixels.repeat(ENLARGE, axis=0).repeat(ENLARGE, axis=1)


def write_failure_images(folder: Path, actual: np.ndarray, expected: np.ndarray) -> list[str]:
    """``actual.png``, ``expected.png`` and an amplified ``diff.png`` in ``folder``.

    In ``diff.png`` every channel that differs by more than ``ATOL`` is at least a quarter
    bright, and the largest difference is white; returns the names of the files written.
    """
    import imageio.v3 as iio

    folder.mkdir(parents=True, exist_ok=True)
    iio.imwrite(folder / "actual.png", _png(actual))
    iio.imwrite(folder / "expected.png", _png(expected))
    if actual.shape != expected.shape:
        return ["actual.png", "expected.png"]
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf: NaN, handled next
        diff = np.abs(actual.astype(np.float64) - expected.astype(np.float64))
    diff = np.where(np.isfinite(diff), diff, np.inf)
    finite = diff[np.isfinite(diff)]
    top = max(finite.max() if finite.size else 0.0, ATOL)
    amplified = np.where(diff > ATOL, 0.25 + 0.75 * np.minimum(diff / top, 1.0), 0.0)
    iio.imwrite(folder / "diff.png", _png(amplified))
    return ["actual.png", "expected.png", "diff.png"]


def describe_difference(actual: np.ndarray, expected: np.ndarray) -> str:
    """Largest absolute difference and how many pixels differ (beyond ATOL, and at all)."""
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf and NaN count as differing
        diff = np.abs(actual.astype(np.float64) - expected.astype(np.float64))
    diff = np.where(np.isnan(diff), np.inf, diff)
    beyond = (diff > ATOL).any(axis=-1).sum()
    changed = (actual != expected).any(axis=-1).sum()
    return (
        f"max abs diff {diff.max():.3g}; {beyond} of {diff.shape[0] * diff.shape[1]} pixels "
        f"differ by more than {ATOL:g} ({changed} are not identical)"
    )


@pytest.mark.parametrize("scene", scene_files(), ids=lambda p: p.stem)
def test_reference_render(scene: Path, tmp_path: Path):
    reference = REFERENCES / f"{scene.stem}.npy"
    regenerate = f"python tests/test_reference_renders.py --overwrite {scene.stem}"
    if not reference.is_file():
        pytest.fail(f"no reference render {reference}; make one with: {regenerate}")
    out = tmp_path / "actual.npy"
    done = render(scene, out)
    if done.returncode != 0:
        pytest.fail(f"{scene.name} did not render (exit {done.returncode}):\n{done.stderr}")
    actual = np.load(out, allow_pickle=False)
    expected = np.load(reference, allow_pickle=False)

    if actual.shape == expected.shape and np.allclose(actual, expected, rtol=0, atol=ATOL):
        return
    written = write_failure_images(tmp_path, actual, expected)
    if actual.shape != expected.shape:
        what = f"shape {actual.shape} instead of {expected.shape}"
    else:
        what = describe_difference(actual, expected)
    pytest.fail(
        f"{scene.name} no longer renders as {reference.relative_to(REPO)}: {what}.\n"
        f"{', '.join(written)} (and actual.npy) in {tmp_path}\n"
        f"If the change is meant to change this image: {regenerate}"
    )


def test_every_reference_has_a_scene():
    stems = {p.stem for p in scene_files()}
    orphans = sorted(p.name for p in REFERENCES.glob("*.npy") if p.stem not in stems)
    assert not orphans, f"references without a scene in {SCENES}: {orphans}; delete them"


# ---------------------------------------------------------------------------------------
# Regeneration: python tests/test_reference_renders.py --overwrite [STEM ...] [--tree PATH]


def _git(tree: Path, *args: str) -> str | None:
    done = subprocess.run(["git", "-C", str(tree), *args], capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else None


def overwrite(stems: list[str], tree: Path) -> int:
    scenes = {p.stem: p for p in scene_files()}
    unknown = sorted(set(stems) - set(scenes))
    if unknown:
        print(f"no such scene in {SCENES}: {', '.join(unknown)}", file=sys.stderr)
        return 2
    REFERENCES.mkdir(parents=True, exist_ok=True)
    provenance = json.loads(PROVENANCE.read_text()) if PROVENANCE.is_file() else {}
    with tempfile.TemporaryDirectory() as scratch:
        for stem in stems or sorted(scenes):
            # Render aside first: a failed render must leave the old reference in place.
            out = Path(scratch) / f"{stem}.npy"
            done = render(scenes[stem], out, tree)
            if done.returncode != 0:
                print(f"{stem}: did not render:\n{done.stderr}", file=sys.stderr)
                return 1
            os.replace(out, REFERENCES / out.name)
            command = ["python", "-m", "raytracer", f"scenes/{stem}.scd", out.name, *RENDER_ARGS]
            provenance[stem] = {
                "command": f"PYTHONPATH={tree} {' '.join(command)}",
                "commit": _git(tree, "rev-parse", "HEAD"),
                "dirty": bool(_git(tree, "status", "--porcelain", "--untracked-files=no")),
                "numpy": np.__version__,
                "created": time.strftime("%Y-%m-%d"),
            }
            print(f"wrote {REFERENCES / out.name}")
    PROVENANCE.write_text(json.dumps(dict(sorted(provenance.items())), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--overwrite", action="store_true", help="re-render the references")
    parser.add_argument("stems", nargs="*", help="scenes to re-render (default: all)")
    parser.add_argument("--tree", type=Path, default=REPO, help="checkout that renders")
    args = parser.parse_args()
    if not args.overwrite:
        parser.error("nothing to do without --overwrite (run the tests with pytest)")
    sys.exit(overwrite(args.stems, args.tree.resolve()))

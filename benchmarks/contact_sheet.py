"""Render every student scene file small, into one contact sheet with a caption per tile.

The scene files students of the course wrote (``../shared/cs148/students/``, see its
README) exercise extensions and habits of their own renderers. This tool renders each of
them at a small size and lays the renders out in a grid, each tile captioned with the file's
name and what happened: ``ok``, ``ok, N warnings`` or the error, so that one picture shows
what the renderer makes of them (the README's "Scene files from the wild").

Usage
-----
From the repository root (``benchmarks`` is not an installed package)::

    python -m benchmarks.contact_sheet /tmp/students.png
    python -m benchmarks.contact_sheet /tmp/students.png --size 128 --spp 4 --depth 2

``OUT [--students DIR] [--size N] [--spp K] [--depth D] [--columns C] [--workers W]``
    ``DIR`` defaults to ``../shared/cs148/students`` beside the repository; every ``*.scd``
    below it is rendered, in path order, at N x N pixels (default 96) with K samples per
    pixel (default 1) and depth D (default 2), by the library in this process. A file is
    read as its author meant it where that needs an option (:data:`OPTIONS`: the dialect,
    folders to search for paths), as far as this checkout's ``load_scene`` takes the
    option. A tile that failed is grey, with the error's message under it. The sheet is a
    PNG (8-bit, the renders clipped as the renderer's own PNGs are); a line per file is
    printed too.
"""

from __future__ import annotations

import argparse
import inspect
import sys
import textwrap
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import raytracer
from raytracer.core.errors import SceneError
from raytracer.io.images import to_8bit
from raytracer.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
STUDENTS = ROOT.parent / "shared" / "cs148" / "students"

# How a file is read as its author meant it, where the defaults do not: keyword
# arguments of load_scene, paths relative to the students' folder.
OPTIONS: dict[str, dict] = {
    # ka kd ks keywords with the IIT-B light numbers (0 ambient, 1 directional, 2 point).
    "Aakash1312+RayTracer/data/dunkit.scd": {"dialect": "stanford"},
    # Its mesh and library paths are relative to its repository's root.
    "mzinger+RayTracer/tests/city.scd": {"include_path": ["mzinger+RayTracer"]},
}


@dataclass
class Tile:
    """One file's render and what happened."""

    name: str
    image: np.ndarray | None  # (N, N, 3) float, None if it failed
    status: str
    seconds: float


def student_files(folder: Path = STUDENTS) -> list[Path]:
    """Every ``.scd`` file below ``folder``, in path order."""
    return sorted(folder.rglob("*.scd"))


def load_options(name: str, folder: Path = STUDENTS) -> tuple[dict, list[str]]:
    """The :data:`OPTIONS` of a file that this ``load_scene`` takes, and those it does not.

    Folder options (``include_path``) are made absolute against ``folder``; the
    keyword is also tried as ``include_paths``.
    """
    accepted = inspect.signature(load_scene).parameters
    kept, missing = {}, []
    for key, value in OPTIONS.get(name, {}).items():
        if key == "include_path":
            value = [str(folder / v) for v in value]
            key = next((k for k in ("include_path", "include_paths") if k in accepted), key)
        if key in accepted:
            kept[key] = value
        else:
            missing.append(key)
    return kept, missing


def render_file(path: Path, folder: Path, size: int, spp: int, depth: int, workers: int) -> Tile:
    """Render one file; never raises for a problem in the file (it is the tile's status)."""
    name = path.relative_to(folder).as_posix()
    options, missing = load_options(name, folder)
    started = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            scene = load_scene(path, **options)
            image = raytracer.render(
                scene, size=(size, size), spp=spp, depth=depth, workers=workers
            )
        except (SceneError, OSError, ValueError) as error:
            message = getattr(error, "message", None) or str(error)
            if missing:  # the option that would have found it is not there yet
                message += f" (without {', '.join(missing)})"
            return Tile(name, None, f"error: {message}", time.perf_counter() - started)
        except Exception as error:  # a crash: say so loudly, keep going
            status = f"CRASH {type(error).__name__}: {error}"
            return Tile(name, None, status, time.perf_counter() - started)
    count = len(caught)
    status = "ok" if not count else f"ok, {count} warning{'s' if count > 1 else ''}"
    if options.get("dialect"):
        status += f" (--dialect {options['dialect']})"
    if missing:
        status += f" (without {', '.join(missing)})"
    return Tile(name, image, status, time.perf_counter() - started)


def contact_sheet(tiles: list[Tile], size: int, columns: int) -> np.ndarray:
    """Lay the tiles out, ``columns`` a row, each over its caption: ``(H, W, 3) uint8``."""
    from PIL import Image, ImageDraw, ImageFont  # a dependency of imageio's PNG writer

    font = ImageFont.load_default()
    pad, line = 6, 12
    chars = max(12, (size + pad) // 6)  # the default font is about 6 pixels a character
    names = [_wrap_path(t.name, chars)[:3] for t in tiles]
    statuses = [textwrap.wrap(t.status, chars)[:6] for t in tiles]
    text_height = line * max(len(n) + len(s) for n, s in zip(names, statuses, strict=True)) + pad
    rows = -(-len(tiles) // columns)
    cell_w, cell_h = size + 2 * pad, size + text_height + 2 * pad
    sheet = Image.new("RGB", (columns * cell_w, rows * cell_h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, tile in enumerate(tiles):
        x, y = (i % columns) * cell_w + pad, (i // columns) * cell_h + pad
        if tile.image is None:
            draw.rectangle([x, y, x + size - 1, y + size - 1], fill=(128, 128, 128))
        else:
            sheet.paste(Image.fromarray(to_8bit(tile.image)), (x, y))
        # The name in black, the status in green if it rendered, red if not.
        colour = (0, 110, 0) if tile.image is not None else (170, 0, 0)
        lines = [(text, (0, 0, 0)) for text in names[i]] + [(t, colour) for t in statuses[i]]
        for k, (text, fill) in enumerate(lines):
            draw.text((x, y + size + 4 + k * line), text, fill=fill, font=font)
    return np.asarray(sheet)


def _wrap_path(name: str, width: int) -> list[str]:
    """Lines of at most ``width`` characters, broken after a ``/`` where one is near."""
    lines = [""]
    for part in name.replace("/", "/\0").split("\0"):
        while part:
            room = width - len(lines[-1])
            if len(part) <= room:
                lines[-1] += part
                part = ""
            elif lines[-1]:
                lines.append("")
            else:
                lines[-1], part = part[:width], part[width:]
                lines.append("")
    return [line for line in lines if line]


def main(argv: list[str] | None = None) -> int:
    """Run the tool; returns the exit status (1 if any file crashed the renderer)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.contact_sheet", description=__doc__)
    p.add_argument("out", type=Path, help="the contact sheet to write (.png)")
    p.add_argument("--students", type=Path, default=STUDENTS, help="folder of the files")
    p.add_argument("--size", type=int, default=96, help="tile side in pixels (default 96)")
    p.add_argument("--spp", type=int, default=1, help="samples per pixel (default 1)")
    p.add_argument("--depth", type=int, default=2, help="bounce limit (default 2)")
    p.add_argument("--columns", type=int, default=4, help="tiles per row (default 4)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    args = p.parse_args(argv)
    files = student_files(args.students)
    if not files:
        print(f"no .scd files under {args.students}", file=sys.stderr)
        return 1
    tiles = []
    for path in files:
        tile = render_file(path, args.students, args.size, args.spp, args.depth, args.workers)
        print(f"{tile.name}: {tile.status} ({tile.seconds:.1f} s)")
        tiles.append(tile)
    import imageio.v3 as iio

    iio.imwrite(args.out, contact_sheet(tiles, args.size, args.columns))
    rendered = sum(t.image is not None for t in tiles)
    print(f"{rendered} of {len(tiles)} files rendered; wrote {args.out}")
    return 1 if any(t.status.startswith("CRASH") for t in tiles) else 0


if __name__ == "__main__":
    sys.exit(main())

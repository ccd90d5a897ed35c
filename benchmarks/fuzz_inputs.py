"""Seeded fuzzing of what issue 25 added to the attack surface: textures, MTL files, frames.

Run ``python -m benchmarks.fuzz_inputs`` from the repository root; ``--cases N`` per
family (default 100), ``--seed S`` (default 25), ``--only FAMILY ...``. Where
:mod:`benchmarks.fuzz` mutates the course's scene files, this makes hostile files
and command lines of its own, in a temporary folder, from a small clean scene:

==========  ====================================================================
texture     a texture file: a PNG whose header declares random sizes (up to
            2^31 - 1 a side), bit depths and colour types, valid or not, with
            a short or missing data stream; a GIF with a random logical
            screen; an APNG or GIF of many frames; images in every Pillow mode
            (palette, grey + alpha, CMYK, 16-bit, 32-bit integer, float); the
            file's bytes cut or flipped at random
mtl         an MTL library: many ``newmtl`` lines, keys with extreme numbers,
            unknown keys, ``map_Kd`` naming a special file, a long name or a
            missing one, random bytes
frames      the command line of an animation: ``--frames A:B:N`` with extreme
            times and counts, ``--fps`` from 0 to 1e300, output names with
            random frame fields (``{frame:c}``, huge widths, ``%0Nd``), .gif and
            .jpg outputs with huge sizes, and extreme values of every numeric
            option
==========  ====================================================================

Each case runs :func:`raytracer.cli.main` in this process, which is limited to 3 GB
of address space (a case that tries to take more is a ``memory`` outcome, not a
stuck machine), and is counted as one of

* **rendered**: exit status 0;
* **refused**: exit status 1 or 2 with a message of one line (located or not);
* **traceback**: an exception escaped ``main``, or a traceback was printed;
* **numeric**: NumPy's floating-point warnings reached stderr (raw, or as the command
  line's "floating-point trouble" sentence);
* **memory**: the render ran out of memory (``MemoryError``, "out of memory");
* **verbose**: a refusal of more than one line.

The last four must stay at 0 (docs/security.md gives the counts of a run). Each case
that ends in one of them is kept in ``--keep DIR`` (default ``fuzz-failures``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import random
import resource
import shutil
import struct
import sys
import tempfile
import time
import traceback
import zlib
from collections import Counter
from pathlib import Path

ADDRESS_SPACE = 3 * 2**30
FAMILIES = ("texture", "mtl", "frames")

SCENE = """(Material m (color .8 .3 .2) (ma .2) (ml .7) (ms .3) (msp 20) (mr .2){texture})
(Sphere s (material m))
(Light a (type 0) (color .3 .3 .3))
(Light p (type 2) (color 1 1 1))
(Camera c (l -1) (r 1) (b -1) (t 1) (n 1))
(G g (I c1 c) (I a1 a) (I p1 p (T 3 3 0)) (I s1 s (T {{t}} 0 -4)))
(Render g)
"""

_NUMBERS = ("0", "-1", "1e308", "-1e308", "1e-308", "nan", "inf", "1e10", "2", "0.5", "1e999")


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png(rng: random.Random) -> bytes:
    """A PNG whose header says what ``rng`` picks, with little or no data behind it."""
    side = lambda: rng.choice([0, 1, 2, 7, 640, 65_536, 100_000, 2**31 - 1, rng.randrange(2**32)])  # noqa: E731
    depth = rng.choice([1, 2, 4, 8, 16, 3, 0])
    color = rng.choice([0, 2, 3, 4, 6, 5])
    header = struct.pack(">IIBBBBB", side(), side(), depth, color, 0, 0, rng.choice([0, 0, 1]))
    rows = zlib.compress(bytes(rng.randrange(256) for _ in range(rng.choice([0, 10, 1000]))))
    extra = _chunk(b"PLTE", b"\x00\x00\xff" * rng.choice([1, 256])) if color == 3 else b""
    if rng.random() < 0.2:  # an APNG's control chunk claiming many frames
        extra += _chunk(b"acTL", struct.pack(">II", rng.choice([2, 10**6, 2**31]), 0))
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + extra
        + _chunk(b"IDAT", rows)
        + _chunk(b"IEND", b"")
    )


def _image(rng: random.Random, folder: Path) -> str:
    """A texture file in ``folder``; returns its name."""
    from PIL import Image

    kind = rng.choice(["png", "png", "mode", "gif", "animated", "bytes"])
    if kind == "png":
        (folder / "t.png").write_bytes(_png(rng))
        return "t.png"
    if kind == "mode":
        mode, name = rng.choice(
            [
                ("P", "t.png"),
                ("LA", "t.png"),
                ("CMYK", "t.jpg"),
                ("I;16", "t.png"),
                ("I", "t.tif"),
                ("F", "t.tif"),
                ("1", "t.png"),
                ("RGBA", "t.png"),
                ("YCbCr", "t.jpg"),
                ("L", "t.bmp"),
            ]
        )
        Image.new(mode, (rng.randint(1, 9), rng.randint(1, 9))).save(folder / name)
        return name
    if kind in ("gif", "animated"):
        frames = [Image.new("P", (2, 2), i % 256) for i in range(rng.choice([1, 50, 2000]))]
        buffer = io.BytesIO()
        frames[0].save(buffer, format="GIF", save_all=True, append_images=frames[1:])
        data = bytearray(buffer.getvalue())
        if kind == "gif":
            data[6:10] = struct.pack("<HH", rng.randrange(65536), rng.randrange(65536))
        (folder / "t.gif").write_bytes(bytes(data))
        return "t.gif"
    data = bytearray(_png(rng))
    for _ in range(rng.randint(1, 5)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    (folder / "t.png").write_bytes(bytes(data[: rng.randrange(8, len(data) + 1)]))
    return "t.png"


def _mtl(rng: random.Random, folder: Path) -> str:
    """An MTL library in ``folder``; returns its name."""
    lines = []
    for i in range(rng.choice([1, 3, 100, 100_005])):
        lines.append(f"newmtl m{i}" if rng.random() < 0.95 else "newmtl")
        if i < 50:
            key = rng.choice(["Kd", "Ks", "Ns", "d", "Tr", "Ni", "illum", "Zz", "map_Kd"])
            if key == "map_Kd":
                name = rng.choice(["/dev/zero", "missing.png", "n" * rng.choice([10, 300, 10**6])])
                lines.append(f"map_Kd {rng.choice(['', '-s 1 1 1 ', '-clamp on '])}{name}")
            else:
                lines.append(f"{key} " + " ".join(rng.choice(_NUMBERS) for _ in range(3)))
    text = "\n".join(lines) + "\n"
    if rng.random() < 0.2:
        cut = rng.randrange(len(text))
        text = text[:cut] + chr(rng.choice([0, 0xFF, 0x85])) + text[cut:]
    (folder / "m.mtl").write_text(text, errors="surrogateescape")
    return "m.mtl"


def _frames_args(rng: random.Random, folder: Path) -> list[str]:
    """An animation's command line with extreme values."""
    count = rng.choice(["1", "2", "3", "2", "0", "-2", "1000000000", "100001", "x", "2.5"])
    a = rng.choice((*_NUMBERS[:5], "-1", "0", "0"))
    b = rng.choice((*_NUMBERS[:5], "1", "1", "2"))
    field = rng.choice(
        [
            "{frame}",
            "{frame:03d}",
            "{frame:c}",
            "{frame:>999999999}",
            "%04d",
            "%0999999999d",
            "{frame:s}",
            "{frame:x}",
            "{frame:,}",
            "{frame:=^300}",
        ]
    )
    ext = rng.choice([".png", ".jpg", ".npy", ".gif", ".gif", ".ppm"])
    name = f"o_{field}{ext}" if ext != ".gif" or rng.random() < 0.3 else "o.gif"
    args = [str(folder / name), f"--frames={a}:{b}:{count}"]
    if rng.random() < 0.6:
        args.append(f"--fps={rng.choice(['0', '1e-300', '0.01', '100', '101', '1e300', 'nan'])}")
    if rng.random() < 0.3:
        args.append(f"--size={rng.choice(['70000x2', '2x65501', '4000x4000', '8x8'])}")
    for option in rng.sample(["--seed", "--depth", "--memory", "--light-samples", "--time"], 2):
        extreme = rng.random() < 0.3
        value = rng.choice([str(2**64), "-1", "1e300", "10" * 30] if extreme else ["1", "4", "16"])
        args.append(f"{option}={value}")
    return args


def case(family: str, rng: random.Random, folder: Path) -> list[str]:
    """Make one hostile case of ``family`` in ``folder``; the command line's arguments."""
    texture, extra = "", []
    if family == "texture":
        texture = f' (texture "{_image(rng, folder)}")'
    scene = SCENE.format(texture=texture)
    if family == "mtl":
        scene = f'(Mtllib "{_mtl(rng, folder)}")\n' + scene
    (folder / "s.scd").write_text(scene)
    if family == "frames":
        extra = _frames_args(rng, folder)
    else:
        extra = [str(folder / "o.png")]
    return [str(folder / "s.scd"), *extra, "--size=8x8", "--spp=1", "--workers=1", "--quiet"]


def _run(argv: list[str], time_limit: float) -> tuple[str, str]:
    """Run the command line on one case; ``(outcome, stderr)``."""
    from raytracer.cli.main import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            status = main([*argv, f"--time-limit={time_limit}"])
        except SystemExit as exit_:  # a usage error: one line by the parser
            status = exit_.code
        except MemoryError:
            return "memory", err.getvalue() + traceback.format_exc()
        except Exception:  # anything escaping main is what the fuzzing looks for
            return "traceback", err.getvalue() + traceback.format_exc()
    if status in (130, 143):  # Ctrl-C at the fuzzer: main caught it; stop fuzzing
        raise KeyboardInterrupt
    text = err.getvalue()
    if "Traceback" in text:
        return "traceback", text
    if "encountered in" in text or "RuntimeWarning" in text or "floating-point trouble" in text:
        return "numeric", text
    if "out of memory" in text:
        return "memory", text
    if status == 0:
        return "rendered", text
    errors = [line for line in text.splitlines() if ": warning: " not in line]
    return ("refused" if len(errors) == 1 else "verbose"), text


def fuzz(families: list[str], cases: int, seed: int, keep: Path, time_limit: float) -> dict:
    """Run ``cases`` cases of each family; ``{family: Counter of outcomes}``."""
    counts = {family: Counter() for family in families}
    for family in families:
        for i in range(cases):
            rng = random.Random(f"{seed}:{family}:{i}")
            with tempfile.TemporaryDirectory() as tmp:
                argv = case(family, rng, Path(tmp))
                outcome, stderr = _run(argv, time_limit)
                counts[family][outcome] += 1
                if outcome not in ("rendered", "refused"):
                    keep.mkdir(parents=True, exist_ok=True)
                    kept = keep / f"{family}-{i}"
                    shutil.copytree(tmp, kept, dirs_exist_ok=True)
                    (kept / "argv.txt").write_text("\n".join(argv) + "\n")
                    (kept / "stderr.txt").write_text(stderr)
    return counts


def main_cli(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.fuzz_inputs``; exit status 1 if any case failed."""
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.fuzz_inputs", description=__doc__.split("\n")[0]
    )
    p.add_argument("--cases", type=int, default=100, help="cases per family (default: 100)")
    p.add_argument("--seed", type=int, default=25, help="the random seed (default: 25)")
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per case")
    p.add_argument("--keep", type=Path, default=Path("fuzz-failures"), help="where failures go")
    p.add_argument("--only", nargs="*", choices=FAMILIES, default=list(FAMILIES))
    args = p.parse_args(argv)
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))
    started = time.perf_counter()
    counts = fuzz(args.only, args.cases, args.seed, args.keep, args.time_limit)
    wall = time.perf_counter() - started
    out = sys.__stdout__
    print(f"{args.cases} cases a family, seed {args.seed}, {wall:.0f} s:", file=out)
    outcomes = ("rendered", "refused", "traceback", "numeric", "memory", "verbose")
    print("  " + " ".join(f"{o:>9s}" for o in ("family", *outcomes)), file=out)
    for family, counter in counts.items():
        print(
            "  " + " ".join(f"{v:>9}" for v in (family, *(counter[o] for o in outcomes))), file=out
        )
    bad = sum(c[o] for c in counts.values() for o in outcomes[2:])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main_cli())

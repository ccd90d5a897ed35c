"""Seeded mutation fuzzing of the command line: hostile scene files must never crash it.

Run ``python -m benchmarks.fuzz DIR`` from the repository root, ``DIR`` a folder of
``.scd`` files (the course's own, ``../shared/cs148/scenes``); ``--mutants N`` per
scene (default 100), ``--seed S`` (default 18: the same seed gives the same mutants).
Each mutant is a copy of a scene with a few random edits of the kinds a hostile user
or a slip of the keyboard makes (issue 18):

===============  ===================================================================
number           a number replaced by an extreme: 1e308, -1e308, 1e-308, 1e51, 1e50,
                 0, -0, 1e999, 10^k for a random k in -320..320
token            a token deleted, duplicated or swapped with its neighbour
paren            a ``(`` or ``)`` deleted or inserted
list             a parenthesised list duplicated (an instance bomb in the making)
name             a name replaced by another name of the file
file             a quoted file name replaced by ``/dev/zero``, a named pipe, a folder,
                 ``../x.obj`` or a missing file
byte             a random byte inserted (control characters, bytes that are not UTF-8)
truncate         the file cut at a random point
===============  ===================================================================

and is rendered at 16x16, 1 sample per pixel, by :func:`raytracer.cli.main.main` in this
process, with a time limit per mutant. The outcome is counted as one of

* **rendered**: exit status 0;
* **located**: exit status 1 with a ``file:line:col: message`` on stderr;
* **refused**: exit status 1 with a message that names no location (a file that
  cannot be read, an output that cannot be written, the time limit);
* **traceback**: an exception escaped ``main``, or a traceback was printed;
* **numeric**: NumPy's floating-point warnings reached stderr.

The last two must stay at 0. Each mutant that ends in one of them is kept in
``--keep DIR`` (default ``fuzz-failures``) with its stderr, to be turned into a test.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import random
import re
import shutil
import sys
import tempfile
import traceback
from collections import Counter
from pathlib import Path

from raytracer.cli.main import main
from raytracer.scene.lexer import TokenKind, tokenize

_EXTREMES = ("1e308", "-1e308", "1e-308", "1e51", "1e50", "-1e50", "0", "-0", "1e999", "1e-50")
_FILES = ("/dev/zero", "pipe.obj", "folder.obj", "../x.obj", "missing.obj", "")
_LOCATED = re.compile(r"^[^\n]*:\d+:\d+: ", re.MULTILINE)


def _spans(text: str) -> list[tuple[int, int, TokenKind, str]]:
    """Every token's ``(start, end, kind, text)`` as offsets into ``text``."""
    lines = text.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    out = []
    for token in tokenize(text):
        start = starts[token.where.line - 1] + token.where.col - 1
        length = len(token.text) + (2 if token.kind in (TokenKind.STRING, TokenKind.EXPR) else 0)
        out.append((start, start + length, token.kind, token.text))
    return out


def mutate(text: str, rng: random.Random, edits: int = 3) -> str:
    """``text`` with ``edits`` random edits (the kinds in the module notes)."""
    for _ in range(edits):
        try:
            spans = _spans(text)
        except Exception:  # an earlier edit broke the lexing: edit bytes from now on
            spans = []
        kind = rng.choice(
            ["number", "number", "number", "token", "paren", "list", "name", "file", "byte"]
            + ["truncate"] * (rng.random() < 0.05)
        )
        if kind == "truncate" or not spans:
            if kind == "truncate" or kind == "byte":
                cut = rng.randrange(len(text) + 1)
                text = text[:cut] if kind == "truncate" else text[:cut] + chr(rng.randrange(256))
            continue
        words = [s for s in spans if s[2] is TokenKind.WORD]
        numbers = [s for s in words if re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", s[3])]
        names = [s for s in words if s not in numbers]
        parens = [s for s in spans if s[2] in (TokenKind.LPAREN, TokenKind.RPAREN)]
        strings = [s for s in spans if s[2] is TokenKind.STRING]
        if kind == "number" and numbers:
            start, end, _, _ = rng.choice(numbers)
            new = rng.choice(_EXTREMES) if rng.random() < 0.6 else f"1e{rng.randint(-320, 320)}"
            text = text[:start] + new + text[end:]
        elif kind == "token":
            i = rng.randrange(len(spans))
            start, end = spans[i][:2]
            how = rng.choice(["delete", "duplicate", "swap"])
            if how == "delete":
                text = text[:start] + text[end:]
            elif how == "duplicate":
                text = text[:end] + " " + text[start:end] + text[end:]
            elif i + 1 < len(spans):
                s2, e2 = spans[i + 1][:2]
                text = text[:start] + text[s2:e2] + text[end:s2] + text[start:end] + text[e2:]
        elif kind == "paren" and parens:
            start, end, _, _ = rng.choice(parens)
            if rng.random() < 0.5:
                text = text[:start] + text[end:]
            else:
                text = text[:start] + rng.choice("()") + text[start:]
        elif kind == "list" and parens:
            opens = [s for s in parens if s[2] is TokenKind.LPAREN]
            start = rng.choice(opens)[0]
            depth, end = 0, None
            for s, e, k, _ in spans:
                if s < start:
                    continue
                depth += 1 if k is TokenKind.LPAREN else -1 if k is TokenKind.RPAREN else 0
                if depth == 0:
                    end = e
                    break
            if end is not None:
                copies = rng.choice([1, 2, 10])
                text = text[:end] + (" " + text[start:end]) * copies + text[end:]
        elif kind == "name" and len(names) > 1:
            (start, end, _, _), (_, _, _, other) = rng.sample(names, 2)
            text = text[:start] + other + text[end:]
        elif kind == "file" and strings:
            start, end, _, _ = rng.choice(strings)
            text = text[:start] + f'"{rng.choice(_FILES)}"' + text[end:]
        elif kind == "byte":
            cut = rng.randrange(len(text) + 1)
            text = (
                text[:cut]
                + chr(rng.choice([0, 7, 0x7F, 0xFF, 0x85, rng.randrange(256)]))
                + text[cut:]
            )
    return text


def _render(scene: Path, out: Path, time_limit: float) -> tuple[str, str]:
    """Run the command line on one mutant; ``(outcome, stderr)``."""
    err = io.StringIO()
    argv = [str(scene), str(out), "--size", "16x16", "--spp", "1", "--workers", "1"]
    argv += ["--quiet", "--time-limit", str(time_limit)]
    with contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exit_:  # a usage error: not expected from a scene file
            status = exit_.code
        except Exception:  # anything escaping main is what the fuzzing looks for
            return "traceback", err.getvalue() + traceback.format_exc()
    if status in (130, 143):  # Ctrl-C at the fuzzer: main caught it; stop fuzzing
        raise KeyboardInterrupt
    text = err.getvalue()
    if "Traceback" in text:
        return "traceback", text
    if "encountered in" in text or "RuntimeWarning" in text:
        return "numeric", text
    if status == 0:
        return "rendered", text
    return ("located" if _LOCATED.search(text) else "refused"), text


def fuzz(
    scenes: list[Path], mutants: int, seed: int, keep: Path, time_limit: float
) -> Counter[str]:
    """Render ``mutants`` mutants of each scene; return how many ended in each outcome."""
    counts: Counter[str] = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for source in scenes:
            # The scene's folder (its meshes), plus the special files the "file" edits name.
            for item in source.parent.iterdir():
                if item.is_file() and not (work / item.name).exists():
                    os.symlink(item, work / item.name)
            for name, make in (("pipe.obj", os.mkfifo), ("folder.obj", os.mkdir)):
                if not (work / name).exists():
                    make(work / name)
            text = source.read_text(errors="surrogateescape")
            for i in range(mutants):
                rng = random.Random(f"{seed}:{source.name}:{i}")
                mutant = work / f"mutant-{source.stem}.scd"
                mutant.write_text(
                    mutate(text, rng, edits=rng.choice([1, 2, 3])), errors="surrogateescape"
                )
                outcome, stderr = _render(mutant, work / "out.png", time_limit)
                counts[outcome] += 1
                if outcome in ("traceback", "numeric"):
                    keep.mkdir(parents=True, exist_ok=True)
                    name = f"{source.stem}-{i}"
                    shutil.copy(mutant, keep / f"{name}.scd")
                    (keep / f"{name}.stderr").write_text(stderr)
    return counts


def main_cli(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.fuzz DIR``; exit status 1 if any mutant crashed."""
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.fuzz", description=__doc__.split("\n")[0]
    )
    p.add_argument("folder", type=Path, help="a folder of .scd files (e.g. ../shared/cs148/scenes)")
    p.add_argument("--mutants", type=int, default=100, help="mutants per scene (default: 100)")
    p.add_argument("--seed", type=int, default=18, help="the random seed (default: 18)")
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per mutant")
    p.add_argument("--keep", type=Path, default=Path("fuzz-failures"), help="where crashes go")
    p.add_argument("--only", nargs="*", default=None, help="scene file names to fuzz")
    args = p.parse_args(argv)
    scenes = sorted(args.folder.glob("*.scd"))
    if args.only:
        scenes = [s for s in scenes if s.name in args.only]
    counts = fuzz(scenes, args.mutants, args.seed, args.keep, args.time_limit)
    total = sum(counts.values())
    print(f"{total} mutants of {len(scenes)} scene(s), seed {args.seed}:", file=sys.__stdout__)
    for outcome in ("rendered", "located", "refused", "traceback", "numeric"):
        print(f"  {outcome:10s} {counts[outcome]}", file=sys.__stdout__)
    return 1 if counts["traceback"] or counts["numeric"] else 0


if __name__ == "__main__":
    sys.exit(main_cli())

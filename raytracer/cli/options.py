"""The command line's numbers: every numeric option's range, checked as it is parsed.

Each numeric option of ``python -m raytracer`` takes its value through one of
the argparse types here, which refuse a value outside the option's range
(docs/security.md, "The command line's numbers") before anything is read or
built. The ranges are the constants of :mod:`raytracer.limits`; what they
protect:

* a count that sizes an array (``--spp``, ``--light-samples``, the ``N`` of
  ``--frames``, ``--size``) is bounded so that no allocation is made from it
  beyond what the renderer can hold (a pixel's samples live in one tile);
* a number handed to the system or to NumPy (``--seed`` is a 64-bit key,
  ``--time-limit`` an interval timer) stays inside what they take, so no
  ``OverflowError`` comes from deep inside;
* a time or a rate (``--time``, ``--frames A:B``, ``--fps``) is finite and inside
  the supported range, so that the frame times and an animation's frame delays
  are representable.

A bad value is a usage error of one line, naming the option and its range:
:class:`Parser` prints argparse's message without the usage block.

Examples
--------
>>> whole(0, 10, "bounces")("11")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: expected 0 to 10 bounces, got 11
>>> square(1024, "samples per pixel")("16")
16
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from raytracer.core import limits
from raytracer.core.settings import SceneOptions

__all__ = [
    "Parser",
    "arguments",
    "glue_negative_values",
    "memory_advice",
    "real",
    "size",
    "square",
    "whole",
]

# A whole number as written on a command line: digits, at most a sign. Longer
# than this many digits it is beyond every range here (and int() refuses
# thousands of digits with a message of its own).
_DIGITS = 40
_WHOLE = re.compile(rf"\s*[+-]?\d{{1,{_DIGITS}}}\s*")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line: ``raytracer: error: ...``."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message`` as one line and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _whole_number(text: str) -> int:
    if not _WHOLE.fullmatch(text):
        shown = text if len(text) <= _DIGITS else text[:_DIGITS] + "..."
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{shown}'")
    return int(text)


def whole(low: int, high: int | None, what: str) -> Callable[[str], int]:
    """An argparse type: a whole number from ``low`` to ``high`` (None: no upper bound).

    Parameters
    ----------
    low, high : int
        The range, both included.
    what : str
        How messages call the unit ("bounces", "worker processes").
    """

    def parse(text: str) -> int:
        n = _whole_number(text)
        if n < low or (high is not None and n > high):
            span = f"at least {low:,}" if high is None else f"{low:,} to {high:,}"
            raise argparse.ArgumentTypeError(f"expected {_unit(span, what)}, got {n:,}")
        return n

    return parse


def square(high: int, what: str) -> Callable[[str], int]:
    """An argparse type: a perfect square from 1 to ``high``."""

    def parse(text: str) -> int:
        n = _whole_number(text)
        root = math.isqrt(n) if n > 0 else 0
        if n < 1 or root * root != n:
            raise argparse.ArgumentTypeError(
                f"{what} must be a perfect square (1, 4, 9, 16, ...), got {n:,}"
            )
        if n > high:
            raise argparse.ArgumentTypeError(
                f"expected at most {high:,} {what} ({math.isqrt(high)} x {math.isqrt(high)}),"
                f" got {n:,}"
            )
        return n

    return parse


def real(
    low: float, high: float, what: str, *, above: bool = False, symmetric: bool = False
) -> Callable[[str], float]:
    """An argparse type: a finite number from ``low`` to ``high``.

    Parameters
    ----------
    low, high : float
        The range; ``low`` itself is excluded with ``above``.
    what : str
        How messages call the unit ("seconds", "frames per second").
    above : bool
        Values must be greater than ``low``.
    symmetric : bool
        Say the range as "a magnitude up to ``high``" (for ``low = -high``).
    """

    def parse(text: str) -> float:
        shown = text if len(text) <= _DIGITS else text[:_DIGITS] + "..."
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got '{shown}'") from None
        if not (value > low if above else value >= low) or not value <= high:
            if symmetric:
                span = f"a magnitude up to {_number(high)}"
            elif above:
                span = f"more than {_number(low)} and at most {_number(high)}"
            else:
                span = f"{_number(low)} to {_number(high)}"
            raise argparse.ArgumentTypeError(f"expected {_unit(span, what)}, got '{shown}'")
        return value

    return parse


def _number(x: float) -> str:
    """``10,000,000`` for a whole number below 1e15, ``1e+50`` beyond, ``0.01`` for a fraction."""
    return f"{int(x):,}" if x == int(x) and abs(x) < 1e15 else f"{x:g}"


def _unit(span: str, what: str) -> str:
    return f"{span} {what}" if what else span


def size(text: str) -> tuple[int, int]:
    """An argparse type: ``WIDTHxHEIGHT``, each side up to :data:`~raytracer.core.limits.MAX_SIDE`.

    The pixels must also fit in memory (:func:`raytracer.core.limits.check_image_size`).
    """
    shown = text if len(text) <= _DIGITS else text[:_DIGITS] + "..."
    match = re.fullmatch(rf"\s*(\d{{1,{_DIGITS}}})\s*[xX]\s*(\d{{1,{_DIGITS}}})\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got '{shown}'")
    width, height = int(match[1]), int(match[2])
    if max(width, height) > limits.MAX_SIDE:
        raise argparse.ArgumentTypeError(
            f"expected sides of 1 to {limits.MAX_SIDE:,} pixels, got {width:,}x{height:,}"
        )
    try:
        limits.check_image_size((width, height))  # up front: the image alone must fit
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return width, height


def glue_negative_values(argv: Sequence[str], options: Sequence[str]) -> list[str]:
    """``--frames -1:1:5`` as ``--frames=-1:1:5``: a value of ``options`` may start with '-'.

    argparse takes an argument starting with '-' for an option unless it looks
    like a plain negative number, so a negative start time (legal: ``t`` is any
    number) would be refused. A value that starts with '-' and a digit or a
    point, after one of ``options``, is joined to it.

    Examples
    --------
    >>> glue_negative_values(["s.scd", "--frames", "-1:1:5", "--time", "-.5"], ["--frames"])
    ['s.scd', '--frames=-1:1:5', '--time', '-.5']
    """
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        if args[i] in options and i + 1 < len(args) and re.match(r"-[\d.]", args[i + 1]):
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
            continue
        if args[i] == "--":
            out.extend(args[i:])
            break
        out.append(args[i])
        i += 1
    return out


def arguments(argv: Sequence[str] | None) -> list[str]:
    """The command line's arguments (``sys.argv[1:]`` when None), negative values glued."""
    return glue_negative_values(sys.argv[1:] if argv is None else argv, ["--frames", "--time"])


def memory_advice(args: argparse.Namespace | None) -> str:
    """What to lower when a render runs out of memory: the options raised above their defaults.

    Examples
    --------
    >>> memory_advice(argparse.Namespace(frames=None, light_samples=16, spp=4))
    'a smaller --memory or --size'
    >>> memory_advice(argparse.Namespace(frames="0:1:9", light_samples=4096, spp=4))
    'fewer --frames, fewer --light-samples, or a smaller --memory or --size'
    """
    raised = []
    if args is not None:
        if getattr(args, "frames", None) is not None:
            raised.append("fewer --frames")
        if getattr(args, "light_samples", 16) > 16:
            raised.append("fewer --light-samples")
        if getattr(args, "spp", 4) > 4:
            raised.append("a smaller --spp")
    return ", ".join([*raised, ("or " if raised else "") + "a smaller --memory or --size"])


def scene_options_of(args: argparse.Namespace) -> SceneOptions:
    """The :class:`~raytracer.core.settings.SceneOptions` the command line asks for.

    Shared by every mode and tool that reads a scene from these options (a render,
    ``--frames``, ``python -m raytracer.explain`` and ``python -m raytracer.check``);
    an option a tool does not offer takes its default.
    """
    return SceneOptions(
        time=getattr(args, "time", 0.0),
        dialect=getattr(args, "dialect", "auto"),
        skip_unknown=getattr(args, "skip_unknown", False),
        include_path=tuple(getattr(args, "include_path", None) or ()),
        safe=getattr(args, "safe", False),
        smooth=getattr(args, "smooth", False),
        max_primitives=getattr(args, "max_primitives", None),
    )

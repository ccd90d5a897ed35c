"""Messages the way compilers print them: ``file:line:col: warning: text``.

The command line shows every warning and note of a render this way, one line each;
a message that carries no location is prefixed with ``raytracer:``.
"""

from __future__ import annotations

import re
import sys

from raytracer.core.errors import shorten_words

LOCATED = re.compile(r"^(?P<where>[^\n]*?:\d+:\d+): (?P<message>.*)$", re.DOTALL)


# NumPy's floating-point warnings ("overflow encountered in multiply"). The
# supported range (docs/robustness.md) is meant to rule them out; should one get
# through anyway, the user gets one sentence, not NumPy's words (once per process).
_NUMERIC = re.compile(r"(overflow|invalid value|divide by zero|underflow) encountered in")
_numeric = {"reported": False}


def reset() -> None:
    """Forget that a floating-point warning was shown (each render reports its own once)."""
    _numeric["reported"] = False


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print warnings compiler-style: ``file:line:col: warning: message``."""
    text = str(message)
    if issubclass(category, RuntimeWarning) and _NUMERIC.search(text):
        if _numeric["reported"]:
            return
        _numeric["reported"] = True
        text = (
            f"floating-point trouble while rendering ({_NUMERIC.search(text)[0]} NumPy): the"
            " scene goes beyond what the renderer supports (docs/robustness.md), and some"
            " pixels may be wrong"
        )
    match = LOCATED.match(text)
    if match:
        text = f"{match['where']}: warning: {match['message']}"
    else:
        text = f"raytracer: warning: {text}"
    print(shorten_words(text), file=sys.stderr if file is None else file)


def note(text: str) -> str:
    """``file:line:col: note: message``, compiler-style, for a located remark."""
    match = LOCATED.match(text)
    return f"{match['where']}: note: {match['message']}" if match else f"raytracer: note: {text}"

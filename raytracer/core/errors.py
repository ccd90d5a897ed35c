"""Errors and warnings, each naming where in a scene file it comes from.

Every problem with a scene file is reported as ``file:line:col: message`` so that
editors and terminals can jump to it. Errors stop the load; warnings are issued
with :func:`warnings.warn` and the load goes on (the course's own loader skipped
what it did not know, and the course's own scene files rely on that).
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Location:
    """A position in a scene file: 1-based line and column.

    Examples
    --------
    >>> str(Location("scene.scd", 3, 14))
    'scene.scd:3:14'
    """

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


class SceneError(Exception):
    """A scene file that cannot be rendered, with where the problem is.

    Parameters
    ----------
    message : str
        What is wrong, in a sentence without the location.
    where : Location or None
        Where it is; None when the problem is the file as a whole (e.g. it
        cannot be read).
    """

    def __init__(self, message: str, where: Location | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.where = where

    def __str__(self) -> str:
        if self.where is None:
            return self.message
        return f"{self.where}: {self.message}"


class SceneWarning(UserWarning):
    """Something in a scene file that is skipped or guessed at; rendering goes on.

    The text of the warning starts with the ``file:line:col`` of its cause.
    """


class RenderWarning(UserWarning):
    """A render setting that works, but not as well as the user may expect.

    For example float32 on a scene whose coordinates are too large for it.
    """


_LONG_WORD = re.compile(r"\S{201,}")


def shorten_words(text: str, most: int = 200) -> str:
    """``text`` with every run of more than ``most`` non-blank characters cut, with its length.

    The last guard before a message is printed: a name, a key or a number in a
    scene or an MTL file may be megabytes long, and a message quotes it.

    Examples
    --------
    >>> shorten_words("unknown key '" + "k" * 1000 + "'", most=10)
    "unknown key 'kkkk...(1,002 characters)"
    """
    pattern = _LONG_WORD if most == 200 else re.compile(rf"\S{{{most + 1},}}")
    return pattern.sub(lambda m: f"{m[0][: most // 2]}...({len(m[0]):,} characters)", text)

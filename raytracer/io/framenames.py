"""Names of numbered frames: ``orbit_{frame}.png``, ``f{frame:03d}.png``, ``f%04d.png``.

An animation written as numbered images names each frame by filling the frame field
of the output's name; a name without a field is one animation file (``.gif``).
"""

from __future__ import annotations

import re
from pathlib import Path

# The frame field of an output name: ``{frame}``, ``{frame:SPEC}`` or printf's ``%0Nd``.
FIELD = re.compile(r"\{frame(?::(?P<spec>[^{}]*))?\}|%(?P<width>0?\d*)d")


def has_frame_field(path: str | Path) -> bool:
    """Whether a file name holds a frame field (``{frame}``, ``{frame:SPEC}``, ``%04d``)."""
    return FIELD.search(Path(path).name) is not None


def frame_name(template: str, frame: int) -> str:
    """The file name of one frame: the template's frame field filled in.

    Examples
    --------
    >>> frame_name("orbit_{frame}.png", 7), frame_name("f{frame:03d}.png", 7)
    ('orbit_0007.png', 'f007.png')
    >>> frame_name("f%d.png", 7), frame_name("f%05d.png", 7)
    ('f7.png', 'f00007.png')
    """

    def fill(match: re.Match) -> str:
        if match.group(0).startswith("{"):
            spec = match["spec"]
            return format(frame, "04d" if spec is None else spec)
        return format(frame, f"{match['width']}d")

    return FIELD.sub(fill, template)

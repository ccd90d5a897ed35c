"""The ``--report`` picture: reference, student, signed difference, best mistake, side by side.

Each panel is scaled up by a whole factor (nearest neighbour, so pixels stay
pixels) to at least ``MIN_PANEL`` pixels tall, under a label drawn with
Pillow's built-in font. The difference is pbrt's ``falsecolor --plusminus``
idea: the student's image minus the reference, averaged over the channels,
red where the student's is brighter, blue where darker, black where equal,
scaled so that the largest difference is full strength (the label gives it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from raytracer.io.images import to_8bit

MIN_PANEL = 192
LABEL_HEIGHT = 16


def signed_difference(reference8: NDArray, student8: NDArray) -> tuple[NDArray, float]:
    """The false-colour difference ``(H, W, 3)`` uint8 and its full-strength value (0..1).

    Examples
    --------
    >>> r = np.zeros((1, 2, 3), np.uint8)
    >>> s = np.array([[[51] * 3, [0] * 3]], np.uint8)
    >>> image, scale = signed_difference(r, s)
    >>> image[0, 0].tolist(), image[0, 1].tolist(), round(scale, 3)
    ([255, 0, 0], [0, 0, 0], 0.2)
    """
    d = (student8.astype(np.float64) - reference8.astype(np.float64)).mean(axis=2) / 255.0
    scale = float(np.abs(d).max(initial=0.0))
    strength = np.abs(d) / scale if scale > 0 else np.zeros_like(d)
    out = np.zeros((*d.shape, 3))
    out[..., 0] = np.where(d > 0, strength, 0.0)
    out[..., 2] = np.where(d < 0, strength, 0.0)
    return to_8bit(out), scale


def report_image(result) -> NDArray:
    """The report of a :class:`raytracer.check.CheckResult` as an ``(H, W, 3)`` uint8 image."""
    reference8 = to_8bit(result.reference)
    diff8, scale = signed_difference(reference8, result.student8)
    panels = [
        ("reference", reference8),
        (f"student: {result.verdict}", result.student8),
        (f"difference (+-{255 * scale:.0f}/255)", diff8),
    ]
    if result.mistakes:
        best = result.mistakes[0]
        panels.append((f"{best.name} ({best.score:.2f})", best.render8))
    else:
        label = "a pass: nothing to explain" if result.passed else "no mistake explains it"
        panels.append((label, np.zeros_like(reference8)))
    height = reference8.shape[0]
    factor = max(1, -(-MIN_PANEL // height))
    return np.concatenate([_labelled(label, image, factor) for label, image in panels], axis=1)


def _labelled(label: str, image: NDArray, factor: int) -> NDArray:
    """``image`` scaled up by ``factor`` under a strip holding ``label``."""
    from PIL import Image, ImageDraw

    big = np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)
    strip = Image.new("RGB", (big.shape[1], LABEL_HEIGHT), (255, 255, 255))
    ImageDraw.Draw(strip).text((3, 2), label, fill=(0, 0, 0))
    gap = np.full((big.shape[0] + LABEL_HEIGHT, 4, 3), 255, np.uint8)
    panel = np.concatenate([np.asarray(strip), big], axis=0)
    return np.concatenate([panel, gap], axis=1)


def write_report(result, path: str | Path) -> None:
    """Write :func:`report_image` of ``result`` as a PNG (or whatever ``path`` names)."""
    from raytracer.io.images import png_bytes

    path = Path(path)
    image = report_image(result)
    if path.suffix.lower() == ".png":
        path.write_bytes(png_bytes(image))
    else:
        import imageio.v3 as iio

        iio.imwrite(path, image)

"""Checks shared by the tests that compare renders with the reference tracer on the
issues' bar: the linear colour within ``ACCEPT_TOLERANCE`` on at least ``ACCEPT_SHARE`` of
the compared pixels, and no NaN anywhere in the renderer's image."""

from __future__ import annotations

import numpy as np

ACCEPT_TOLERANCE, ACCEPT_SHARE = 2e-3, 0.98  # the issues' bar


def check_against_reference(image, reference, size, pixels=None) -> np.ndarray:
    """Check the bar for ``image`` (the whole render) against ``reference``.

    ``reference`` is the whole image, or with ``pixels`` (a list of ``(x, y)``) just
    those pixels, ``(P, 3)``. Returns the per-pixel max abs differences.
    """
    assert image.shape == (size[1], size[0], 3)
    assert not np.isnan(image).any() and np.isfinite(image).all()
    if pixels is not None:
        columns, rows = np.array(pixels).T
        image = image[rows, columns]
    diff = np.abs(image - reference).max(axis=-1)
    share = np.mean(diff <= ACCEPT_TOLERANCE)
    worst = np.unravel_index(np.argmax(diff), diff.shape)
    where = pixels[worst[0]] if pixels is not None else worst[::-1]
    assert share >= ACCEPT_SHARE, (
        f"only {share:.1%} of {diff.size} pixels within {ACCEPT_TOLERANCE}; "
        f"worst {diff.max():.3g} at (x, y) {where}"
    )
    return diff


def sample_pixels(size, count, box=None, seed=0) -> list[tuple[int, int]]:
    """About ``count`` pixels ``(x, y)`` drawn over the image, and as many inside ``box``.

    ``box`` is ``(x0, y0, x1, y1)``, inclusive; the draws are the same on every run. Pixels
    on the image's two diagonals are left out: in the course's room (square images, the
    camera on its axis) the seams where the walls meet lie in the planes x = +-y, and so do
    samples of those pixels, which the reference, with its plain epsilons, may draw dark
    (its docstring says so; SPEC.md section 3 lights them).
    """
    rng = np.random.default_rng(seed)
    width, height = size
    chosen = {divmod(int(i), height) for i in rng.choice(width * height, count, replace=False)}
    if box is not None:
        x0, y0, x1, y1 = box
        w, h = x1 - x0 + 1, y1 - y0 + 1
        inside = rng.choice(w * h, min(count, w * h), replace=False)
        chosen |= {(x0 + int(i) // h, y0 + int(i) % h) for i in inside}
    return sorted((x, y) for x, y in chosen if x != y and x + y != width - 1)

"""Which Phong term, scaled how, explains a student's image: a least-squares fit.

The contract render is the sum of its term images (:func:`raytracer.render_terms`:
ambient, diffuse, specular, reflection, refraction). A student's image ``s`` is
fitted as ``sum_k a_k T_k`` over every channel of every pixel, in linear colour
before clipping: an 8-bit image's channels at 255 are left out (the value
behind them is unknown), its 0s are kept (no renderer makes negative colours,
so 0 is a value, not a clip). ``a_k = 1`` for every k is the contract; a
student who doubled the highlight gets ``specular ~ 2``. The *explained* share
is ``1 - |s - fit|^2 / |s - reference|^2``: how much of the difference from
the reference the scaled terms account for; the residual's place is the term
whose pixels hold it most densely (its share of the residual over their share of
the image), e.g. "on the specular term (70% of it on 4% of the image)".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.integrator.loop import TERMS

# Where no term is above this (linear colour), a pixel is background.
BACKGROUND = 1e-6
# A term reaches a pixel where it adds more than this (linear colour): 1/255.
REACHES = 1 / 255


@dataclass(frozen=True)
class TermFit:
    """The scales of the term images that best explain an image.

    Attributes
    ----------
    scales : dict of str to float or None
        ``a_k`` per term name of :data:`raytracer.integrator.loop.TERMS`; None for a
        term that is zero everywhere the fit looks (it cannot be scaled).
    explained : float or None
        Share of the squared difference from the reference that the fit
        explains; None where there is no difference.
    residual_at : dict of str to (float, float)
        Per term, ``(share, area)``: the share of the fit's squared residual on
        the pixels the term reaches (more than 1/255 in some channel) and their
        share of the image; ``"background"`` for the pixels no term reaches.
        Most concentrated (share over area) first, among places holding at
        least half of the residual, then the others.
    """

    scales: dict[str, float | None]
    explained: float | None
    residual_at: dict[str, tuple[float, float]]

    def summary(self) -> str:
        """One line, e.g. ``specular x2.00; explains 99% of the difference; ...``."""
        changed = [
            f"{name} x{a:.2f}"
            for name, a in self.scales.items()
            if a is not None and abs(a - 1.0) > 0.05
        ]
        text = ", ".join(changed) if changed else "every term x1.00"
        if self.explained is not None:
            text += f"; explains {100 * max(self.explained, 0.0):.0f}% of the difference"
        if self.residual_at:
            where, (share, area) = next(iter(self.residual_at.items()))
            place = "on the background" if where == "background" else f"on the {where} term"
            text += (
                f"; the residual sits {place} ({100 * share:.0f}% of it on {100 * area:.0f}%"
                " of the image)"
            )
        return text


def fit_terms(
    terms: dict[str, NDArray], student: NDArray, *, clipped: NDArray | None = None
) -> TermFit:
    """Least-squares scales of the term images that best reproduce ``student``.

    Parameters
    ----------
    terms : dict of str to (H, W, 3) float
        The term images (at least the names of :data:`TERMS`).
    student : (H, W, 3) float
        The student's image in linear colour (an 8-bit one divided by 255).
    clipped : (H, W, 3) bool or None
        Channels to leave out (an 8-bit image's 255s); None keeps every one.

    Returns
    -------
    TermFit

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = {name: rng.random((4, 4, 3)) for name in TERMS}
    >>> s = 2 * t["specular"] + sum(t[n] for n in TERMS if n != "specular")
    >>> round(fit_terms(t, s).scales["specular"], 6)
    2.0
    """
    keep = np.ones(student.shape, dtype=bool) if clipped is None else ~clipped
    b = student[keep].astype(np.float64)
    columns, names = [], []
    for name in TERMS:
        column = terms[name][keep].astype(np.float64)
        if np.any(column != 0):
            columns.append(column)
            names.append(name)
    scales: dict[str, float | None] = dict.fromkeys(TERMS)
    reference = sum(terms[name] for name in TERMS)
    before = float(np.sum((b - reference[keep]) ** 2))
    if not names:
        return TermFit(scales, None, {})
    a = np.stack(columns, axis=1)
    solution, *_ = np.linalg.lstsq(a, b, rcond=None)
    for name, value in zip(names, solution, strict=True):
        scales[name] = float(value)
    fitted = sum(scales[n] * terms[n] for n in names)
    residual = np.where(keep, student - fitted, 0.0)
    after = float(np.sum(residual**2))
    explained = None if before == 0 else 1.0 - after / before
    return TermFit(scales, explained, _residual_at(terms, residual))


def _residual_at(terms: dict[str, NDArray], residual: NDArray) -> dict[str, tuple[float, float]]:
    """``(share, area)`` of the residual's energy per term's pixels (see :class:`TermFit`)."""
    energy = np.sum(residual**2, axis=2)
    total = float(energy.sum())
    if total == 0:
        return {}
    places = {name: (terms[name] > REACHES).any(axis=2) for name in TERMS}
    places["background"] = ~np.any(
        np.stack([(terms[name] > BACKGROUND).any(axis=2) for name in TERMS]), axis=0
    )
    found = {
        name: (float(energy[where].sum()) / total, float(where.mean()))
        for name, where in places.items()
        if where.any()
    }

    def order(item):
        share, area = item[1]
        return (share < 0.5, -share / area)

    return dict(sorted(found.items(), key=order))

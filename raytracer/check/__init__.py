"""``python -m raytracer.check SCENE IMAGE``: why a student's image differs from the contract.

:func:`check` renders the contract image of the scene at the student image's
size, compares the two in 8 bits and answers three questions:

* **the verdict** (:mod:`.compare`): ``pass`` where every channel is within
  1/255 outside at most ``max(4, 0.1%)`` of the pixels, not counting those the
  contract leaves undecided (:mod:`.stability`), else ``fail``; with the
  share of pixels off, the largest and mean error, SSIM and (where installed)
  FLIP;
* **the terms** (:mod:`.terms`): the least-squares scale of each Phong term
  image that best explains the student's image, and where the rest sits;
* **the mistakes** (:mod:`.diagnose`): which entries of the catalogue
  (:mod:`raytracer.integrator.mistakes`) explain it, best first, each with a score; none
  on a pass, and those that cannot show in this scene listed apart as
  indistinguishable.

:mod:`.report` draws the comparison as one picture; :mod:`.cli` is the
command line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from raytracer.check.compare import Difference, UnusableImage, difference, read_image
from raytracer.check.diagnose import Candidate, diagnose
from raytracer.check.stability import unstable_pixels
from raytracer.check.terms import TermFit, fit_terms
from raytracer.core.settings import RenderSettings
from raytracer.io.images import to_8bit
from raytracer.scene.model import Scene
from raytracer.world.model import World

__all__ = ["CheckResult", "UnusableImage", "check"]


@dataclass
class CheckResult:
    """What :func:`check` found.

    Attributes
    ----------
    verdict : str
        ``"pass"`` or ``"fail"``.
    difference : Difference
        The per-pixel numbers.
    terms : TermFit
        The term scales that best explain the student's image.
    mistakes : list of Candidate
        Mistakes that explain the image, best first (empty on a pass).
    indistinguishable : list of str or None
        Mistakes that make no visible difference in this scene (None on a pass:
        not worked out).
    reference : (H, W, 3) float
        The contract render.
    student8 : (H, W, 3) uint8
        The student's image.
    settings : RenderSettings
        Of the contract render.
    """

    verdict: str
    difference: Difference
    terms: TermFit
    mistakes: list[Candidate]
    indistinguishable: list[str] | None
    reference: NDArray
    student8: NDArray
    settings: RenderSettings = field(repr=False)

    @property
    def passed(self) -> bool:
        """Whether the verdict is ``pass``."""
        return self.verdict == "pass"

    def to_json(self) -> dict[str, Any]:
        """The result as JSON-ready values (the ``--json`` file)."""
        d = self.difference
        return {
            "verdict": self.verdict,
            "size": list(self.settings.size),
            "pixels_off": d.pixels_off,
            "pixels_off_count": d.pixels_off_count,
            "pixels_allowed": d.allowed,
            "pixels_excused": d.excused,
            "max_error": d.max_error,
            "mean_error": d.mean_error,
            "ssim": d.ssim,
            "flip": d.flip,
            "terms": self.terms.scales,
            "terms_explained": self.terms.explained,
            "residual_at": {
                name: {"share": share, "area": area}
                for name, (share, area) in self.terms.residual_at.items()
            },
            "mistakes": [{"name": c.name, "score": c.score} for c in self.mistakes],
            "indistinguishable": self.indistinguishable,
        }

    def summary(self) -> str:
        """A few lines for people."""
        d = self.difference
        pixels = self.student8.shape[0] * self.student8.shape[1]
        first = (
            f"{self.verdict}: {d.pixels_off_count} of {pixels} pixels off by more than 1/255"
            f" ({100 * d.pixels_off:.2f}%; {d.excused} of them undecided by the contract;"
            f" a pass allows {d.allowed});"
            f" max error {255 * d.max_error:.0f}/255, mean {255 * d.mean_error:.2f}/255"
        )
        if d.ssim is not None:
            first += f", SSIM {d.ssim:.4f}"
        if d.flip is not None:
            first += f", FLIP {d.flip:.4f}"
        lines = [first]
        if not self.passed:
            lines.append(f"terms: {self.terms.summary()}")
            if self.mistakes:
                ranked = ", ".join(f"{c.name} ({c.score:.2f})" for c in self.mistakes)
                lines.append(f"mistakes, best first: {ranked}")
            else:
                lines.append("mistakes: none of the catalogue explains it")
        if self.indistinguishable:
            lines.append(f"indistinguishable here: {', '.join(self.indistinguishable)}")
        return "\n".join(lines)


def check(
    scene: Scene | World | str | Path,
    image: NDArray | str | Path,
    settings: RenderSettings | None = None,
    **options: Any,
) -> CheckResult:
    """Compare a student's image with the contract render of a scene.

    Parameters
    ----------
    scene : Scene, World, str or Path
        The scene (a path is read with the default options).
    image : (H, W, 3) uint8 or float array, str or Path
        The student's image: 8-bit, or float linear colour (a ``.npy`` output).
    settings : RenderSettings or None
        Of the contract render (None: the renderer's defaults); its size is
        replaced by the image's.
    **options
        Fields of :class:`~raytracer.core.settings.RenderSettings` to change
        (``spp``, ``depth``, ``light_samples``, ...). A ``size`` must be the image's.

    Returns
    -------
    CheckResult

    Raises
    ------
    UnusableImage
        The image cannot be read, or its size is not the given ``size``.
    raytracer.SceneError
        The scene cannot be read.
    """
    from raytracer.jobs.render import as_world, render_terms

    student8, linear = _student(image)
    height, width = student8.shape[:2]
    asked = options.pop("size", None)
    if asked is not None and tuple(asked) != (width, height):
        raise UnusableImage(
            f"the image is {width}x{height}, not the {asked[0]}x{asked[1]} asked for"
        )
    settings = RenderSettings.of(settings, **options).replace(size=(width, height), mistake=None)
    world = as_world(scene)
    terms = render_terms(world, settings)
    reference = terms["beauty"]
    reference8 = to_8bit(reference)
    diff, unstable = difference(reference8, student8), None
    if not diff.passed:
        # Only now: four more renders find the pixels two correct renderers may differ in.
        unstable = unstable_pixels(world, settings, reference8)
        diff = difference(reference8, student8, unstable)
    if linear is None:
        fit = fit_terms(terms, student8 / 255.0, clipped=student8 == 255)
    else:
        fit = fit_terms(terms, linear)
    if diff.passed:
        # Nothing to explain, and the mistakes are not rendered (a folder of good
        # images costs one render each).
        return CheckResult("pass", diff, fit, [], None, reference, student8, settings)
    ranked, hidden = diagnose(world, settings, reference, student8, unstable)
    return CheckResult("fail", diff, fit, ranked, hidden, reference, student8, settings)


def _student(image: NDArray | str | Path) -> tuple[NDArray, NDArray | None]:
    """The student's image as 8-bit, and as float where it is one."""
    if isinstance(image, str | Path):
        return read_image(image)
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3:
        raise UnusableImage(f"expected an (H, W, 3) image, got shape {array.shape}")
    if array.dtype == np.uint8:
        return array, None
    linear = array.astype(np.float64)
    return to_8bit(linear), linear

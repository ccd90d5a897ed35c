"""Which catalogued mistakes explain a student's image, best first.

Each mistake of :data:`raytracer.integrator.mistakes.MISTAKES` is rendered once for the
scene and settings (the post-processing ones are applied to the cached
contract render, and a world transform that changes nothing in this world is
not rendered at all). A mistake whose render passes against the contract
render (:func:`raytracer.check.compare.matches`) cannot show in an image: it is
*indistinguishable* and never ranked. The others are scored by how much of the
student's difference from the contract their render accounts for, in 8 bits:

    score = 1 - sum soft(S - M)^2 / sum soft(S - C)^2,    soft(x) = sign(x) max(|x| - 1, 0)

with S, C, M the student's, the contract's and the mistake's 8-bit images: 1
when the mistake's render is the student's image to one level everywhere, 0
when it is no closer than the contract render, negative when further. The
dead zone of one level makes the score blind to the rounding by which two
implementations of the same mistake differ. The score of a noisy mistake
(:data:`NOISY`: ``no-ray-offset``'s acne) is also worked out on the images
blurred (a Gaussian of ``BLUR_SIGMA`` pixels), and the larger kept: acne matches
another implementation's in its local density (up to a factor,
:func:`explained_density`), not pixel by pixel; the blurred score counts only
as far as the student's difference is as speckled as the mistake's (its share of
energy off a 3x3 median, :func:`speckle`: a smooth darkening is not acne), and
never above :data:`NOISE_CAP`. Only
mistakes that explain at least 1% of the difference (:data:`MIN_SCORE`) are listed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from raytracer.check.compare import matches
from raytracer.core.settings import RenderSettings
from raytracer.integrator import mistakes
from raytracer.io.images import to_8bit
from raytracer.world.model import World

# Blur of the second comparison, in pixels: acne is a pattern of single pixels.
BLUR_SIGMA = 2.0

# The least score of a listed mistake: it explains at least 1% of the difference.
MIN_SCORE = 0.01

# Mistakes whose pattern is noise: they are compared blurred too.
NOISY = frozenset({"no-ray-offset"})
# How much less speckled than the mistake's own render a student's difference may be
# and still count as that noise in full: another renderer's acne may come in clumps.
SPECKLE_SLACK = 3.0
# The most a match of blurred noise may score: weaker evidence than a pixel-exact
# match, it never outranks a mistake whose render is the student's image to a level.
NOISE_CAP = 0.9

# Other readings of a catalogue entry that an implementation may have made; a
# mistake's score is the best over its readings.
READINGS: dict[str, tuple[Callable[[World, RenderSettings], World], ...]] = {
    "no-falloff": (mistakes.no_falloff_except_area,),
}


@dataclass(frozen=True)
class Candidate:
    """A mistake's 8-bit render and its score against the student's image."""

    name: str
    score: float
    render8: NDArray


def mistake_renders(
    world: World, settings: RenderSettings, correct: NDArray
) -> Iterator[tuple[str, NDArray]]:
    """Each catalogued mistake's float image (and each other reading's), by name.

    Parameters
    ----------
    world : World
    settings : RenderSettings
        Without a mistake.
    correct : (H, W, 3) float
        The contract render of ``world`` with ``settings``.

    Yields
    ------
    name : str
    image : (H, W, 3) float
        ``correct`` itself where the mistake changes nothing in this world.
    """
    from raytracer.jobs.render import render

    for name in mistakes.NAMES:
        mistake = mistakes.lookup(name)
        if mistake.stage == "image":
            yield name, mistake.make(correct)
            continue
        if mistake.stage == "world" and same_world(mistake.make(world, settings), world):
            yield name, correct
        else:
            yield name, render(world, settings.replace(mistake=name))
        for reading in READINGS.get(name, ()):
            changed = reading(world, settings)
            if not same_world(changed, world):
                yield name, render(changed, settings)


def same_world(a: World, b: World) -> bool:
    """Whether a transformed world renders as the original (same arrays, same shape kinds).

    A sphere set swapped for :class:`raytracer.integrator.mistakes.LinearNormalSphereSet`
    is the same where it holds no ellipsoid (its round spheres are unchanged).
    """
    parts = [(a.materials, b.materials), (a.camera, b.camera), (a.lights, b.lights)]
    parts += list(zip(a.lights.kinds, b.lights.kinds, strict=True))
    for x, y in parts:
        for f in fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            if isinstance(u, np.ndarray) and not np.array_equal(u, v):
                return False
    for x, y in zip(a.shapes, b.shapes, strict=True):
        if type(x) is type(y):
            continue
        if any(getattr(s, "kernel", None) is mistakes.LINEAR_NORMAL for s in x.shapes(0)):
            return False
    return True


def explained(student: NDArray, correct: NDArray, mistake: NDArray) -> float:
    """``1 - sum soft(S - M)^2 / sum soft(S - C)^2`` on float arrays of 8-bit levels."""

    def energy(d: NDArray) -> float:
        return float(np.sum(np.maximum(np.abs(d) - 1.0, 0.0) ** 2))

    before = energy(student - correct)
    if before == 0:
        return 0.0
    return 1.0 - energy(student - mistake) / before


def score(
    student8: NDArray,
    correct8: NDArray,
    mistake8: NDArray,
    *,
    noisy: bool = False,
    unstable: NDArray | None = None,
) -> float:
    """How well a mistake's render explains the student's image (see the module docstring).

    ``noisy``: the mistake's pattern is noise (:data:`NOISY`), also compared blurred.
    ``unstable``: ``(H, W)`` bool, pixels left out (taken as the contract's in all three).
    """
    from skimage.filters import gaussian

    s, c, m = (x.astype(np.float64) for x in (student8, correct8, mistake8))
    if unstable is not None:
        s[unstable], m[unstable] = c[unstable], c[unstable]
    sharp = explained(s, c, m)
    if not noisy:
        return sharp

    def blur(x: NDArray) -> NDArray:
        return gaussian(x, sigma=BLUR_SIGMA, channel_axis=2, preserve_range=True)

    blurred = explained_density(blur(s), blur(c), blur(m))
    # Only a difference that is speckled like the mistake's may be explained by its
    # density: a smooth change (a light gone, no-ambient's darkening) has next to no
    # energy off its 3x3 median, acne a large share (clumpier acne a smaller one).
    likeness = min(1.0, SPECKLE_SLACK * speckle(s - c) / max(speckle(m - c), 1e-12))
    return max(sharp, min(blurred * likeness, NOISE_CAP))


def explained_density(student: NDArray, correct: NDArray, mistake: NDArray) -> float:
    """:func:`explained` with the mistake's difference scaled by the best ``a`` in ``[0, 2]``.

    Noise such as acne has a density that depends on the implementation's
    rounding (one renderer's self-hits are half of its shadow rays, another's
    nearly all): blurred, the student's difference is the mistake's times the
    ratio of the densities.
    """
    d = student - correct
    e = mistake - correct
    norm = float(np.sum(e * e))
    a = 1.0 if norm == 0 else float(np.clip(np.sum(d * e) / norm, 0.0, 2.0))
    return explained(student, correct, correct + a * e)


def speckle(d: NDArray) -> float:
    """Share of the energy of an ``(H, W, 3)`` difference image off its 3x3 median.

    The median keeps edges and smooth changes and removes isolated pixels, so the
    share is near 0 for a change of shading or geometry and large for noise.
    """
    from scipy.ndimage import median_filter  # scikit-image's own dependency

    total = float(np.sum(d * d))
    if total == 0:
        return 0.0
    fine = d - median_filter(d, size=(3, 3, 1), mode="nearest")
    return float(np.sum(fine * fine)) / total


def diagnose(
    world: World,
    settings: RenderSettings,
    correct: NDArray,
    student8: NDArray,
    unstable: NDArray | None = None,
) -> tuple[list[Candidate], list[str]]:
    """The mistakes that explain ``student8``, best first, and those no image can show.

    Parameters
    ----------
    world : World
    settings : RenderSettings
        Those of the contract render, without a mistake.
    correct : (H, W, 3) float
        The contract render.
    student8 : (H, W, 3) uint8
    unstable : (H, W) bool or None
        Pixels the contract leaves undecided (:mod:`raytracer.check.stability`):
        not counted, nor scored.

    Returns
    -------
    ranked : list of Candidate
        Mistakes scoring at least :data:`MIN_SCORE`, best first (each once, at its best reading).
    indistinguishable : list of str
        Mistakes whose every render passes against the contract render.
    """
    correct8 = to_8bit(correct)
    best: dict[str, Candidate] = {}
    visible: set[str] = set()
    for name, image in mistake_renders(world, settings, correct):
        render8 = to_8bit(image)
        if matches(render8, correct8, unstable):
            continue
        visible.add(name)
        value = score(student8, correct8, render8, noisy=name in NOISY, unstable=unstable)
        candidate = Candidate(name, value, render8)
        if name not in best or candidate.score > best[name].score:
            best[name] = candidate
    listed = (c for c in best.values() if c.score >= MIN_SCORE)
    ranked = sorted(listed, key=lambda c: (-c.score, c.name))
    hidden = [name for name in mistakes.NAMES if name not in visible]
    return ranked, hidden

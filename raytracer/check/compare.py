"""A student's image against the contract render: the pass rule and the per-pixel numbers.

Everything is compared in 8 bits, the way both images reach a course: the
contract render is quantised exactly as the renderer writes a ``.png``
(``round(clip(c, 0, 1) * 255)``, :func:`raytracer.integrator.film.to_8bit`), and a
student's ``.npy`` (float) image is quantised the same way.

The pass rule (:attr:`Difference.passed`): a pixel is *off* when any of its
channels differs by more than ``TOLERANCE`` (1/255); the image passes when at
most ``max(MIN_ALLOWED, ALLOWED_FRACTION x pixels)`` pixels are off, not
counting those the contract leaves undecided (:mod:`raytracer.check.stability`:
a millionth of a pixel's move of the samples changes them). One level of
slack absorbs rounding at the ``x.5`` boundaries of 8-bit quantisation, where
two correct renderers may round a value computed in another order either way;
the few pixels beyond absorb samples that graze a silhouette or a shadow edge,
whose hit or miss depends on the last bit. A deterministic course render leaves
no other room: any bug of the catalogue moves far more pixels than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from raytracer.io.images import to_8bit

# A channel may differ by this many 8-bit levels and still count as equal.
TOLERANCE = 1
# The share of pixels that may be off in a passing image, and the fewest allowed.
ALLOWED_FRACTION = 0.001
MIN_ALLOWED = 4


class UnusableImage(ValueError):
    """The student's image cannot be read or compared (exit status 2)."""


def read_image(path: str | Path) -> tuple[NDArray, NDArray | None]:
    """A student's image as 8-bit RGB, and its float values when it has them.

    Parameters
    ----------
    path : str or Path
        ``.png``, ``.jpg``, ``.ppm`` and whatever else imageio reads (8-bit, or
        16-bit scaled to 8; an alpha channel is dropped, grey is repeated), or ``.npy``: an
        ``(H, W, 3)`` float image, the renderer's unclipped output.

    Returns
    -------
    rgb8 : (H, W, 3) uint8
    linear : (H, W, 3) float64 or None
        The unclipped values of a ``.npy`` image; None for 8-bit files.

    Raises
    ------
    UnusableImage
        The file is missing or unreadable, or not an RGB image.
    """
    path = Path(path)
    try:
        if path.suffix.lower() == ".npy":
            linear = np.load(path, allow_pickle=False).astype(np.float64)
            if linear.ndim != 3 or linear.shape[2] != 3:
                raise UnusableImage(f"{path}: expected an (H, W, 3) array, got {linear.shape}")
            return to_8bit(linear), linear
        import imageio.v3 as iio

        # From bytes: imageio leaves the file open when no plugin can read it.
        data = path.read_bytes()
        image = np.asarray(iio.imread(data, extension=path.suffix.lower() or None))
    except UnusableImage:
        raise
    except Exception as error:  # every reader's failure is one kind here
        raise UnusableImage(f"{path}: cannot read the image ({error})") from None
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.dtype == np.uint16:  # a 16-bit PNG: to 8 bits, as its writer scaled it
        image = np.rint(image / 257.0).astype(np.uint8)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise UnusableImage(
            f"{path}: expected an 8-bit RGB image, got shape {image.shape} of {image.dtype}"
        )
    return np.ascontiguousarray(image[:, :, :3]), None


def allowed_pixels(pixels: int) -> int:
    """How many pixels a passing image of ``pixels`` pixels may have off.

    Examples
    --------
    >>> allowed_pixels(48 * 48), allowed_pixels(512 * 512)
    (4, 262)
    """
    return max(MIN_ALLOWED, math.floor(ALLOWED_FRACTION * pixels))


def off_pixels(a8: NDArray, b8: NDArray) -> NDArray:
    """``(H, W)`` bool: pixels where some channel differs by more than :data:`TOLERANCE`."""
    return (np.abs(a8.astype(np.int16) - b8.astype(np.int16)) > TOLERANCE).any(axis=2)


def matches(a8: NDArray, b8: NDArray, unstable: NDArray | None = None) -> bool:
    """Whether two 8-bit images are equal under the pass rule (``unstable`` pixels not counted)."""
    off = off_pixels(a8, b8)
    if unstable is not None:
        off &= ~unstable
    return int(off.sum()) <= allowed_pixels(off.size)


@dataclass(frozen=True)
class Difference:
    """How far a student's 8-bit image is from the reference.

    Attributes
    ----------
    pixels_off : float
        Share of pixels with some channel off by more than :data:`TOLERANCE`.
    pixels_off_count : int
    allowed : int
        Pixels the pass rule allows off.
    excused : int
        Pixels off that the contract leaves undecided
        (:func:`raytracer.check.stability.unstable_pixels`): not counted.
    max_error, mean_error : float
        Largest and mean absolute channel difference, as a fraction of 1.
    ssim : float or None
        Structural similarity (scikit-image; None for images under 3 pixels).
    flip : float or None
        NVIDIA's mean FLIP error, where ``flip_evaluator`` is installed.
    """

    pixels_off: float
    pixels_off_count: int
    allowed: int
    max_error: float
    mean_error: float
    ssim: float | None
    flip: float | None
    excused: int = 0

    @property
    def passed(self) -> bool:
        """The pass rule: at most :attr:`allowed` pixels off, the excused ones not counted."""
        return self.pixels_off_count - self.excused <= self.allowed


def difference(
    reference8: NDArray, student8: NDArray, unstable: NDArray | None = None
) -> Difference:
    """The numbers of :class:`Difference` for two ``(H, W, 3)`` uint8 images.

    ``unstable``: ``(H, W)`` bool, the pixels whose being off is excused.
    """
    off = off_pixels(reference8, student8)
    error = np.abs(reference8.astype(np.float64) - student8.astype(np.float64)) / 255.0
    return Difference(
        pixels_off=float(off.mean()),
        pixels_off_count=int(off.sum()),
        allowed=allowed_pixels(off.size),
        max_error=float(error.max(initial=0.0)),
        mean_error=float(error.mean()),
        ssim=ssim(reference8, student8),
        flip=flip(reference8, student8),
        excused=0 if unstable is None else int((off & unstable).sum()),
    )


def ssim(reference8: NDArray, student8: NDArray) -> float | None:
    """Mean SSIM of two 8-bit RGB images, with the largest odd window up to 7 that fits."""
    from skimage.metrics import structural_similarity

    side = min(reference8.shape[:2])
    window = min(7, side if side % 2 else side - 1)
    if window < 3:
        return None
    value = structural_similarity(
        reference8, student8, channel_axis=2, data_range=255, win_size=window
    )
    return float(value)


def flip(reference8: NDArray, student8: NDArray) -> float | None:
    """Mean FLIP (LDR) of the student's image, or None without ``flip_evaluator``.

    The optional extra ``flip`` installs NVIDIA's maintained package.
    """
    try:
        import flip_evaluator
    except ImportError:
        return None
    reference = reference8.astype(np.float32) / 255.0
    student = student8.astype(np.float32) / 255.0
    try:
        _, mean, _ = flip_evaluator.evaluate(reference, student, "LDR")
    except (TypeError, ValueError, RuntimeError):  # another version's interface: no number
        return None
    return float(mean)

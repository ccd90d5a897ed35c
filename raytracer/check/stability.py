"""Which pixels the contract leaves undecided: those a millionth of a pixel can change.

Where a sample ray meets a discontinuity of the image (a silhouette, a shadow's
edge, a seam, or a ray that glass bends so sharply that its path is chaotic), two
correct renderers may each take either side by rounding: their images then
differ there by a whole sample's share, however carefully both are written. Such
a pixel shows itself by changing when every sample moves by ``SHIFT`` pixels,
far below any deliberate change of the sample positions (``samples-at-corners``
moves them by a quarter of a pixel): :func:`unstable_pixels` renders the image
with the sample grid moved that little in four directions and marks the pixels
that change. The pass rule does not count them, and the mistakes' scores leave
them out.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from raytracer.core.settings import RenderSettings
from raytracer.io.images import to_8bit
from raytracer.world.model import World

# How far (in pixels) the sample grid is moved to find the undecided pixels.
SHIFT = 1e-6
# The moves: right, left, down, up.
MOVES = ((SHIFT, 0.0), (-SHIFT, 0.0), (0.0, SHIFT), (0.0, -SHIFT))


def moved_world(world: World, settings: RenderSettings, dx: float, dy: float) -> World:
    """``world`` with its viewport moved: every sample ``dx`` pixels right, ``dy`` down."""
    rig = world.camera
    along_u = rig.lower_right - rig.lower_left
    along_v = rig.upper_left - rig.lower_left
    shift = along_u * (dx / settings.width) - along_v * (dy / settings.height)
    corners = ("lower_left", "lower_right", "upper_left", "upper_right")
    return replace(world, camera=replace(rig, **{c: getattr(rig, c) + shift for c in corners}))


def unstable_pixels(world: World, settings: RenderSettings, reference8: NDArray) -> NDArray:
    """``(H, W)`` bool: pixels some move of :data:`MOVES` changes by more than one level.

    Parameters
    ----------
    world : World
    settings : RenderSettings
        Of the contract render (without a mistake).
    reference8 : (H, W, 3) uint8
        The contract render in 8 bits.
    """
    from raytracer.jobs.render import render

    unstable = np.zeros(reference8.shape[:2], dtype=bool)
    base = reference8.astype(np.int16)
    for dx, dy in MOVES:
        moved = to_8bit(render(moved_world(world, settings, dx, dy), settings)).astype(np.int16)
        unstable |= (np.abs(moved - base) > 1).any(axis=2)
    return unstable

"""``explain(scene, pixel)``: render one pixel with a recorder, and return its ray tree.

The pixel is rendered by the renderer's own integrator
(:func:`raytracer.integrator.loop.render_tile`) as a tile of that one pixel, from the
same job a render prepares (:func:`raytracer.jobs.render.prepare_job`: the world in
the render's dtype, its effects plan, its aggregate). That gives the value a
whole render writes for the pixel, because what a tile computes for a pixel does
not depend on the tile's other pixels:

* the camera rays of a pixel are a function of its place in the image
  (:func:`raytracer.integrator.camera.camera_rays`: ``u`` and ``v`` from the tile's offset
  plus the sample's place in the pixel; with ``--jitter`` the offsets are drawn
  from the seed and the sample's flat index among all the image's samples);
* an area light's jitter is drawn from the shading point's coordinates, the
  light and the sample (the integrator's ``_area_jitter``), not from its place
  in a tile;
* every other pass is element-wise over rays, with one exception in the last
  bit: NumPy picks the order in which it adds along an axis by the shape of the
  array, so the mean of a pixel's samples (:func:`raytracer.integrator.film.box_reduce`
  on a tile one pixel wide) and the sum over an area light's samples (with
  eight or more samples, at a bounce where the batch has one hit) may round
  differently, by about one unit in the last place of float64 (1e-16). That is
  2^29 times below what the ``.npy`` output (float32) holds, so the pixel's
  colour is the rendered one to its precision (the tests check equality); the
  renderer's own tiles differ from each other the same way (docs/explain.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from raytracer.core.settings import RenderSettings
from raytracer.explain.record import Recorder
from raytracer.explain.tree import PixelTree
from raytracer.integrator.camera import Tile
from raytracer.integrator.loop import render_tile
from raytracer.io.images import to_8bit
from raytracer.jobs.render import prepare_job
from raytracer.scene.model import Scene
from raytracer.world.model import World


def explain(
    scene: Scene | World | str | Path,
    pixel: tuple[int, int],
    settings: RenderSettings | None = None,
    **options: Any,
) -> PixelTree:
    """The ray tree of one pixel, as a render with the same settings computes it.

    Parameters
    ----------
    scene : Scene, World, str or Path
        As for :func:`raytracer.render` (a path is read with the defaults; read
        it yourself, or pass a World, for other options such as ``smooth``).
    pixel : (int, int)
        ``(x, y)``: column and row, from the top left, as in the image file.
    settings : RenderSettings or None
        The render's settings (None: the defaults).
    **options
        Fields of :class:`~raytracer.core.settings.RenderSettings` to change (``size``,
        ``spp``, ``depth``, ``light_samples``, ``jitter``, ``seed``, ``dtype``,
        ``transmission``...).

    Returns
    -------
    PixelTree

    Raises
    ------
    ValueError
        A pixel outside the image.

    Examples
    --------
    >>> from raytracer.scene import parse_scene
    >>> scene = parse_scene('''(Material m (color 1 0 0) (ma 0.5))
    ...   (Sphere s (material m)) (Light a (type 0) (color 1 1 1)) (Camera c)
    ...   (G g (I c1 c) (I a1 a) (I s1 s (T 0 0 5))) (Render g)''')
    >>> tree = explain(scene, (4, 4), size=(8, 8), spp=1)
    >>> tree.samples[0].hit.name, tree.color.tolist(), tree.rgb8.tolist()
    ('s1', [0.5, 0.0, 0.0], [128, 0, 0])
    """
    return explain_pixels(scene, [pixel], settings, **options)[0]


def explain_pixels(
    scene: Scene | World | str | Path,
    pixels: Iterable[tuple[int, int]],
    settings: RenderSettings | None = None,
    **options: Any,
) -> list[PixelTree]:
    """:func:`explain` for several pixels of one render, the scene prepared once.

    Parameters
    ----------
    scene, settings, **options
        As for :func:`explain`.
    pixels : iterable of (int, int)
        ``(x, y)`` of each pixel.

    Returns
    -------
    list of PixelTree
        In the order of ``pixels``.
    """
    settings = RenderSettings.of(settings, **options)
    pixels = [(int(x), int(y)) for x, y in pixels]
    for x, y in pixels:
        if not (0 <= x < settings.width and 0 <= y < settings.height):
            raise ValueError(
                f"pixel {x},{y} is outside the {settings.width}x{settings.height} image "
                f"(x from 0 to {settings.width - 1}, y from 0 to {settings.height - 1})"
            )
    job = prepare_job(scene, settings)
    trees = []
    for x, y in pixels:
        recorder = Recorder(job.world, job.aggregate)
        tile = Tile(x, y, 1, 1)
        images = render_tile(job.world, job.aggregate, job.plan, settings, tile, recorder=recorder)
        color = images["beauty"][0, 0]
        trees.append(
            PixelTree(
                pixel=(x, y),
                samples=recorder.samples(settings.spp),
                color=color,
                rgb8=to_8bit(color),
                spp=settings.spp,
                depth=settings.depth,
                ambient_light=job.world.lights.ambient.astype(np.float64),
            )
        )
    return trees

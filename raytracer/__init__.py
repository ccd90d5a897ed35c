"""raytracer: a reference Whitted ray tracer in pure Python, vectorised with NumPy.

The public surface:

* :func:`load_scene` / :func:`parse_scene`: ``.scd`` files to a scene model;
* :func:`flatten`: the scene model to world arrays;
* :func:`render` and :func:`render_terms`: images, and their per-term parts,
  with the options of :class:`RenderSettings`;
* :func:`render_frames`: the images of an animation, frame by frame
  (:mod:`raytracer.jobs.frames`);
* :func:`cast_rays`: nearest hits of any rays against a scene;
* :mod:`raytracer.integrator.shading`: the Phong terms as array functions, the ones the
  renderer itself calls.
"""

# The start-up guard first: Ctrl-C while NumPy imports ends `python -m raytracer` quietly.
import raytracer.core.startup  # noqa: F401
from raytracer.accel.aggregate import Aggregate
from raytracer.accel.cast import cast_rays
from raytracer.core.errors import RenderWarning, SceneError, SceneWarning
from raytracer.core.hits import SurfaceHits
from raytracer.core.settings import RenderSettings, SceneOptions
from raytracer.integrator import shading
from raytracer.jobs.frames import render_frames
from raytracer.jobs.render import render, render_full, render_terms
from raytracer.scene import load_scene, parse_scene
from raytracer.world.model import World, flatten

__version__ = "0.1.0"

__all__ = [
    "Aggregate",
    "RenderSettings",
    "RenderWarning",
    "SceneError",
    "SceneOptions",
    "SceneWarning",
    "SurfaceHits",
    "World",
    "cast_rays",
    "flatten",
    "load_scene",
    "parse_scene",
    "render",
    "render_frames",
    "render_full",
    "render_terms",
    "shading",
]

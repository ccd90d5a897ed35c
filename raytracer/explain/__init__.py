"""Explain one pixel: the ray tree the renderer traced for it, with the course's formula.

``python -m raytracer.explain SCENE --pixel X,Y`` (pbrt's ``--pixel``, with the
numbers of the Phong sum filled in): for each sample of the pixel, what its
camera ray hit (the instance and the ``file:line:col`` of its command), the
ambient term, per light its visibility and its Lambertian and specular terms
with the numbers that make them, the reflected and transmitted rays with their
weights, and each ray's colour; then the pixel's value and its 8 bits. See
docs/explain.md.

The modules, by concern:

* :mod:`~raytracer.explain.record`: the recorder the integrator reports to;
* :mod:`~raytracer.explain.tree`: the tree (nodes, light terms) and its JSON;
* :mod:`~raytracer.explain.run`: :func:`explain` (and :func:`explain_pixels`), a pixel
  rendered with a recorder;
* :mod:`~raytracer.explain.text`: the text for people;
* :mod:`~raytracer.explain.cli`: the command line.
"""

from raytracer.explain.run import explain, explain_pixels
from raytracer.explain.tree import Hit, LightTerm, Node, PixelTree

__all__ = ["Hit", "LightTerm", "Node", "PixelTree", "explain", "explain_pixels"]

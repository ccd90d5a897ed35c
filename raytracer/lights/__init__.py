"""Light kinds: where each light is, what it gives a shading point, and its shadow rays.

One module per kind (:mod:`raytracer.lights.registry` says what a kind gives);
importing the package registers the built-in kinds here, in the order the
integrator adds their light (which fixes the image's sums to the last bit):
ambient, directional, point, spot, area.
"""

from raytracer.lights import ambient, area, directional, point, registry, spot

for _module in (ambient, directional, point, spot, area):
    registry.register(_module.KIND)

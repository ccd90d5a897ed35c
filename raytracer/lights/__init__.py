"""Light kinds: where each light is, what it gives a shading point, and its shadow rays.

One module per kind (:mod:`raytracer.lights.registry` says what a kind gives). The
built-in kinds are imported and registered the first time the registry is asked
for its kinds (a scene is read or flattened), in the order of :data:`BUILT_IN`.
"""

import importlib

# The built-in kinds' modules, in the order the integrator adds their light (which
# fixes the image's sums to the last bit); kinds registered from outside follow.
BUILT_IN = ("ambient", "directional", "point", "spot", "area")


def built_in_kinds() -> list:
    """The built-in kinds' :class:`~raytracer.lights.registry.LightKind` entries, in order."""
    return [importlib.import_module(f"raytracer.lights.{name}").KIND for name in BUILT_IN]

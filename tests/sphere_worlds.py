"""Worlds of unit spheres built straight from ``(S, 3, 4)`` maps, for the geometry tests.

Exact control over every matrix, with no scene file in between; the inverses are
taken as :func:`raytracer.world.model.flatten` takes them.
"""

from __future__ import annotations

import numpy as np

from raytracer.shapes.sphere_set import SphereSet
from raytracer.world.model import CameraRig, LightSet, MaterialTable, World


def make_world(world_from_object, dtype=np.float64) -> World:
    """A world of unit spheres under ``(S, 3, 4)`` maps: no triangles, one material,
    no lights, the camera at the origin."""
    w = np.asarray(world_from_object, dtype=np.float64).reshape(-1, 3, 4)
    linear_inv = np.linalg.inv(w[:, :, :3])
    offset = -np.einsum("sij,sj->si", linear_inv, w[:, :, 3])
    world = World(
        shapes=(
            SphereSet(
                w,
                np.concatenate([linear_inv, offset[:, :, None]], axis=2),
                np.zeros(len(w), np.intp),
            ),
        ),
        materials=MaterialTable(("m",), np.ones((1, 3)), *[np.zeros(1)] * 8),
        lights=LightSet(np.zeros(3)),
        camera=CameraRig(*[np.zeros(3)] * 5),
    )
    return world.astype(dtype)

"""Ambient lights (``(type 0)`` Stanford, ``(type 3)`` Berkeley): together, the ambient light A.

An ambient light has no place and casts no shadow: the colours of all of them
add up to the ``A`` of the Phong model's ambient term (docs/contract.md section 3),
whatever their transforms. Its set shines on nothing directly (``count`` 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.lights import registry
from raytracer.lights.base import LightArrays


@dataclass(frozen=True)
class AmbientLights(LightArrays):
    """``ambient (3,)``: the sum of the ambient lights' colours, in placement order."""

    ambient: NDArray
    kind = "ambient"


class AmbientCollector:
    """The ambient lights' colours, summed in placement order."""

    def __init__(self) -> None:
        self.total = np.zeros(3)

    def add(self, light, matrix: NDArray, instance) -> None:
        """One light instance placed by the ``(4, 4)`` world matrix."""
        self.total = self.total + np.asarray(light.color, dtype=np.float64)

    def finish(self) -> AmbientLights:
        """The lights added so far, as the kind's set."""
        return AmbientLights(self.total)


KIND = registry.LightKind("ambient", {"stanford": 0, "berkeley": 3}, collector=AmbientCollector)

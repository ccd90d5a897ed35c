"""Which command of the scene file put each primitive and each light into the world.

The flattener (:func:`raytracer.world.model.flatten`) places primitives kind by kind,
instance by instance, in file order; a :class:`Placement` keeps, per kind, the
instances placed and how many primitives each added, so that a global primitive
id (what a nearest-hit query returns) can be turned back into the instance that
made it, and the ``file:line:col`` of its ``(I ...)`` command. Lights are kept
the same way, one instance per row of the world's :class:`~raytracer.world.model.LightSet`.

It serves messages about one primitive (:mod:`raytracer.explain` names what a ray
hit); nothing in the renderer's passes reads it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from raytracer.scene import model


@dataclass(frozen=True)
class Placement:
    """The instances that placed a world's primitives and lights.

    Attributes
    ----------
    primitives : dict of str to ((K,) int64, tuple of Instance)
        Per primitive kind (``"sphere"``, ``"triangle"``, ...): the number of
        primitives placed up to and including each of its K instances, and the
        instances, in the order the kind's primitives are numbered.
    lights : dict of str to tuple of Instance
        Per light kind (its registry name), the instance of each light, in the order
        of the kind's light set.
    """

    primitives: Mapping[str, tuple[NDArray, tuple[model.Instance, ...]]]
    lights: Mapping[str, tuple[model.Instance, ...]]

    @classmethod
    def of(
        cls,
        primitives: Mapping[str, tuple[Sequence[int], Sequence[model.Instance]]],
        lights: Mapping[str, Sequence[model.Instance]],
    ) -> Placement:
        """A placement from the flattener's lists (the counts as an array, 8 bytes each)."""
        return cls(
            {
                kind: (np.asarray(ends, dtype=np.int64), tuple(insts))
                for kind, (ends, insts) in primitives.items()
            },
            {kind: tuple(insts) for kind, insts in lights.items()},
        )

    def primitive(self, kind: str, index: int) -> tuple[model.Instance, int] | None:
        """The instance that placed primitive ``index`` of ``kind``, and its index in it.

        Parameters
        ----------
        kind : str
            The primitive kind (:attr:`raytracer.shapes.base.ShapeSet.kind`).
        index : int
            The primitive's index among that kind's (its global id minus the
            kind's first id, :meth:`raytracer.world.model.World.first_ids`).

        Returns
        -------
        (Instance, int) or None
            The instance, and which of its primitives it is (a mesh's triangle
            number; 0 for a sphere); None if unknown.
        """
        ends, insts = self.primitives.get(kind, (np.zeros(0, np.int64), ()))
        at = int(np.searchsorted(ends, index, side="right"))
        if index < 0 or at >= len(insts):
            return None
        return insts[at], index - (int(ends[at - 1]) if at else 0)

    def light(self, kind: str, index: int) -> model.Instance | None:
        """The instance of light ``index`` of a kind (``"point"``, ``"area"``, ...)."""
        insts = self.lights.get(kind, ())
        return insts[index] if 0 <= index < len(insts) else None

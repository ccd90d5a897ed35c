"""What the integrator tells a recorder, pass by pass: the interface, not a recorder.

:func:`raytracer.integrator.loop.render_tile` takes an optional ``recorder`` and, when
one is given, calls it at a few named points with the arrays the passes already
have; with none (every ordinary render) nothing is called and nothing is
computed for it. The calls come in this order, once per bounce:

1. :meth:`PassRecorder.bounce`: the bounce's rays and their nearest hits;
2. :meth:`PassRecorder.surface`: the hit records of the rays that hit, and the
   colour C at each;
3. per light (per block of hits for an area light): :meth:`PassRecorder.light`,
   then, if some hit may see it, :meth:`PassRecorder.shadow_rays` for the shadow
   rays traced and :meth:`PassRecorder.visible`; then, if some hit sees it,
   :meth:`PassRecorder.fresh` and :meth:`PassRecorder.terms` around the light's
   terms;
4. :meth:`PassRecorder.shaded`: the ambient term and the light sums of every hit.

Indices are those of the integrator's compacted arrays at that point: a hit's
index among the bounce's hits, an entry's among a light's entries (one per hit,
or per (sample, hit) pair of an area light's block, sample-major). While a
recorder is given, bounce rays carry ``RayBatch.parent`` and ``RayBatch.via``
(the hit each left, and how). :class:`raytracer.explain.record.Recorder` is the
one implementation: it builds a pixel's ray tree.
"""

from __future__ import annotations

from typing import Protocol

from numpy.typing import NDArray

from raytracer.core.hits import Hits, SurfaceHits
from raytracer.core.rays import RayBatch, ShadowBatch
from raytracer.lights.base import LightSample


class PassRecorder(Protocol):
    """The calls :func:`raytracer.integrator.loop.render_tile` makes to a recorder."""

    def bounce(self, rays: RayBatch, hits: Hits) -> None:
        """A bounce's rays (``parent`` and ``via`` set) and their nearest hits, misses included."""

    def surface(self, at: SurfaceHits, color: NDArray) -> None:
        """The hit records of the bounce's hits and their colours C, ``(3, M)``."""

    def light(self, kind: str, index: int, light: LightSample, cos_nl: NDArray) -> None:
        """Light ``index`` of ``kind`` seen from the hits: ``n.l`` per entry."""

    def shadow_rays(self, shadow: ShadowBatch, entries: NDArray) -> None:
        """The shadow rays traced, one for each of the light's ``entries``."""

    def visible(self, visible: NDArray, passed: NDArray | None) -> None:
        """The entries that see the light and the share that passes (None: all of it)."""

    def fresh(self, terms: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """Zeroed arrays like ``terms``, the ``(diffuse, specular)`` sums, for one light."""
        ...

    def terms(self, into: tuple[NDArray, NDArray], sums: tuple[NDArray, NDArray]) -> None:
        """One light's terms ``into`` the fresh arrays: keep them and add them to ``sums``."""

    def shaded(self, ambient: NDArray, diffuse: NDArray, specular: NDArray) -> None:
        """The ambient term and the light sums of the bounce's hits, each ``(3, M)``."""

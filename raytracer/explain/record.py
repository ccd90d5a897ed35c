"""The recorder: what the integrator tells it, pass by pass, kept as a ray tree.

:func:`raytracer.integrator.loop.render_tile` takes an optional ``recorder`` and calls
it at a few named points (:class:`raytracer.integrator.recording.PassRecorder`) with the
arrays it already has (nothing is computed for the recorder that the render
would not compute, and without one nothing is called at all):

* :meth:`Recorder.bounce`: a bounce's rays (sample, parent hit, how they left it)
  and their nearest hits, before the misses are dropped;
* :meth:`Recorder.surface`: the hit records, with the colour C at each hit;
* :meth:`Recorder.light`: a light as seen from the hits (``n.l`` per hit or
  per (sample, hit) pair of an area light);
* :meth:`Recorder.shadow_rays` and :meth:`Recorder.visible`: the shadow rays
  traced, and which of them reach the light and how much passes;
* :meth:`Recorder.fresh` and :meth:`Recorder.terms`: the light's terms go into
  zeroed arrays, which the recorder keeps and then adds to the integrator's sums
  (``x + 0 = x``: the sums are the same);
* :meth:`Recorder.shaded`: the ambient term and the local colour of every hit.

A recorder is meant for a tile of one pixel (a few rays): it keeps a Python
object per ray. The only query it makes itself is, for shadow rays the
integrator found blocked, which primitive blocks them (a name for the text);
that never enters a colour.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.accel.aggregate import Aggregate
from raytracer.core.hits import Hits, SurfaceHits
from raytracer.core.rays import REFLECTION, REFRACTION, RayBatch, Rays, ShadowBatch
from raytracer.explain.tree import Hit, LightTerm, Material, Node
from raytracer.integrator.recording import PassRecorder
from raytracer.lights.base import LightSample
from raytracer.world.model import World

VIA = {0: None, REFLECTION: "reflected", REFRACTION: "transmitted"}
# The material's coefficients a node keeps (columns of the MaterialTable).
COEFFICIENTS = ("ma", "ml", "ms", "msp", "msm", "mr", "mt")

# Nearest-hit queries along a shadow ray, at most, to get past the primitive it
# excludes (the one its hit point is on) and transparent ones to an opaque one.
_BLOCKER_STEPS = 8


class Recorder(PassRecorder):
    """Keeps the ray tree of the rays of a tile (meant for one pixel).

    Parameters
    ----------
    world : World
        The world the tile is rendered from (in the render's dtype).
    aggregate : Aggregate
        Its primitives: used to name what blocks a shadow ray.
    """

    def __init__(self, world: World, aggregate: Aggregate) -> None:
        self.world = world
        self.aggregate = aggregate
        self.nodes: list[Node] = []  # every ray, in the order they were traced
        self._hits: list[Node] = []  # the nodes of the current bounce's hits
        self._first = world.first_ids()
        # The light being shaded: its term per hit, and how its entries map to them.
        self._terms: list[LightTerm] = []
        self._hit_of: NDArray = np.zeros(0, np.intp)
        self._sample_of: NDArray = np.zeros(0, np.intp)

    # ---- the integrator's calls -------------------------------------------------------

    def bounce(self, rays: RayBatch, hits: Hits) -> None:
        """A bounce's rays and their nearest hits (misses included)."""
        previous, self._hits = self._hits, []
        for i in range(rays.size):
            node = Node(sample=int(rays.sample[i]), depth=rays.depth, via=VIA[int(rays.via[i])])
            self.nodes.append(node)
            if rays.parent[i] >= 0:
                setattr(previous[rays.parent[i]], node.via, node)
            if hits.prim[i] >= 0:
                node.hit = self._hit(int(hits.prim[i]), float(hits.t[i]))
                self._hits.append(node)

    def surface(self, at: SurfaceHits, color: NDArray) -> None:
        """The hit records of the current bounce's hits, and their colours ``(3, M)``."""
        m = self.world.materials
        for j, node in enumerate(self._hits):
            node.hit.point, node.hit.normal = _column(at.point, j), _column(at.normal, j)
            node.hit.view = _column(at.view, j)
            k = int(at.material[j])
            node.material = Material(
                name=m.names[k],
                color=_column(color, j),
                **{name: float(getattr(m, name)[k]) for name in COEFFICIENTS},
            )

    def light(self, kind: str, index: int, light: LightSample, cos_nl: NDArray) -> None:
        """A light as seen from the hits: ``cos_nl`` per entry (hit, or (sample, hit) pair)."""
        name, where = self._light_name(kind, index)
        n = light.samples if light.block is not None else 1
        if light.block is None:
            hits = np.arange(len(self._hits))
            self._hit_of, self._sample_of = hits, np.zeros_like(hits)
        else:
            m = light.block.stop - light.block.start
            hits = np.arange(light.block.start, light.block.stop)
            entry = np.arange(n * m)
            self._hit_of, self._sample_of = light.block.start + entry % m, entry // m
        to_light = np.broadcast_to(light.to_light, (3, len(cos_nl)))
        intensity = np.broadcast_to(light.intensity, (3, len(cos_nl)))
        if light.attenuation is not None:
            intensity = intensity * light.attenuation
        self._terms = []
        for j in hits:
            mine = np.flatnonzero(self._hit_of == j)  # sample by sample
            term = LightTerm(
                name,
                where,
                kind,
                n,
                cos_nl=np.asarray(cos_nl[mine], dtype=np.float64),
                to_light=np.asarray(to_light[:, mine], dtype=np.float64),
                intensity=np.asarray(intensity[:, mine], dtype=np.float64),
                traced=np.zeros(n, dtype=bool),
                passed=np.zeros(n),
                blocker=[None] * n,
                through=[None] * n,
            )
            self._hits[j].lights.append(term)
            self._terms.append(term)

    def shadow_rays(self, shadow: ShadowBatch, entries: NDArray) -> None:
        """The shadow rays traced for ``entries`` of the current light."""
        opaque, clear = self._blockers(shadow)
        first = int(self._hit_of[0]) if len(self._hit_of) else 0
        for ray, e in enumerate(entries):
            term = self._terms[int(self._hit_of[e]) - first]
            s = int(self._sample_of[e])
            term.traced[s] = True
            term.blocker[s] = self._name(opaque[ray])
            term.through[s] = self._name(clear[ray])

    def visible(self, visible: NDArray, passed: NDArray | None) -> None:
        """The entries of the current light that reach it, and how much passes (None: all)."""
        first = int(self._hit_of[0]) if len(self._hit_of) else 0
        for k, e in enumerate(visible):
            term = self._terms[int(self._hit_of[e]) - first]
            s = int(self._sample_of[e])
            term.passed[s] = 1.0 if passed is None else float(passed[k])

    def fresh(self, terms: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """Zeroed arrays like the integrator's ``(diffuse, specular)`` sums."""
        return np.zeros_like(terms[0]), np.zeros_like(terms[1])

    def terms(self, into: tuple[NDArray, NDArray], sums: tuple[NDArray, NDArray]) -> None:
        """Keep the current light's terms ``into`` per hit, then add them to ``sums``."""
        first = int(self._hit_of[0]) if len(self._hit_of) else 0
        for j, term in enumerate(self._terms, start=first):
            term.diffuse = _column(into[0], j)
            term.specular = _column(into[1], j)
        for total, part in zip(sums, into, strict=True):
            total += part

    def shaded(self, ambient: NDArray, diffuse: NDArray, specular: NDArray) -> None:
        """The ambient term and the local colour ``(3, M)`` of the current bounce's hits."""
        local = ambient + diffuse + specular  # the integrator's expression
        for j, node in enumerate(self._hits):
            node.ambient = _column(ambient, j)
            node.local = _column(local, j)

    # ---- the tree ---------------------------------------------------------------------

    def samples(self, count: int) -> list[Node]:
        """The tree of each of ``count`` samples, colours added up (a missing ray: a miss)."""
        for node in reversed(self.nodes):  # children come after their parents
            node.add_up()
        roots: list[Node | None] = [None] * count
        for node in self.nodes:
            if node.depth == 0:
                roots[node.sample] = node
        # A camera ray through a viewport point at the eye is never traced: black.
        return [
            node if node is not None else Node(sample=s, depth=0) for s, node in enumerate(roots)
        ]

    # ---- names ------------------------------------------------------------------------

    def _hit(self, prim: int, t: float) -> Hit:
        """A :class:`Hit` of global primitive ``prim``, named after its instance."""
        s = int(np.searchsorted(self._first, prim, side="right")) - 1
        kind = self.world.shapes[s].kind
        part = prim - self._first[s]
        placed = (
            None if self.world.placement is None else self.world.placement.primitive(kind, part)
        )
        if placed is None:
            return Hit(prim, kind, part, f"{kind} {part}", "", "", t)
        inst, part = placed
        return Hit(prim, kind, part, inst.name, str(inst.where), inst.target, t)

    def _light_name(self, kind: str, index: int) -> tuple[str, str]:
        placement = self.world.placement
        inst = None if placement is None else placement.light(kind, index)
        if inst is None:
            return f"{kind} light {index}", ""
        return inst.name, str(inst.where)

    def _blockers(self, shadow: ShadowBatch) -> tuple[NDArray, NDArray]:
        """The first opaque and the first transparent primitive on each shadow ray.

        Nearest-hit queries stepped along each ray's segment, past its excluded
        primitive and past transparent ones (``mt > 0``), until an opaque one.

        Returns
        -------
        opaque, clear : (N,) intp
            Global primitive ids, -1 where there is none.
        """
        mt = self.world.materials.mt[self.aggregate.material]
        t_min, t_max = (np.array(v) for v in shadow.segments())
        opaque, clear = np.full(shadow.size, -1), np.full(shadow.size, -1)
        todo = np.arange(shadow.size)
        for _ in range(_BLOCKER_STEPS):
            if not todo.size:
                break
            rays = Rays(
                shadow.origins_of(todo), shadow.direction[:, todo], t_min[todo], t_max[todo]
            )
            hits = self.aggregate.intersect_closest(rays)
            found = hits.prim >= 0
            excluded = -2 if shadow.exclude is None else shadow.exclude[todo]
            counts = found & (hits.prim != excluded)
            solid = counts & (mt[np.maximum(hits.prim, 0)] == 0)
            opaque[todo[solid]] = hits.prim[solid]
            glass = counts & ~solid & (clear[todo] < 0)
            clear[todo[glass]] = hits.prim[glass]
            go_on = found & ~solid
            t_min[todo[go_on]] = hits.t[go_on]
            todo = todo[go_on]
        return opaque, clear

    def _name(self, prim: int) -> str | None:
        """The instance name of global primitive ``prim`` (None for -1)."""
        return None if prim < 0 else self._hit(int(prim), 0.0).name


def _column(v: NDArray, j: int) -> NDArray:
    """Column ``j`` of a ``(3, N)`` array (or its one shared column) as ``(3,)`` float64."""
    v = np.asarray(v)
    return np.array(v[:, j if v.shape[1] > 1 else 0], dtype=np.float64)

"""Counters and timers of a render: rays per kind, seconds per pass.

A :class:`Stats` travels with each tile (also to and from worker processes) and
tiles' stats add up. ``--stats PATH`` writes :meth:`Stats.to_json`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

RAY_KINDS = ("camera", "shadow", "bounce", "refraction")


@dataclass
class Stats:
    """Rays traced per kind and seconds spent per pass."""

    rays: Counter = field(default_factory=Counter)
    seconds: Counter = field(default_factory=Counter)
    # Shadow rays again, by the kind of light they serve (directional, point, ...).
    shadow_by_light: Counter = field(default_factory=Counter)
    # Shadows settled without a ray, by light kind: a sampled light's (sample, hit)
    # pairs at hits that see all of the light or none of it (raytracer.lights.penumbra).
    decided_by_light: Counter = field(default_factory=Counter)

    def count(self, kind: str, n: int, *, light: str | None = None) -> None:
        """Add ``n`` rays of ``kind`` (one of :data:`RAY_KINDS`); shadow rays name their light."""
        self.rays[kind] += int(n)
        if light is not None:
            self.shadow_by_light[light] += int(n)

    def decided(self, n: int, *, light: str) -> None:
        """Add ``n`` shadows of a ``light`` kind settled without tracing a ray."""
        self.decided_by_light[light] += int(n)

    @contextmanager
    def timer(self, name: str):
        """Time a block and add its wall-clock seconds to pass ``name``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def merge(self, other: Stats) -> None:
        """Add another tile's counts and times to these."""
        self.rays.update(other.rays)
        self.seconds.update(other.seconds)
        self.shadow_by_light.update(other.shadow_by_light)
        self.decided_by_light.update(other.decided_by_light)

    @property
    def total_rays(self) -> int:
        """Rays of every kind."""
        return sum(self.rays.values())

    def to_json(
        self,
        effects: list[str],
        wall: float | None = None,
        *,
        light_kinds: Sequence[str] = (),
        **extra,
    ) -> dict:
        """A JSON-ready dict: ``{"rays": ..., "effects": ..., "seconds": ...}``.

        The per-light counts name every kind of ``light_kinds`` (0 for one
        without any), then any other kind counted.
        """
        kinds = list(dict.fromkeys([*light_kinds, *self.shadow_by_light, *self.decided_by_light]))
        out = {
            "rays": {k: int(self.rays.get(k, 0)) for k in RAY_KINDS},
            "effects": list(effects),
            "seconds": {k: round(v, 6) for k, v in sorted(self.seconds.items())},
        }
        out["rays"]["total"] = self.total_rays
        out["shadow_rays_by_light"] = {k: int(self.shadow_by_light.get(k, 0)) for k in kinds}
        out["shadows_decided_without_rays"] = {
            k: int(self.decided_by_light.get(k, 0)) for k in kinds
        }
        if wall is not None:
            out["seconds"]["total"] = round(wall, 6)
        out.update(extra)
        return out

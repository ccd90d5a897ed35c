"""Counters and timers of a render (:mod:`raytracer.core.stats`): they add up over tiles."""

from __future__ import annotations

import json
import pickle

from raytracer.core.stats import RAY_KINDS, Stats


def test_counts_add_up_and_shadow_rays_name_their_light():
    stats = Stats()
    stats.count("camera", 10)
    stats.count("shadow", 4, light="point")
    stats.count("shadow", 3, light="point")
    assert stats.rays["shadow"] == 7 and stats.shadow_by_light["point"] == 7
    assert stats.total_rays == 17


def test_tiles_merge_into_one_and_survive_a_trip_to_a_worker():
    a, b = Stats(), Stats()
    a.count("camera", 5)
    b.count("camera", 6)
    b.count("bounce", 2)
    with b.timer("closest"):
        pass
    a.merge(pickle.loads(pickle.dumps(b)))
    assert a.rays["camera"] == 11 and a.rays["bounce"] == 2
    assert a.seconds["closest"] >= 0.0


def test_the_json_report_lists_every_ray_kind():
    stats = Stats()
    stats.count("refraction", 3)
    report = stats.to_json(["shadows"], wall=1.5, plan="plan text")
    assert set(RAY_KINDS) < set(report["rays"]) and report["rays"]["total"] == 3
    assert report["seconds"]["total"] == 1.5 and report["plan"] == "plan text"
    json.dumps(report)  # plain JSON types only

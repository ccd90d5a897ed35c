"""raytracer.core.rays: ray batches own their compaction and keep shared origins shared."""

import numpy as np

from raytracer.core.rays import RayBatch, Rays, ShadowBatch, pick


def batch(n=5):
    return RayBatch(
        origin=np.zeros((3, 1)),
        direction=np.tile([[0.0], [0.0], [-1.0]], (1, n)),
        t_min=0.0,
        t_max=np.inf,
        throughput=np.linspace(0.1, 0.5, n),
        sample=np.arange(n) * 10,
        depth=2,
    )


def test_take_gathers_every_per_ray_field_and_keeps_the_rest():
    rays = batch()
    kept = rays.take(np.array([1, 4]))
    assert isinstance(kept, RayBatch)
    assert kept.size == 2 and kept.shared_origin and kept.origin is rays.origin
    assert kept.sample.tolist() == [10, 40]
    assert kept.throughput.tolist() == [rays.throughput[1], rays.throughput[4]]
    assert kept.t_min == 0.0 and kept.depth == 2


def test_take_of_every_ray_is_the_batch_itself():
    rays = batch()
    kept = rays.take(np.arange(rays.size))
    assert kept.direction is rays.direction and kept.sample is rays.sample


def test_per_ray_origins_and_ranges_are_gathered():
    rays = Rays(np.arange(12.0).reshape(3, 4), np.ones((3, 4)), np.arange(4.0), 10 + np.arange(4.0))
    kept = rays.take(np.array([0, 2]))
    assert kept.origin.tolist() == [[0.0, 2.0], [4.0, 6.0], [8.0, 10.0]]
    assert kept.t_min.tolist() == [0.0, 2.0] and kept.t_max.tolist() == [10.0, 12.0]
    t_min, t_max = kept.segments()
    assert t_min.shape == t_max.shape == (2,)


def test_shadow_batches_keep_their_light_and_gather_what_they_ignore():
    d = np.tile([[1.0], [0.0], [0.0]], (1, 3))
    rays = ShadowBatch(
        np.zeros((3, 1)), d, 0.0, 1.0, light_position=np.zeros((3, 1)), exclude=np.arange(3)
    )
    kept = rays.take(np.array([2]))
    assert kept.exclude.tolist() == [2] and kept.light_position is rays.light_position
    along = ShadowBatch(np.zeros((3, 3)), d, 0.0, np.inf, light_direction=d[:, 0])
    assert along.take(np.array([0, 1])).light_direction is along.light_direction


def test_pick_of_a_subset_copies_and_of_all_is_identity():
    v = np.arange(6.0).reshape(2, 3)
    assert pick(v, np.array([2])).tolist() == [[2.0], [5.0]]
    assert pick(v, np.arange(3)) is v

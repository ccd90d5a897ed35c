"""Camera rays through the four-corner viewport, exactly as SPEC.md section 2 places them.

u = (x + (i + 0.5)/k) / W,    v = 1 - (y + (j + 0.5)/k) / H
P(u, v) = (1-u)[(1-v) LL + v UL] + u[(1-v) LR + v UR],   direction = P - e
"""

import numpy as np
import pytest

from raytracer.integrator.camera import BLOCK, Tile, block_order, camera_rays
from raytracer.world.model import CameraRig


def rig(eye, ll, lr, ul, ur):
    return CameraRig(*(np.array(p, dtype=float) for p in (eye, ll, lr, ul, ur)))


# A skewed, non-planar viewport and an eye off the origin: no symmetry hides a mix-up.
SKEWED = rig((0.1, 0.2, 0.3), (-1, -2, -3), (2, -1, -3.5), (-1.5, 1, -2), (1, 2, -2.5))
# The unit square at z = -1 seen from the origin: a ray's direction gives back (u, v).
SQUARE = rig((0, 0, 0), (0, 0, -1), (1, 0, -1), (0, 1, -1), (1, 1, -1))


def expected_direction(r, x, y, i, j, k, size):
    """The unit direction of sample (i, j) of pixel (x, y) by SPEC.md's formula."""
    width, height = size
    u = (x + (i + 0.5) / k) / width
    v = 1 - (y + (j + 0.5) / k) / height
    p = (1 - u) * ((1 - v) * r.lower_left + v * r.upper_left) + u * (
        (1 - v) * r.lower_right + v * r.upper_right
    )
    d = p - r.eye
    return d / np.linalg.norm(d)


def sample_index(tile, k, x, y, i, j):
    """Flat index of sample (i, j) of image pixel (x, y) in the tile's sub-pixel image."""
    row = (y - tile.y0) * k + j
    column = (x - tile.x0) * k + i
    return row * tile.width * k + column


def direction_of(direction, sample, index):
    (at,) = np.flatnonzero(sample == index)
    return direction[:, at]


@pytest.mark.parametrize("k", [1, 2, 3])
def test_sample_directions_follow_the_spec_formula(k):
    size = (7, 5)
    tile = Tile(2, 1, 4, 3)  # a tile inside the image: offsets must be added
    origin, direction, sample = camera_rays(SKEWED, tile, size, k)
    assert origin.ravel().tolist() == [0.1, 0.2, 0.3]
    assert direction.shape == (3, tile.pixels * k * k)
    for x, y, i, j in [(2, 1, 0, 0), (5, 3, k - 1, k - 1), (3, 2, k // 2, 0), (4, 1, 0, k - 1)]:
        got = direction_of(direction, sample, sample_index(tile, k, x, y, i, j))
        np.testing.assert_allclose(
            got, expected_direction(SKEWED, x, y, i, j, k, size), rtol=0, atol=1e-15
        )


def test_every_sample_of_a_whole_image_is_where_the_spec_puts_it():
    size, k = (5, 4), 2
    tile = Tile(0, 0, *size)
    _, direction, sample = camera_rays(SKEWED, tile, size, k)
    for x in range(size[0]):
        for y in range(size[1]):
            for i in range(k):
                for j in range(k):
                    got = direction_of(direction, sample, sample_index(tile, k, x, y, i, j))
                    want = expected_direction(SKEWED, x, y, i, j, k, size)
                    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_pixel_rows_run_from_the_top_and_columns_from_the_left():
    # On the unit square, u grows to the right and v = 1 at the top edge.
    _, d, s = camera_rays(SQUARE, Tile(0, 0, 2, 2), (2, 2), 1)
    top_left = direction_of(d, s, 0)
    bottom_right = direction_of(d, s, 3)
    u = lambda v: -v[0] / v[2]  # noqa: E731
    w = lambda v: -v[1] / v[2]  # noqa: E731
    assert (u(top_left), w(top_left)) == pytest.approx((0.25, 0.75), abs=1e-15)
    assert (u(bottom_right), w(bottom_right)) == pytest.approx((0.75, 0.25), abs=1e-15)


def test_directions_are_unit_length_and_the_origin_is_shared():
    origin, direction, _ = camera_rays(SKEWED, Tile(0, 0, 9, 6), (9, 6), 2)
    assert origin.shape == (3, 1)
    np.testing.assert_allclose(np.linalg.norm(direction, axis=0), 1.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "rows, cols, block", [(1, 1, 8), (8, 8, 8), (16, 24, 8), (13, 29, 8), (7, 5, 2), (10, 3, 4)]
)
def test_block_order_is_a_permutation(rows, cols, block):
    order = block_order(rows, cols, block)
    assert order.shape == (rows * cols,)
    assert np.array_equal(np.sort(order), np.arange(rows * cols))


def test_block_order_visits_whole_blocks_one_after_another():
    order = block_order(16, 16, BLOCK)
    first = order[: BLOCK * BLOCK]
    y, x = np.divmod(first, 16)
    # The first BLOCK^2 indices are exactly the top-left block, row by row.
    assert y.max() < BLOCK and x.max() < BLOCK
    assert first.tolist() == [r * 16 + c for r in range(BLOCK) for c in range(BLOCK)]


def test_sample_indices_cover_the_tile_once():
    tile, k = Tile(3, 2, 11, 7), 3
    _, _, sample = camera_rays(SKEWED, tile, (20, 20), k)
    assert np.array_equal(np.sort(sample), np.arange(tile.pixels * k * k))


def test_sample_indices_map_back_to_their_sub_pixels():
    # On the unit square, each ray's (u, v) says which sub-pixel it belongs to.
    size, k = (6, 5), 3
    tile = Tile(0, 0, *size)
    _, d, sample = camera_rays(SQUARE, tile, size, k)
    u, v = -d[0] / d[2], -d[1] / d[2]
    sub_column = np.floor(u * size[0] * k).astype(int)
    sub_row = np.floor((1 - v) * size[1] * k).astype(int)
    assert np.array_equal(sub_row * size[0] * k + sub_column, sample)


def test_jittered_samples_stay_inside_their_cells():
    size, k = (6, 5), 2
    tile = Tile(0, 0, *size)
    _, d, sample = camera_rays(SQUARE, tile, size, k, jitter_seed=7)
    u, v = -d[0] / d[2], -d[1] / d[2]
    row, column = np.divmod(sample, size[0] * k)
    cell_u = u * size[0] * k - column  # position inside the sub-pixel, in [0, 1]
    cell_v = (1 - v) * size[1] * k - row
    tiny = 1e-12
    assert np.all((cell_u > -tiny) & (cell_u < 1 + tiny))
    assert np.all((cell_v > -tiny) & (cell_v < 1 + tiny))
    # And they really moved: not all at the cell centres.
    assert np.abs(cell_u - 0.5).max() > 0.1 and np.abs(cell_v - 0.5).max() > 0.1


def test_the_same_seed_gives_the_same_rays():
    tile = Tile(0, 0, 4, 4)
    a = camera_rays(SKEWED, tile, (4, 4), 2, jitter_seed=3)
    b = camera_rays(SKEWED, tile, (4, 4), 2, jitter_seed=3)
    c = camera_rays(SKEWED, tile, (4, 4), 2, jitter_seed=4)
    assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert not np.array_equal(a[1], c[1])


def test_a_viewport_point_at_the_eye_gives_a_zero_direction_not_nan():
    eye = (1.0, 2.0, 3.0)
    degenerate = rig(eye, eye, eye, eye, eye)
    _, direction, _ = camera_rays(degenerate, Tile(0, 0, 3, 2), (3, 2), 2)
    assert np.all(direction == 0.0)


def test_rays_come_in_the_requested_precision():
    origin, direction, _ = camera_rays(SKEWED, Tile(0, 0, 4, 4), (4, 4), 2, dtype=np.float32)
    assert origin.dtype == np.float32 and direction.dtype == np.float32
    _, d64, _ = camera_rays(SKEWED, Tile(0, 0, 4, 4), (4, 4), 2)
    np.testing.assert_allclose(direction, d64, rtol=0, atol=1e-7)

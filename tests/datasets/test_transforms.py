"""Augmentation keeps images and rectangles aligned; network input shapes and normalisation."""

import numpy as np
import pytest

from drake_manip.datasets.base import GraspSample
from drake_manip.datasets.transforms import (
    affine_warp,
    augment_matrix,
    crop,
    random_augment,
    rotate,
    transform_points,
    zoom,
)

RECT = np.array([[[10.0, 20.0], [40.0, 20.0], [40.0, 30.0], [10.0, 30.0]]])


def make_sample(height=64, width=64, seed=0, rectangles=RECT):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.5, 1.0, size=(height, width)).astype(np.float32)
    depth[0, 0] = np.nan
    return GraspSample(
        rgb=rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8),
        depth=depth, rectangles=rectangles, object_id="o", image_id="i",
        negatives=rectangles[:, ::-1] + 1.0,
    )


def test_rotation_by_90_degrees_turns_counter_clockwise():
    sample = make_sample()
    turned = rotate(sample, np.pi / 2)
    np.testing.assert_array_equal(turned.rgb, np.rot90(sample.rgb))
    np.testing.assert_array_equal(turned.depth, np.rot90(sample.depth))
    # about the centre (31.5, 31.5): (x, y) -> (y, 63 - x)
    expected = np.stack([RECT[..., 1], 63 - RECT[..., 0]], axis=-1)
    np.testing.assert_allclose(turned.rectangles, expected, atol=1e-9)
    quarter_turn = [[0, 1, 0], [-1, 0, 63]]
    np.testing.assert_allclose(turned.negatives, transform_points(sample.negatives, quarter_turn), atol=1e-9)
    for (x, y), (u, v) in zip(RECT[0].astype(int), expected[0].round().astype(int)):
        np.testing.assert_array_equal(turned.rgb[v, u], sample.rgb[y, x])


def test_crop_is_a_pixel_exact_window_filled_outside():
    sample = make_sample()
    window = crop(sample, centre=(20.5, 30.5), size=16)  # top-left (13, 23)
    np.testing.assert_array_equal(window.rgb, sample.rgb[23:39, 13:29])
    np.testing.assert_allclose(window.rectangles, RECT - (13, 23))
    corner = crop(sample, centre=(0.5, 0.5), size=8)  # top-left (-3, -3)
    assert (corner.rgb[:3] == 0).all() and np.isnan(corner.depth[:, :3]).all()
    np.testing.assert_array_equal(corner.depth[4:, 4:], sample.depth[1:5, 1:5])


def test_zoom_magnifies_about_the_centre():
    sample = make_sample()
    zoomed = zoom(sample, 0.5)
    centre = np.array([31.5, 31.5])
    np.testing.assert_allclose(zoomed.rectangles, centre + (RECT - centre) * 2)
    np.testing.assert_array_equal(zoomed.depth[31:33, 31:33], sample.depth[31:33, 31:33])  # centre stays
    assert zoomed.rgb.shape == sample.rgb.shape


def test_augmented_pixels_follow_their_rectangle_corners():
    sample = make_sample(rectangles=np.array([[[20.0, 20.0], [44.0, 20.0], [44.0, 30.0], [20.0, 30.0]]]))
    depth = sample.depth.copy()
    depth[19:22, 43:46] = 7.0  # 3x3 marker around corner p1 = (44, 20)
    sample.depth = depth
    matrix = augment_matrix(np.array([33.0, 27.0]), 48, angle=0.7, factor=0.8)
    warped = affine_warp(sample, matrix, (48, 48))
    u, v = warped.rectangles[0, 1].round().astype(int)
    assert warped.depth[v, u] == 7.0


def test_random_augment_is_reproducible_and_in_range():
    sample = make_sample()
    a = random_augment(sample, np.random.default_rng(3), size=32)
    b = random_augment(sample, np.random.default_rng(3), size=32)
    c = random_augment(sample, np.random.default_rng(4), size=32)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.rectangles, b.rectangles)
    assert not np.array_equal(a.rectangles, c.rectangles)
    assert a.rgb.shape == (32, 32, 3) and a.depth.shape == (32, 32)
    for seed in range(20):
        out = random_augment(sample, np.random.default_rng(seed), size=32)
        scale = np.linalg.norm(out.rectangles[0, 1] - out.rectangles[0, 0]) / 30.0
        assert 1.0 <= scale <= 2.0 + 1e-9  # zoom factor in [0.5, 1]

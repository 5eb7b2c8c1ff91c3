"""VirtualCamera.render: the same camera gives its own depth back; a slanted camera's view of a
table and a box, re-rendered from straight above, shows the table at its depth, the box's top
nearest, and the box's shadow as unseen."""

import numpy as np
import pytest

from drake_manip import station
from drake_manip.camera import Intrinsics
from drake_manip.virtual_view import TOP_DOWN_HEIGHT, VirtualCamera

K = Intrinsics(320, 240, 300.0, 300.0, 159.5, 119.5).K
SHAPE = (240, 320)


def look_at(position, target, up) -> np.ndarray:
    return station.look_at(position, target, up).GetAsMatrix4()


def ray_cast(X_WC: np.ndarray, box_top: float | None) -> np.ndarray:
    """Depth image of the table z = 0 and, with `box_top`, a solid 10 cm square box of that height
    at the origin (ray-box slabs)."""
    v, u = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    rays_C = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(SHAPE)], axis=-1)
    rays_W, origin = rays_C @ X_WC[:3, :3].T, X_WC[:3, 3]  # rays_C has z = 1: t is the depth
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = -origin[2] / rays_W[..., 2]
        depth = np.where(t_table > 0, t_table, np.inf)
        if box_top is not None:
            lo, hi = np.array([-0.05, -0.05, 0.0]), np.array([0.05, 0.05, box_top])
            t1, t2 = (lo - origin) / rays_W, (hi - origin) / rays_W
            t_in, t_out = np.minimum(t1, t2).max(axis=-1), np.maximum(t1, t2).min(axis=-1)
            hit = (t_in <= t_out) & (t_in > 0)
            depth = np.where(hit, np.minimum(depth, t_in), depth)
    return depth.astype(np.float32)


TOP = look_at([0.0, 0.0, TOP_DOWN_HEIGHT], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
SLANTED = look_at([-0.6, -0.3, 0.7], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def test_the_same_camera_renders_its_own_depth_and_colour():
    depth = ray_cast(TOP, box_top=0.04)
    rgb = np.random.default_rng(0).integers(0, 256, (*SHAPE, 3), dtype=np.uint8)
    rgb_V, depth_V = VirtualCamera(K, TOP, SHAPE).render(rgb, depth, K, TOP)
    np.testing.assert_allclose(depth_V, depth, rtol=1e-5)
    np.testing.assert_array_equal(rgb_V, rgb)


def test_the_nearest_point_wins_a_pixel():
    # A virtual camera at the same spot with half the focal length: each of its pixels sees a 2×2
    # block of the real one's, at the same depths (the rays are the same).
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 0.9, SHAPE).astype(np.float32)
    rgb = rng.integers(0, 256, (*SHAPE, 3), dtype=np.uint8)
    K_half = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5).K  # real columns 2k, 2k+1 land on k -+ 0.25
    rgb_V, depth_V = VirtualCamera(K_half, TOP, (120, 160)).render(rgb, depth, K, TOP)
    blocks = depth.reshape(120, 2, 160, 2).transpose(0, 2, 1, 3).reshape(120, 160, 4)
    np.testing.assert_allclose(depth_V, blocks.min(axis=-1), rtol=1e-6)
    nearest = blocks.argmin(axis=-1)
    colours = rgb.reshape(120, 2, 160, 2, 3).transpose(0, 2, 1, 3, 4).reshape(120, 160, 4, 3)
    np.testing.assert_array_equal(rgb_V, np.take_along_axis(colours, nearest[..., None, None], axis=2)[:, :, 0])


def test_a_slanted_view_re_rendered_from_above():
    depth = ray_cast(SLANTED, box_top=0.04)
    rgb = np.zeros((*SHAPE, 3), dtype=np.uint8)
    rgb[np.isclose(depth, ray_cast(SLANTED, box_top=None))] = (90, 70, 50)  # table brown, box black
    camera = VirtualCamera(K, TOP, SHAPE, unseen_depth=TOP_DOWN_HEIGHT)
    rgb_V, depth_V = camera.render(rgb, depth, K, SLANTED)
    assert np.all(np.isfinite(depth_V))
    # The box's top, 4 cm up, is nearest at the image centre; the table far from the box is 0.75 m.
    centre = depth_V[115:125, 155:165]
    np.testing.assert_allclose(centre, TOP_DOWN_HEIGHT - 0.04, atol=1e-4)
    assert np.all(rgb_V[115:125, 155:165] == 0)
    far = depth_V[10:30, 10:30]
    np.testing.assert_allclose(far, TOP_DOWN_HEIGHT, atol=1e-4)
    assert np.all(rgb_V[10:30, 10:30] == (90, 70, 50))
    # Without unseen_depth, the table behind the box (from the slanted camera) is left unseen.
    _, depth_nan = VirtualCamera(K, TOP, SHAPE).render(rgb, depth, K, SLANTED)
    shadow = np.isnan(depth_nan)
    assert 50 < shadow.sum() < 0.2 * shadow.size
    np.testing.assert_allclose(depth_V[shadow], TOP_DOWN_HEIGHT)


def test_images_of_different_sizes_are_refused():
    with pytest.raises(ValueError, match="differ in size"):
        VirtualCamera(K, TOP, SHAPE).render(np.zeros((10, 10, 3), np.uint8), np.ones(SHAPE, np.float32), K, TOP)

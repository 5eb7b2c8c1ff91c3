"""Tests of drake_manip.calibration on synthetic points and images (no diagram needed)."""

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_manip.calibration import (
    Checkerboard,
    calibrate_camera,
    depth_scale,
    detect_corners,
    fit_pose,
    points_at,
    pose_error,
    refine_pnp,
)
from drake_manip.camera import project

K = np.array([[618.6, 0.0, 319.0], [0.0, 618.6, 239.0], [0.0, 0.0, 1.0]])
X_WC = RigidTransform(RollPitchYaw(np.pi + 0.03, -0.02, 1.6), [0.51, -0.01, 0.74])  # looking down


def _scene_points(rng, n=300):
    """World points in the camera's view, 0.3-0.5 m in front of it."""
    p_C = np.column_stack([rng.uniform(-0.12, 0.12, n), rng.uniform(-0.09, 0.09, n), rng.uniform(0.3, 0.5, n)])
    return X_WC.multiply(p_C.T).T, p_C


def test_fit_pose_recovers_pose_and_depth_scale_from_noisy_points():
    rng = np.random.default_rng(0)
    p_W, p_C = _scene_points(rng)
    q_C = p_C / 1.03 + rng.normal(scale=5e-4, size=p_C.shape)  # depth reads 3 % short, 0.5 mm noise
    X, s = fit_pose(p_W, q_C)
    translation, rotation = pose_error(X, X_WC)
    assert s == pytest.approx(1.03, abs=2e-3)
    assert translation < 1e-3 and np.degrees(rotation) < 0.05


def test_fit_pose_without_scale_is_exact_on_coplanar_points_and_never_a_mirror():
    p_B = Checkerboard().corners_B()  # one plane: the SVD alone could return a reflection
    X_WB = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.5, 0.0, 0.3])
    X, s = fit_pose(X_WB.multiply(p_B.T).T, p_B, scale=False)
    assert s == 1.0
    assert np.allclose(X.GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)
    assert np.linalg.det(X.rotation().matrix()) == pytest.approx(1.0)


def test_fit_pose_rejects_collinear_points_and_bad_shapes():
    line = np.outer(np.linspace(0, 1, 5), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="non-collinear"):
        fit_pose(line, line)
    with pytest.raises(ValueError, match="q_C must be an Nx3 array with N=5"):
        fit_pose(line, line[:4])


def test_refine_pnp_converges_from_a_rough_guess():
    rng = np.random.default_rng(1)
    p_W, p_C = _scene_points(rng)
    uv = project(p_C, K) + rng.normal(scale=0.1, size=(len(p_C), 2))
    guess = X_WC.multiply(RigidTransform(RollPitchYaw(0.03, -0.02, 0.02), [0.01, -0.01, 0.01]))
    X = refine_pnp(p_W, uv, K, guess)
    translation, rotation = pose_error(X, X_WC)
    assert translation < 2e-4 and np.degrees(rotation) < 0.01


def test_depth_scale_for_a_known_pose():
    rng = np.random.default_rng(2)
    p_W, p_C = _scene_points(rng)
    assert depth_scale(X_WC, p_W, p_C / 0.98) == pytest.approx(0.98)


def test_calibrate_camera_on_synthetic_views():
    """Board views with 0.1 px pixel noise and 1 mm depth noise: the result is the PnP pose."""
    rng = np.random.default_rng(3)
    board = Checkerboard()
    p_W = np.concatenate([
        RigidTransform(RollPitchYaw(*rng.uniform(-0.2, 0.2, 3)), [x, y, z]).multiply(board.corners_B().T).T
        for x in (0.46, 0.54) for y in (-0.06, 0.06) for z in (0.3, 0.4)])
    p_C = X_WC.inverse().multiply(p_W.T).T
    uv = project(p_C, K) + rng.normal(scale=0.1, size=(len(p_C), 2))
    fit = calibrate_camera(p_W, uv, p_C + rng.normal(scale=1e-3, size=p_C.shape), K)
    translation, rotation = pose_error(fit.X_WC, X_WC)
    assert translation < 5e-4 and np.degrees(rotation) < 0.02
    assert fit.depth_scale == pytest.approx(1.0, abs=1e-3)
    assert fit.rms_px == pytest.approx(0.1 * np.sqrt(2), rel=0.2)
    assert fit.rms_depth_m == pytest.approx(1e-3 * np.sqrt(3), rel=0.2)


def test_checkerboard_geometry_and_texture():
    board = Checkerboard(rows=6, cols=7, square=0.015, margin=1)
    corners = board.corners_B()
    assert corners.shape == (42, 3) and np.allclose(corners.mean(axis=0), 0)
    assert np.allclose(corners[1] - corners[0], [0.015, 0, 0]) and np.allclose(corners[7] - corners[0], [0, 0.015, 0])
    assert board.size == pytest.approx((0.15, 0.135))
    first_square = corners[[0, 1, 7, 8]].mean(axis=0)
    assert board.is_dark(*first_square[:2]) and not board.is_dark(*(first_square[:2] + [0.015, 0]))
    assert not board.is_dark(0.074, 0.066)  # margin
    texture = board.texture(px_per_square=10)
    assert texture.shape == (90, 100, 3)
    assert texture[5, 5, 0] == 255 and texture[15, 15, 0] == 0  # margin; square (a, b) = (0, 6), black
    with pytest.raises(ValueError, match="rows \\+ cols odd"):
        Checkerboard(rows=6, cols=6)


def _board_image(board: Checkerboard, X_CB: RigidTransform, px_per_square: int = 32) -> np.ndarray:
    """The board's texture seen by a camera K at X_CB, warped onto a gray background (RGB)."""
    texture = board.texture(px_per_square)
    ny, nx = texture.shape[:2]
    w, h = board.size
    # Texture pixel (column j, row i) -> board point (x_B, y_B) -> image: K [r1 r2 p] on the plane z_B = 0.
    A = np.array([[w / nx, 0.0, 0.5 * w / nx - w / 2], [0.0, -h / ny, h / 2 - 0.5 * h / ny], [0.0, 0.0, 1.0]])
    R = X_CB.rotation().matrix()
    H = K @ np.column_stack([R[:, 0], R[:, 1], X_CB.translation()]) @ A
    return cv2.warpPerspective(texture, H, (640, 480), flags=cv2.INTER_LINEAR, borderValue=(110, 100, 90))


@pytest.mark.parametrize("yaw_deg", [0, 90, 180, 270, 35])
def test_detect_corners_orders_corners_like_the_board_at_any_turn(yaw_deg):
    board = Checkerboard()
    X_CB = RigidTransform(RotationMatrix.MakeXRotation(np.pi + 0.15).multiply(
        RotationMatrix.MakeZRotation(np.radians(yaw_deg))), [0.02, -0.01, 0.42])  # face towards the camera
    uv = detect_corners(_board_image(board, X_CB), board)
    assert uv is not None
    expected = project(X_CB.multiply(board.corners_B().T).T, K)
    assert np.max(np.linalg.norm(uv - expected, axis=1)) < 0.5  # a wrong order is a square (~22 px) off


def test_detect_corners_without_a_board():
    assert detect_corners(np.full((480, 640, 3), 128, np.uint8), Checkerboard()) is None


def test_points_at_interpolates_a_tilted_plane():
    """Depth of the plane n·p_C = d; points at sub-pixel positions land on the plane on their rays."""
    n, d = np.array([0.2, -0.1, 1.0]), 0.45
    v, u = np.mgrid[:480, :640]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], axis=-1)
    depth = (d / (rays @ n)).astype(np.float32)
    depth[0, 0] = np.nan
    uv = np.array([[100.25, 200.75], [319.5, 239.5], [0.5, 0.5], [639.5, 10.0]])
    q_C = points_at(depth, uv, K)
    ray = np.column_stack([(uv[:2, 0] - K[0, 2]) / K[0, 0], (uv[:2, 1] - K[1, 2]) / K[1, 1], np.ones(2)])
    assert np.allclose(q_C[:2], ray * (d / (ray @ n))[:, None], atol=2e-6)
    assert np.all(np.isnan(q_C[2:]))  # next to a hole; off the last column

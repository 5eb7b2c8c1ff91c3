"""Tests of grasp types, rectangles, label maps, the rectangle metric and frame conversions."""

import numpy as np
import pytest

from drake_manip.grasp import (
    IOU_THRESHOLDS,
    GraspRectangle,
    ImageGrasp,
    RobotGrasp,
    angle_difference,
    image_to_robot,
    iou,
    label_maps,
    rectangle_metric,
    robot_to_image,
    wrap_angle,
)

K = np.array([[615.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])  # non-square pixels on purpose
K_SQUARE = np.array([[615.0, 0.0, 320.0], [0.0, 615.0, 240.0], [0.0, 0.0, 1.0]])


def look_at(p_WC, target_W) -> np.ndarray:
    """Pose X_WC of a Drake-style camera (+z forward, +y down) at p_WC looking at target_W."""
    z = np.asarray(target_W, float) - p_WC
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])  # image right; the world up projects to image up (-y)
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = p_WC
    return X


TILTED = look_at(np.array([0.9, -0.5, 0.8]), [0.45, 0.1, 0.0])
TOP_DOWN = np.array([[1.0, 0, 0, 0.0], [0, -1.0, 0, 0.0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]])


class RigidTransformLike:
    """Stands in for pydrake's RigidTransform (this module must not import Drake)."""

    def __init__(self, X):
        self._X = X

    def GetAsMatrix4(self):
        return self._X


# --- angles -------------------------------------------------------------------------------------


def test_angles_wrap_at_plus_minus_90_degrees():
    assert np.rad2deg(angle_difference(np.deg2rad(89), np.deg2rad(-89))) == pytest.approx(2.0)
    assert np.rad2deg(angle_difference(np.deg2rad(10), np.deg2rad(190))) == pytest.approx(0.0, abs=1e-9)
    assert np.rad2deg(angle_difference(0.0, np.deg2rad(90))) == pytest.approx(90.0)
    assert wrap_angle(np.pi / 2) == pytest.approx(-np.pi / 2)
    assert wrap_angle(np.deg2rad(100)) == pytest.approx(np.deg2rad(-80))


# --- rectangles ---------------------------------------------------------------------------------


@pytest.mark.parametrize("angle_deg", [-90, -60, 0, 30, 89.5])
def test_rectangle_from_grasp_round_trips_its_parameters(angle_deg):
    angle = np.deg2rad(angle_deg)
    rect = GraspRectangle.from_grasp((100.0, 80.0), angle, 60.0, 25.0)
    np.testing.assert_allclose(rect.center, [100.0, 80.0])
    assert angle_difference(rect.angle, angle) == pytest.approx(0.0, abs=1e-12)
    assert -np.pi / 2 <= rect.angle < np.pi / 2
    assert rect.width == pytest.approx(60.0)
    assert rect.length == pytest.approx(25.0)


def test_rectangle_angle_is_counter_clockwise_on_screen():
    # First edge pointing up-right on the screen (row decreases): +45°.
    rect = GraspRectangle(np.array([[0.0, 10.0], [10.0, 0.0], [15.0, 5.0], [5.0, 15.0]]))
    assert np.rad2deg(rect.angle) == pytest.approx(45.0)


def test_rectangle_rejects_bad_corners():
    with pytest.raises(ValueError, match=r"\(4, 2\)"):
        GraspRectangle(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        GraspRectangle(np.array([[0, 0], [1, 0], [1, np.nan], [0, 1]]))


def test_iou_identical_disjoint_and_half_shift():
    a = GraspRectangle.from_grasp((50.0, 50.0), 0.0, 40.0, 20.0)
    assert iou(a, a) == pytest.approx(1.0)
    assert iou(a, GraspRectangle.from_grasp((150.0, 50.0), 0.0, 40.0, 20.0)) == 0.0
    # Shifted by half the width: overlap 20×20 = 400, union 2·800 − 400 = 1200.
    shifted = GraspRectangle.from_grasp((70.0, 50.0), 0.0, 40.0, 20.0)
    assert iou(a, shifted) == pytest.approx(1 / 3)
    assert iou(shifted, a) == pytest.approx(1 / 3)


def test_iou_of_rotated_square_is_the_octagon_and_ignores_winding():
    s = 30.0
    square = GraspRectangle.from_grasp((0.0, 0.0), 0.0, s, s)
    rotated = GraspRectangle.from_grasp((0.0, 0.0), np.pi / 4, s, s)
    octagon = 2 * s**2 * (np.sqrt(2) - 1)
    expected = octagon / (2 * s**2 - octagon)
    assert iou(square, rotated) == pytest.approx(expected)
    reversed_corners = GraspRectangle(rotated.corners[::-1])
    assert iou(square, reversed_corners) == pytest.approx(expected)


def test_rectangle_metric_needs_both_angle_and_iou():
    truth = GraspRectangle.from_grasp((50.0, 50.0), np.deg2rad(-89), 40.0, 20.0)
    same_across_wrap = GraspRectangle.from_grasp((50.0, 50.0), np.deg2rad(89), 40.0, 20.0)
    assert rectangle_metric(same_across_wrap, [truth])
    off_angle = GraspRectangle.from_grasp((50.0, 50.0), np.deg2rad(-89 + 31), 40.0, 20.0)
    assert not rectangle_metric(off_angle, [truth])
    disjoint = GraspRectangle.from_grasp((80.0, 50.0), np.deg2rad(-89), 40.0, 20.0)
    assert not rectangle_metric(disjoint, [truth])
    assert rectangle_metric(disjoint, [truth, GraspRectangle.from_grasp((82.0, 51.0), np.deg2rad(80), 40.0, 20.0)])
    assert not rectangle_metric(same_across_wrap, [])


def test_rectangle_metric_iou_thresholds_are_strict():
    a = GraspRectangle.from_grasp((50.0, 50.0), 0.0, 40.0, 20.0)
    shifted = GraspRectangle.from_grasp((70.0, 50.0), 0.0, 40.0, 20.0)  # IoU = 1/3
    assert IOU_THRESHOLDS == (0.25, 0.30, 0.35, 0.40)
    results = [rectangle_metric(shifted, [a], iou_threshold=t) for t in IOU_THRESHOLDS]
    assert results == [True, True, False, False]


# --- label maps ---------------------------------------------------------------------------------


def test_label_maps_fill_exactly_the_middle_third():
    # Axis along the columns, spanning x in [29.5, 89.5]: the middle third is x in [49.5, 69.5]
    # (columns 50..69); the jaw spans y in [29.5, 50.5] (rows 30..50).
    rect = GraspRectangle.from_grasp((59.5, 40.0), 0.0, 60.0, 21.0)
    q, angle, width = label_maps([rect], (100, 120))
    assert q.dtype == angle.dtype == width.dtype == np.float32
    rows, cols = np.nonzero(q)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (30, 50, 50, 69)
    assert q.sum() == 21 * 20
    np.testing.assert_allclose(width[q == 1], 60.0 / 150.0)
    assert np.all(width[q == 0] == 0) and np.all(angle == 0)


def test_label_maps_vertical_axis_angle_and_width_clip():
    rect = GraspRectangle.from_grasp((40.0, 59.5), np.pi / 2, 300.0, 11.0)  # axis along the rows
    q, angle, width = label_maps([rect], (120, 80), width_scale=150.0)
    rows, cols = np.nonzero(q)
    assert (rows.min(), rows.max()) == (10, 109)  # middle third of y in [-90.5, 209.5]
    assert (cols.min(), cols.max()) == (35, 45)
    np.testing.assert_allclose(angle[q == 1], rect.angle)
    np.testing.assert_allclose(width[q == 1], 1.0)  # 300 px opening clipped to width_scale


def test_label_maps_rotated_rectangle_area():
    rect = GraspRectangle.from_grasp((64.0, 64.0), np.deg2rad(30), 90.0, 24.0)
    q, angle, _ = label_maps([rect], (128, 128))
    assert q.sum() == pytest.approx(30.0 * 24.0, rel=0.08)
    np.testing.assert_allclose(angle[q == 1], np.deg2rad(30), rtol=1e-6)


def test_label_maps_where_grasps_cross_the_narrowest_opening_wins_in_any_order():
    # Two grasps on one 40 x 80 px box top: across the short side (opening 50 px, axis along the
    # columns) and across the long side (opening 90 px, axis along the rows); their middle thirds overlap.
    short = GraspRectangle.from_grasp((64.0, 64.0), 0.0, 50.0, 20.0)
    long = GraspRectangle.from_grasp((64.0, 64.0), np.pi / 2, 90.0, 20.0)
    for order in ([short, long], [long, short]):
        q, angle, width = label_maps(order, (128, 128))
        np.testing.assert_allclose(angle[64, 64], 0.0, atol=1e-9)
        assert width[64, 64] == pytest.approx(50.0 / 150.0)
        assert np.any(angle_difference(angle[q == 1], np.pi / 2) < 1e-6)  # the long-side grasp keeps its own pixels


# --- frame conversions --------------------------------------------------------------------------


def test_top_down_camera_maps_pixels_and_widths_analytically():
    g = ImageGrasp(u=320.0 + 123.0, v=240.0, depth=1.0, angle=np.deg2rad(30), width=61.5, quality=0.7)
    r = image_to_robot(g, K_SQUARE, TOP_DOWN)
    np.testing.assert_allclose(r.p_RG, [123.0 / 615.0, 0.0, 0.0], atol=1e-12)
    # This camera's image x is world +x and image up (-v) is world +y, so yaw equals the image angle.
    assert angle_difference(r.yaw, np.deg2rad(30)) == pytest.approx(0.0, abs=1e-9)
    along_x = image_to_robot(ImageGrasp(u=320.0, v=240.0, depth=1.0, angle=0.0, width=61.5), K_SQUARE, TOP_DOWN)
    assert along_x.width == pytest.approx(61.5 * 1.0 / 615.0)
    assert r.quality == 0.7
    # Non-square pixels (fx != fy) do turn directions: the yaw is computed, not copied.
    assert angle_difference(image_to_robot(g, K, TOP_DOWN).yaw, np.deg2rad(30)) > 1e-3


@pytest.mark.parametrize("pose", [TILTED, RigidTransformLike(TILTED)], ids=["matrix", "GetAsMatrix4"])
def test_image_robot_image_round_trip_with_tilted_camera(pose):
    rng = np.random.default_rng(0)
    for _ in range(20):
        g = ImageGrasp(
            u=rng.uniform(50, 590),
            v=rng.uniform(50, 430),
            depth=rng.uniform(0.6, 1.2),
            angle=rng.uniform(-np.pi / 2, np.pi / 2),
            width=rng.uniform(10, 120),
            quality=0.5,
        )
        back = robot_to_image(image_to_robot(g, K, pose), K, pose)
        np.testing.assert_allclose([back.u, back.v, back.depth, back.width], [g.u, g.v, g.depth, g.width], rtol=1e-9)
        assert angle_difference(back.angle, g.angle) == pytest.approx(0.0, abs=1e-9)


def test_robot_grasp_projects_along_its_yaw_with_tilted_camera():
    # Independent check of the yaw: two points 2 mm apart along the world grasp axis project onto
    # the image grasp axis, and their pixel distance matches the pixel width per metre.
    r = RobotGrasp(p_RG=np.array([0.4, 0.05, 0.02]), yaw=np.deg2rad(25), width=0.08)
    g = robot_to_image(r, K, TILTED)
    axis = np.array([np.cos(r.yaw), np.sin(r.yaw), 0.0]) * 0.001
    ends = [robot_to_image(RobotGrasp(p_RG=r.p_RG + s * axis, yaw=0.0, width=0.0), K, TILTED) for s in (-1, 1)]
    du, dv = ends[1].u - ends[0].u, ends[1].v - ends[0].v
    assert angle_difference(np.arctan2(-dv, du), g.angle) < np.deg2rad(0.05)
    assert np.hypot(du, dv) / 0.002 == pytest.approx(g.width / r.width, rel=1e-3)
    # And the tilted camera really does distort: the image angle is not the yaw.
    assert angle_difference(g.angle, r.yaw) > np.deg2rad(5)


def test_conversion_errors():
    g = ImageGrasp(u=320.0, v=240.0, angle=0.0, width=30.0)
    with pytest.raises(ValueError, match="depth"):
        image_to_robot(g, K, TILTED)
    with pytest.raises(ValueError, match="3x3"):
        image_to_robot(ImageGrasp(u=1.0, v=1.0, depth=1.0, angle=0.0, width=1.0), K[:2], TILTED)
    with pytest.raises(ValueError, match="4x4"):
        image_to_robot(ImageGrasp(u=1.0, v=1.0, depth=1.0, angle=0.0, width=1.0), K, TILTED[:3])
    behind = RobotGrasp(p_RG=np.array([0.0, 0.0, 2.0]), yaw=0.0, width=0.05)
    with pytest.raises(ValueError, match="behind the camera"):
        robot_to_image(behind, K, TOP_DOWN)


def test_grasp_dataclasses_validate():
    with pytest.raises(ValueError, match="angle"):
        ImageGrasp(u=0.0, v=0.0, angle=2.0, width=1.0)
    with pytest.raises(ValueError, match="width"):
        ImageGrasp(u=0.0, v=0.0, angle=0.0, width=-1.0)
    with pytest.raises(ValueError, match="p_RG"):
        RobotGrasp(p_RG=np.zeros(2), yaw=0.0, width=0.1)
    rect = ImageGrasp(u=10.0, v=20.0, angle=0.3, width=40.0).rectangle()
    assert rect.length == pytest.approx(20.0) and rect.width == pytest.approx(40.0)

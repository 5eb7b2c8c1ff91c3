"""System tests of the hand-eye calibration scenario: a real diagram with the board on the tool,
VTK rendering, IK-placed arm (no dynamics)."""

import json

import numpy as np
import pytest

from drake_manip.calibration import detect_corners, pose_error
from drake_manip.camera import project
from drake_manip.planning import MotionPlanner
from drake_manip.scenario import load_scenario
from drake_manip.scenarios.calibration import (
    TARGET_ROTATION_DEG,
    TARGET_TRANSLATION_MM,
    CalibrationFileError,
    board_targets,
    build_calibration_cell,
    calibrate,
    load_calibrated_pose,
    main,
    perturb_camera,
    reach_board,
    tool_up_seed,
)
from drake_manip.station import look_at


@pytest.fixture(scope="module")
def perturbed_cell():
    """The grasping cell with its camera 20 mm and 2 deg off the scenario's pose."""
    scenario = load_scenario("grasping_cell")
    nominal = look_at(scenario.camera.position, scenario.camera.target, scenario.camera.up)
    scenario.camera = perturb_camera(scenario.camera, 0.020, np.deg2rad(2.0), np.random.default_rng(7))
    return build_calibration_cell(scenario), nominal


def test_calibration_recovers_a_perturbed_camera_pose(perturbed_cell):
    cell, nominal = perturbed_cell
    X_WC_true = cell.X_WC
    moved, turned = pose_error(X_WC_true, nominal)
    assert moved == pytest.approx(0.020) and np.degrees(turned) == pytest.approx(2.0)
    cell.X_WC = nominal  # the fit must not read the true pose; leave it the wrong one
    try:
        result = calibrate(cell, board_targets(cell.scenario, (2, 2, 2), np.random.default_rng(0)))
    finally:
        cell.X_WC = X_WC_true
    translation, rotation = pose_error(result.fit.X_WC, X_WC_true)
    assert result.views == result.poses == 8 and result.corners == 8 * 42
    assert 1e3 * translation <= TARGET_TRANSLATION_MM and np.degrees(rotation) <= TARGET_ROTATION_DEG
    assert result.fit.depth_scale == pytest.approx(1.0, abs=1e-3)
    assert result.fit.rms_px < 0.3


def test_rendered_corners_follow_the_documented_pixel_convention(perturbed_cell):
    """Detected corners match the true projection with the cell's K (principal point shifted by
    RENDER_PIXEL_SHIFT): this fails if Drake changes where RenderEngineVtk puts pixel centres."""
    cell, _ = perturbed_cell
    (X_WB,) = board_targets(cell.scenario, (1, 1, 1), np.random.default_rng(0))
    assert reach_board(cell, MotionPlanner(cell.scenario), X_WB, tool_up_seed(cell.arm)) is not None
    uv = detect_corners(cell.images()[0], cell.board)
    p_C = cell.X_WC.inverse().multiply(cell.X_WB().multiply(cell.board.corners_B().T)).T
    offset = uv - project(p_C, cell.K)
    assert np.all(np.abs(offset.mean(axis=0)) < 0.05) and np.max(np.abs(offset)) < 0.3


def test_cli_writes_a_calibration_the_protocols_can_load(tmp_path, capsys):
    summary = main(["--out", str(tmp_path), "--grid", "2", "1", "2", "--perturb-mm", "10", "--perturb-deg", "1"])
    assert "targets <= 2.0 mm, <= 0.2 deg: met" in capsys.readouterr().out
    data = json.loads((tmp_path / "calibration.json").read_text())
    assert data["views"] == 4 and data["corners"] == 4 * 42 and data["depth_scale"] == pytest.approx(1.0, abs=1e-3)
    X_WC = load_calibrated_pose(tmp_path / "calibration.json")
    assert np.allclose(X_WC.GetAsMatrix4(), summary["X_WC"])
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0


@pytest.mark.parametrize("text, message", [
    (None, "calibration file not found"),
    ("{not json", "not valid JSON"),
    ('{"depth_scale": 1.0}', "field 'X_WC' is missing"),
    ('{"X_WC": [[1, 0, 0], [0, 1, 0]]}', "field 'X_WC': expected a 4x4 matrix"),
    ('{"X_WC": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, "x"]]}', "field 'X_WC': expected a 4x4 matrix"),
    ('{"X_WC": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}', "field 'X_WC': not a rigid transform"),
])
def test_load_calibrated_pose_names_the_file_and_field(tmp_path, text, message):
    path = tmp_path / "calibration.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(CalibrationFileError, match=message) as error:
        load_calibrated_pose(path)
    assert str(path) in str(error.value)

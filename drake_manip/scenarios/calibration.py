"""Hand-eye calibration of the cell's camera with a checkerboard on the tool (dissertation, section 5.6.3).

`python -m drake_manip.scenarios.calibration` welds a checkerboard plate onto the end effector,
just beyond the fingertips and facing along the approach axis z_T, and turns the tool to point up
so that the board faces the overhead camera (at the grid's heights the rest of the arm stays out
of the line of sight; lower down, the elbow hides part of the board). The arm visits a grid of board poses in view (3 × 3 × 2 by default, small random tilts);
at each the camera's color image gives the corners' pixels and its depth image their camera-frame
points, while forward kinematics gives their world positions. `drake_manip.calibration` fits X_WC
and a depth scale; the script reports the error against the true camera pose and writes
`calibration.json`, which the protocol scripts read with `--calibration` (`load_calibrated_pose`).

With `--perturb-mm/--perturb-deg` the cell is built with its camera moved off the scenario's pose
by a random offset: the fit sees the camera only through its images, so it must find that pose.
The calibration needs no dynamics: each pose is an IK solution written into the plant's context,
and the images are evaluated in that one context (no Simulator).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import hashlib
import json
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import Box, GeometryInstance, IllustrationProperties, Mesh, PerceptionProperties, Rgba
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from drake_manip.calibration import CameraFit, Checkerboard, calibrate_camera, detect_corners, points_at, pose_error
from drake_manip.cache import cache_dir
from drake_manip.cell import add_cell_models, plant_config
from drake_manip.planning import MotionPlanner
from drake_manip.robots import ArmModel
from drake_manip.scenario import CameraConfig, Scenario, load_scenario, preset_names
from drake_manip.station import add_camera, camera_info, look_at

PLATE_THICKNESS = 0.003
BOARD_OFFSET = 0.015  # face along z_T from the tool frame: the plate's back clears the fingertips by 2 mm
GRID_HALF_SPAN = (0.05, 0.08)  # board positions: workspace centre ± these in x and y (m) ...
GRID_HEIGHTS = (0.30, 0.40)  # ... at these heights above the table and between: lower, the elbow hides the board
# Drake 1.51's RenderEngineVtk draws pixel (u, v) centred at (u + 0.5, v + 0.5) in CameraInfo's image
# coordinates (measured: corners land half a pixel up-left of K·p_C), while OpenCV and
# camera.back_project put pixel centres at whole coordinates: the fit uses cx, cy less this.
RENDER_PIXEL_SHIFT = 0.5
MAX_TILT = np.deg2rad(10.0)  # random board tilt (roll and pitch) and yaw at each pose
TARGET_TRANSLATION_MM = 2.0
TARGET_ROTATION_DEG = 0.2


class CalibrationFileError(ValueError):
    """A calibration file that is missing or does not hold a valid camera pose."""


@dc.dataclass
class CalibrationCell:
    """The calibration diagram: the scenario's fixtures, arm and end effector with the board on
    the tool, and its camera (no objects). `X_WC` is the camera's true pose, for scoring only."""

    scenario: Scenario
    diagram: object
    context: object
    plant: object
    arm: ArmModel
    board: Checkerboard
    board_frame: object
    X_TB: RigidTransform  # board on the tool frame T
    X_WC: RigidTransform
    K: np.ndarray  # intrinsics in the pixel-centre convention of OpenCV (see RENDER_PIXEL_SHIFT)

    def set_arm(self, q: np.ndarray) -> None:
        """Put the arm's controlled joints at q (ordered like `arm.joint_names`) in the context."""
        plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        for name, angle in zip(self.arm.joint_names, q):
            self.plant.GetJointByName(name, self.arm.model_instance).set_angle(plant_context, angle)

    def X_WB(self) -> RigidTransform:
        """The board's pose in the world at the context's configuration (forward kinematics)."""
        return self.board_frame.CalcPoseInWorld(self.plant.GetMyContextFromRoot(self.context))

    def images(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's RGB(A) and depth images at the context's configuration."""
        color = self.diagram.GetOutputPort("color_image").Eval(self.context).data
        depth = self.diagram.GetOutputPort("depth_image").Eval(self.context).data[:, :, 0]
        return color, depth


def _write_atomic(path: Path, data: bytes) -> None:
    """Write via a temporary file renamed into place, so a concurrent reader never sees half."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("wb", dir=path.parent, suffix=".tmp", delete=False) as file:
        file.write(data)
    os.replace(file.name, path)


def board_files(board: Checkerboard) -> tuple[Path, Path]:
    """The board face as an OBJ quad (texture coordinates over the face, see Checkerboard.texture)
    and its PNG texture, written on first use to `$DRAKE_MANIP_CACHE/textures`."""
    w, h = board.size
    obj = (f"v {-w / 2:.9g} {-h / 2:.9g} 0\nv {w / 2:.9g} {-h / 2:.9g} 0\n"
           f"v {w / 2:.9g} {h / 2:.9g} 0\nv {-w / 2:.9g} {h / 2:.9g} 0\n"
           "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    key = hashlib.sha256(f"{dc.astuple(board)}|{obj}".encode()).hexdigest()[:16]
    folder = cache_dir("textures")
    obj_path, png_path = folder / f"checkerboard-{key}.obj", folder / f"checkerboard-{key}.png"
    if not png_path.exists():
        _write_atomic(png_path, cv2.imencode(".png", board.texture())[1].tobytes())
    if not obj_path.exists():
        _write_atomic(obj_path, obj.encode())
    return obj_path, png_path


def add_checkerboard(plant, frame, X_FB: RigidTransform, board: Checkerboard):
    """Weld a thin board plate (visual only) to `frame` at X_FB; returns the board frame B.

    The face has its texture in its perception properties only (Drake uses diffuse maps for
    cameras alone and warns about them elsewhere), so Meshcat shows it plain white; a dark plate
    backs it.
    """
    obj, png = board_files(board)
    w, h = board.size
    instance = plant.AddModelInstance("checkerboard")
    body = plant.AddRigidBody("checkerboard", instance,
                              SpatialInertia.SolidBoxWithMass(0.05, w, h, PLATE_THICKNESS))
    plant.WeldFrames(frame, body.body_frame(), X_FB)
    plant.RegisterVisualGeometry(body, RigidTransform([0, 0, -PLATE_THICKNESS / 2 - 5e-4]),
                                 Box(w, h, PLATE_THICKNESS), "plate", [0.3, 0.3, 0.3, 1.0])
    face = GeometryInstance(RigidTransform(), Mesh(str(obj)), "face")
    perception = PerceptionProperties()
    perception.AddProperty("phong", "diffuse", Rgba(1, 1, 1, 1))
    perception.AddProperty("phong", "diffuse_map", str(png))
    face.set_perception_properties(perception)
    illustration = IllustrationProperties()
    illustration.AddProperty("phong", "diffuse", Rgba(1, 1, 1, 1))
    face.set_illustration_properties(illustration)
    plant.RegisterVisualGeometry(body, face)
    return body.body_frame()


def build_calibration_cell(scenario: Scenario, board: Checkerboard | None = None) -> CalibrationCell:
    """The calibration diagram for `scenario`, built from the station's pieces (no objects)."""
    board = board or Checkerboard()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(scenario.plant), builder)
    arm, _, tool_frame, _ = add_cell_models(plant, scenario)
    X_TB = RigidTransform([0.0, 0.0, BOARD_OFFSET])
    board_frame = add_checkerboard(plant, tool_frame, X_TB, board)
    plant.Finalize()
    info = camera_info(scenario)
    X_WC = look_at(scenario.camera.position, scenario.camera.target, scenario.camera.up)
    add_camera(builder, scene_graph, scenario, info, X_WC)
    diagram = builder.Build()
    K = np.array([[info.focal_x(), 0, info.center_x() - RENDER_PIXEL_SHIFT],
                  [0, info.focal_y(), info.center_y() - RENDER_PIXEL_SHIFT], [0, 0, 1]])
    return CalibrationCell(scenario, diagram, diagram.CreateDefaultContext(), plant, arm, board,
                           board_frame, X_TB, X_WC, K)


def perturb_camera(camera: CameraConfig, translation: float, angle: float,
                   rng: np.random.Generator) -> CameraConfig:
    """A copy of `camera` moved `translation` m in a random direction and turned `angle` rad about
    a random axis (view direction and up turn together, so X_WC turns by exactly `angle`)."""
    direction, axis = rng.normal(size=3), rng.normal(size=3)
    R = AngleAxis(angle, axis / np.linalg.norm(axis)).rotation()
    position = np.asarray(camera.position, float)
    moved = position + translation * direction / np.linalg.norm(direction)
    target = moved + R @ (np.asarray(camera.target, float) - position)
    return dc.replace(camera, position=moved.tolist(), target=target.tolist(),
                      up=(R @ np.asarray(camera.up, float)).tolist())


def board_targets(scenario: Scenario, grid: tuple[int, int, int], rng: np.random.Generator) -> list[RigidTransform]:
    """Board poses X_WB to visit, from the workspace alone (no camera pose): a grid of
    `grid` = (nx, ny, nz) positions over the workspace centre (one count of 1 puts that axis at the
    middle), in serpentine order so that each IK starts near the last, the board facing up with a
    random roll, pitch and yaw of up to MAX_TILT."""
    ws = scenario.workspace
    center = ws.center_xy()
    steps = [np.linspace(-1, 1, n) if n > 1 else np.zeros(1) for n in grid]
    xs = center[0] + GRID_HALF_SPAN[0] * steps[0]
    ys = center[1] + GRID_HALF_SPAN[1] * steps[1]
    zs = ws.table_height + np.mean(GRID_HEIGHTS) + np.ptp(GRID_HEIGHTS) / 2 * steps[2]
    targets = []
    for k, z in enumerate(zs):
        for j, y in enumerate(ys if k % 2 == 0 else ys[::-1]):
            for x in xs if (j + k) % 2 == 0 else xs[::-1]:
                rpy = RollPitchYaw(rng.uniform(-MAX_TILT, MAX_TILT, size=3))
                targets.append(RigidTransform(rpy, [x, y, z]))
    return targets


def tool_up_seed(arm: ArmModel) -> np.ndarray:
    """IK seed with the tool pointing up: a UR arm's home (flange down) with wrist 1 turned by π."""
    if "wrist_1_joint" not in arm.joint_names:
        raise ValueError(f"calibration poses are seeded for UR arms only, got {arm.name!r}")
    q = np.array(arm.home_q)
    q[arm.joint_names.index("wrist_1_joint")] += np.pi
    return q


def reach_board(cell: CalibrationCell, planner: MotionPlanner, X_WB: RigidTransform,
                q_seed: np.ndarray) -> np.ndarray | None:
    """Put the arm where the board is at X_WB (IK from q_seed, to 0.5 mm and 0.5 deg); returns
    its q, or None (arm unmoved) when IK finds none. The board's actual pose is `cell.X_WB()`."""
    X_WT = X_WB.multiply(cell.X_TB.inverse())
    q = planner.solve_tool_pose(X_WT.translation(), X_WT.rotation(), q_seed)
    if q is not None:
        cell.set_arm(q)
    return q


@dc.dataclass
class Calibration:
    """What a calibration run saw and fitted."""

    fit: CameraFit
    poses: int  # board poses asked for
    reached: int  # poses IK reached
    views: int  # views in which the board was detected
    corners: int  # corners with valid depth, over all views


def calibrate(cell: CalibrationCell, targets: list[RigidTransform]) -> Calibration:
    """Visit the board poses, detect the board in each view and fit the camera pose."""
    planner = MotionPlanner(cell.scenario)
    q, reached, views = tool_up_seed(cell.arm), 0, 0
    p_W, uv, q_C = [], [], []
    for X_WB in targets:
        q_new = reach_board(cell, planner, X_WB, q)
        if q_new is None:
            continue
        q, reached = q_new, reached + 1
        color, depth = cell.images()
        uv_view = detect_corners(color, cell.board)
        if uv_view is None:
            continue
        q_view = points_at(depth, uv_view, cell.K)
        valid = np.all(np.isfinite(q_view), axis=1)
        views += 1
        p_W.append(cell.X_WB().multiply(cell.board.corners_B().T).T[valid])
        uv.append(uv_view[valid])
        q_C.append(q_view[valid])
    if views < 2:
        raise RuntimeError(f"the board was detected in {views} of {len(targets)} poses ({reached} "
                           "reachable); calibration needs at least 2 views")
    p_W, uv, q_C = np.concatenate(p_W), np.concatenate(uv), np.concatenate(q_C)
    return Calibration(calibrate_camera(p_W, uv, q_C, cell.K), len(targets), reached, views, len(p_W))


def _matrix(X: RigidTransform) -> list[list[float]]:
    return X.GetAsMatrix4().tolist()


def _errors(X_est: RigidTransform, X_true: RigidTransform) -> dict[str, float]:
    translation, rotation = pose_error(X_est, X_true)
    return {"translation_mm": 1e3 * translation, "rotation_deg": float(np.degrees(rotation))}


def load_calibrated_pose(path: str | Path) -> RigidTransform:
    """The camera pose X_WC from a `calibration.json`; CalibrationFileError naming the file and
    the field when it is missing or malformed."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CalibrationFileError(f"{path}: calibration file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CalibrationFileError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(data, dict) or "X_WC" not in data:
        raise CalibrationFileError(f"{path}: field 'X_WC' is missing; expected the 4x4 camera pose "
                                   "written by drake_manip.scenarios.calibration")
    try:
        X = np.array(data["X_WC"], dtype=float)
    except (TypeError, ValueError):
        X = None
    if X is None or X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise CalibrationFileError(f"{path}: field 'X_WC': expected a 4x4 matrix of finite numbers, "
                                   f"got {data['X_WC']!r}")
    R = X[:3, :3]
    if (not np.allclose(X[3], [0, 0, 0, 1]) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6)
            or np.linalg.det(R) <= 0):
        raise CalibrationFileError(f"{path}: field 'X_WC': not a rigid transform (expected an "
                                   "orthonormal rotation block with det +1 and last row [0, 0, 0, 1])")
    return RigidTransform(RotationMatrix.ProjectToRotationMatrix(R), X[:3, 3])


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="grasping_cell",
                        help=f"a scenario YAML file or a preset with a UR arm: {', '.join(preset_names())}")
    parser.add_argument("--out", type=Path, default=Path("out/calibration"), help="output folder")
    parser.add_argument("--perturb-mm", type=float, default=0.0,
                        help="move the camera this far off the scenario's pose, in a random direction")
    parser.add_argument("--perturb-deg", type=float, default=0.0,
                        help="turn the camera by this angle about a random axis")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbation and the board tilts")
    parser.add_argument("--grid", type=int, nargs=3, default=(3, 3, 2), metavar=("NX", "NY", "NZ"),
                        help="board positions in x, y and height (default 3 3 2)")
    args = parser.parse_args(argv)

    scenario = load_scenario(args.scenario)
    rng = np.random.default_rng(args.seed)
    scenario.camera = perturb_camera(scenario.camera, args.perturb_mm / 1e3, np.deg2rad(args.perturb_deg), rng)
    cell = build_calibration_cell(scenario)
    result = calibrate(cell, board_targets(scenario, tuple(args.grid), rng))
    fit = result.fit
    errors, kabsch_errors = _errors(fit.X_WC, cell.X_WC), _errors(fit.X_WC_kabsch, cell.X_WC)
    summary = {
        "scenario": scenario.name,
        "X_WC": _matrix(fit.X_WC),
        "depth_scale": fit.depth_scale,
        "method": "Kabsch + depth scale on depth points, refined by PnP on the pixels",
        "poses": result.poses, "reached": result.reached, "views": result.views, "corners": result.corners,
        "rms_reprojection_px": fit.rms_px,
        "rms_depth_residual_mm": 1e3 * fit.rms_depth_m,
        "error": errors,
        "kabsch": {"X_WC": _matrix(fit.X_WC_kabsch), "depth_scale": fit.depth_scale_kabsch, "error": kabsch_errors},
        "true_X_WC": _matrix(cell.X_WC),
        "perturbation": {"mm": args.perturb_mm, "deg": args.perturb_deg, "seed": args.seed},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "calibration.json").write_text(json.dumps(summary, indent=2))
    print(f"views {result.views}/{result.poses} ({result.reached} reached), corners {result.corners}, "
          f"rms reprojection {fit.rms_px:.3f} px")
    print(f"{'fit':<16}{'error mm':>10}{'error deg':>11}{'depth scale':>13}")
    for name, e, s in (("kabsch + scale", kabsch_errors, fit.depth_scale_kabsch), ("pnp (result)", errors, fit.depth_scale)):
        print(f"{name:<16}{e['translation_mm']:>10.3f}{e['rotation_deg']:>11.4f}{s:>13.5f}")
    met = errors["translation_mm"] <= TARGET_TRANSLATION_MM and errors["rotation_deg"] <= TARGET_ROTATION_DEG
    print(f"targets <= {TARGET_TRANSLATION_MM} mm, <= {TARGET_ROTATION_DEG} deg: {'met' if met else 'MISSED'}")
    print(f"calibration written to {args.out / 'calibration.json'}")
    return summary



def cli() -> None:
    """Console entry point (pyproject.toml): `main` for its effect, since sys.exit would print
    the results it returns."""
    main()


if __name__ == "__main__":
    main()

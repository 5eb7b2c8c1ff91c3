"""GraspDetectorSystem with the shipped GR-ConvNet weights on a rendered grasping cell with one box,
and on the Baxter bench, whose slanted camera the detector sees through a top-down virtual one."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.grasp import angle_difference
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station

# Household object seed 214 draws one box of 13.1 x 4.8 x 4.5 cm (B's x axis along its length):
# long enough that only a grasp across its short side fits the 140 mm stroke.
BOX_SEED = 214
BOX_SIZE = np.array([0.1310, 0.0480, 0.0450])


def box_station(preset: str):
    """The preset's station with the one household box of BOX_SEED and the shipped GR-ConvNet."""
    from drake_manip.models.inference import GraspDetector
    from drake_manip.models.weights import load_grconvnet
    from drake_manip.protocols.settings import DEFAULT_AVERAGE_HALF_TURN, DEFAULT_WEIGHTS

    scenario = load_scenario(preset)
    scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, BOX_SEED
    scenario.objects.drop_box = False
    station = build_station(scenario, with_planner=True,
                            grasp_detector=GraspDetector(load_grconvnet(DEFAULT_WEIGHTS), device="cpu",
                                                         average_half_turn=DEFAULT_AVERAGE_HALF_TURN))
    (spec,) = station.objects
    assert spec.kind == "box" and spec.half_height == pytest.approx(BOX_SIZE[2] / 2 + 0.001, abs=2e-4), (
        "objects.make_objects no longer draws the box this test expects from seed 214")
    return station


@pytest.fixture(scope="module")
def station():
    return box_station("grasping_cell")


POSES = [((0.52, -0.03), 30.0), ((0.46, 0.05), -75.0)]


def best_grasp(station, p_WB_xy, yaw_deg):
    """The detector's best grasp with the box at p_WB_xy, turned yaw_deg, and the box pose."""
    context = station.diagram.CreateDefaultContext()
    station.set_default_commands(context)  # the arm at home, out of the camera's view
    p_WB = np.array([*p_WB_xy, station.scenario.workspace.table_height + BOX_SIZE[2] / 2])
    yaw = math.radians(yaw_deg)
    station.plant.SetFreeBodyPose(station.plant.GetMyMutableContextFromRoot(context), station.object_body(0),
                                  RigidTransform(RotationMatrix.MakeZRotation(yaw), p_WB))
    return station.diagram.GetOutputPort("grasp").Eval(context), p_WB, yaw


@pytest.mark.parametrize("p_WB_xy, yaw_deg", POSES)
def test_the_best_grasp_closes_across_the_short_side_on_the_top_face(station, p_WB_xy, yaw_deg):
    grasp, p_WB, yaw = best_grasp(station, p_WB_xy, yaw_deg)
    assert angle_difference(grasp.yaw, yaw + math.pi / 2) < math.radians(20)  # fingers close across the 4.8 cm
    assert grasp.p_RG[2] == pytest.approx(BOX_SIZE[2], abs=0.005)  # on the top face seen in the depth image
    assert np.linalg.norm(grasp.p_RG[:2] - p_WB[:2]) < BOX_SIZE[0] / 2  # somewhere on the box


@pytest.mark.parametrize("p_WB_xy, yaw_deg", POSES)
def test_the_best_grasp_is_within_1_cm_of_the_box_centre(station, p_WB_xy, yaw_deg):
    grasp, p_WB, _ = best_grasp(station, p_WB_xy, yaw_deg)
    assert np.linalg.norm(grasp.p_RG[:2] - p_WB[:2]) < 0.01


@pytest.mark.parametrize("p_WB_xy, yaw_deg", [((0.72, -0.15), 30.0), ((0.42, -0.38), -60.0)])
def test_on_the_baxter_bench_the_far_and_near_box_are_grasped_across_the_short_side(p_WB_xy, yaw_deg):
    # The far corner is 1.3 m from the slanted camera: seen as it is, the shipped weights found no
    # grasp there; re-rendered from 0.75 m straight above (camera.top_down_view) they do.
    station = box_station("baxter_bench")
    assert station.scenario.camera.top_down_view
    grasp, p_WB, yaw = best_grasp(station, p_WB_xy, yaw_deg)
    assert angle_difference(grasp.yaw, yaw + math.pi / 2) < math.radians(20)
    assert grasp.p_RG[2] == pytest.approx(station.scenario.workspace.table_height + BOX_SIZE[2], abs=0.01)
    assert np.linalg.norm(grasp.p_RG[:2] - p_WB[:2]) < BOX_SIZE[0] / 4  # on its middle half

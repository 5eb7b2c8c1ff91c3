"""Primitives executed on real station diagrams: pick, push, place (stacking), suction, Baxter, and a
pick whose arm cannot follow its path."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.primitives import run_primitive, tool_position
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
from drake_manip.success import object_lifted, stack_height

CUBE = 0.05


def _station(preset: str, count: int, object_set: str = "cubes", coupled_fingers: bool = False):
    scenario = load_scenario(preset)
    scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = object_set, count, False
    scenario.end_effector.coupled_fingers = coupled_fingers
    station = build_station(scenario, with_planner=True)
    return station, station.create_simulator()


def _place(station, simulator, i, xy, yaw=0.0, z=None) -> None:
    plant_context = station.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    z = station.scenario.workspace.table_height + CUBE / 2 + 1e-4 if z is None else z
    station.plant.SetFreeBodyPose(plant_context, station.object_body(i),
                                  RigidTransform(RotationMatrix.MakeZRotation(yaw), [*xy, z]))


def _p(station, simulator, i) -> np.ndarray:
    plant_context = station.plant.GetMyContextFromRoot(simulator.get_context())
    return station.object_body(i).EvalPoseInWorld(plant_context).translation()


@pytest.fixture(scope="module")
def rl_two_cubes():
    return _station("rl_cell", 2)


def test_pick_lifts_a_cube(rl_two_cubes):
    station, simulator = rl_two_cubes
    _place(station, simulator, 0, [0.5, 0.05], yaw=0.3)
    _place(station, simulator, 1, [0.45, -0.12])
    z0 = _p(station, simulator, 0)[2]
    outcome = run_primitive(station, simulator, "pick", [0.5, 0.05, CUBE], 0.3)
    assert outcome.result.status == "done", outcome.result.message
    assert outcome.result.grasped
    assert outcome.result.gripper_width == pytest.approx(CUBE, abs=0.005)
    assert object_lifted(z0, _p(station, simulator, 0)[2])


def test_a_close_until_still_ends_once_the_fingers_stop_and_the_pick_still_lifts(rl_two_cubes):
    """The RL cell's picks lift once the fingers have stopped on the cube, not after the full 0.4 s
    close: the same pick with the full close takes longer and grasps the same."""
    station, simulator = rl_two_cubes
    assert station.scenario.end_effector.close_until_still
    durations = {}
    for until_still in (True, False):
        station.scenario.end_effector.close_until_still = until_still
        try:
            _place(station, simulator, 0, [0.5, 0.05], yaw=0.3)
            _place(station, simulator, 1, [0.45, -0.12])
            run_primitive(station, simulator, "home")
            z0 = _p(station, simulator, 0)[2]
            result = run_primitive(station, simulator, "pick", [0.5, 0.05, CUBE], 0.3).result
        finally:
            station.scenario.end_effector.close_until_still = True
        assert result.status == "done" and result.grasped, result.message
        assert object_lifted(z0, _p(station, simulator, 0)[2])
        durations[until_still] = result.sim_end - result.sim_start
    assert durations[False] - durations[True] > 0.1


def test_place_on_another_cube_raises_the_stack_by_one(rl_two_cubes):
    station, simulator = rl_two_cubes
    table = station.scenario.workspace.table_height
    before = stack_height([_p(station, simulator, i) for i in range(2)], CUBE, table)
    outcome = run_primitive(station, simulator, "place", [0.45, -0.12, CUBE], 0.0)
    assert outcome.result.status == "done", outcome.result.message
    after = stack_height([_p(station, simulator, i) for i in range(2)], CUBE, table)
    assert (before, after) == (1, 2)
    # The RL cell eases the grip off before opening: opening at once kicked the cube 4-5 mm along
    # the jaw here (2-3 cm in the stacking env, off the stack)
    offset = np.linalg.norm(_p(station, simulator, 0)[:2] - _p(station, simulator, 1)[:2])
    assert offset < 0.004, f"placed cube {1000 * offset:.1f} mm off the one below"


def test_a_release_until_still_retreats_once_the_fingers_have_opened_and_stacks_the_same(rl_two_cubes):
    """The same stacking place with the full 0.4 s release and with one that ends once the fingers
    stop opening (the grasping cell's `release_until_still`): the early one is shorter, and both
    leave the cube on the stack, on centre."""
    station, simulator = rl_two_cubes
    ee = station.scenario.end_effector
    table = station.scenario.workspace.table_height
    durations = {}
    for until_still in (True, False):
        ee.release_until_still = until_still
        try:
            _place(station, simulator, 0, [0.5, 0.05])
            _place(station, simulator, 1, [0.45, -0.12])
            run_primitive(station, simulator, "home")
            assert run_primitive(station, simulator, "pick", [0.5, 0.05, CUBE], 0.0).result.grasped
            result = run_primitive(station, simulator, "place", [0.45, -0.12, CUBE], 0.0).result
        finally:
            ee.release_until_still = False
        assert result.status == "done", result.message
        assert stack_height([_p(station, simulator, i) for i in range(2)], CUBE, table) == 2
        assert np.linalg.norm(_p(station, simulator, 0)[:2] - _p(station, simulator, 1)[:2]) < 0.004
        durations[until_still] = result.sim_end - result.sim_start
    assert durations[False] - durations[True] > 0.1


@pytest.mark.parametrize("coupled", [True, False])
def test_coupled_fingers_centre_an_off_centre_cube_and_set_it_down_where_aimed(coupled):
    """A pick 8 mm off a cube's centre along the jaw: coupled fingers push the cube to the tool
    axis as they close; independent ones squeeze it where they meet it (4 mm off when written),
    which is what shows the coupling at work, and ease off dragging it sideways."""
    station, simulator = _station("rl_cell", 2, coupled_fingers=coupled)
    _place(station, simulator, 0, [0.5, 0.05])
    _place(station, simulator, 1, [0.45, -0.12])
    outcome = run_primitive(station, simulator, "pick", [0.508, 0.05, CUBE], 0.0)  # θ = 0: the jaw opens along x
    assert outcome.result.status == "done" and outcome.result.grasped, outcome.result.message
    q_l, q_r = station.finger_positions(simulator.get_context())
    off_axis = abs(_p(station, simulator, 0)[0] - tool_position(station, simulator.get_context())[0])
    run_primitive(station, simulator, "place", [0.45, -0.12, CUBE], 0.0)
    offset = np.linalg.norm(_p(station, simulator, 0)[:2] - _p(station, simulator, 1)[:2])
    if coupled:
        assert abs(q_l - q_r) < 5e-4 and off_axis < 0.001, (q_l, q_r, off_axis)
        assert offset < 0.002, f"placed cube {1000 * offset:.1f} mm off the one below"
    else:
        assert abs(q_l - q_r) > 0.004 and off_axis > 0.002, (q_l, q_r, off_axis)


def test_push_moves_a_cube_about_ten_centimetres_along_theta():
    station, simulator = _station("rl_cell", 1)
    theta = np.deg2rad(90)
    _place(station, simulator, 0, [0.5, -0.1])
    p0 = _p(station, simulator, 0)
    start = p0[:2] - (CUBE / 2 + 0.012) * np.array([np.cos(theta), np.sin(theta)])
    outcome = run_primitive(station, simulator, "push", [*start, 0.0], theta)
    assert outcome.result.status == "done", outcome.result.message
    moved = _p(station, simulator, 0) - p0
    along = moved[0] * np.cos(theta) + moved[1] * np.sin(theta)
    assert 0.07 < along < 0.12
    assert abs(moved[0] * np.sin(theta) - moved[1] * np.cos(theta)) < 0.03


def test_out_of_reach_request_is_infeasible_and_the_arm_stays_still(rl_two_cubes):
    station, simulator = rl_two_cubes
    run_primitive(station, simulator, "home")
    p_before = tool_position(station, simulator.get_context())
    outcome = run_primitive(station, simulator, "pick", [2.5, 0.0, 0.05], 0.0)
    assert outcome.result.status == "infeasible"
    assert "no IK solution" in outcome.result.message
    simulator.AdvanceTo(simulator.get_context().get_time() + 0.5)
    np.testing.assert_allclose(tool_position(station, simulator.get_context()), p_before, atol=2e-3)
    assert run_primitive(station, simulator, "home").result.status == "done"


def test_bad_request_is_infeasible_not_a_crash(rl_two_cubes):
    station, simulator = rl_two_cubes
    assert run_primitive(station, simulator, "pick", [np.nan, 0.0, 0.0]).result.status == "infeasible"
    assert run_primitive(station, simulator, "juggle", [0.5, 0.0, 0.0]).result.status == "infeasible"


def test_suction_pick_lifts_a_box():
    station, simulator = _station("suction_cell", 1)
    floor = station.scenario.workspace.table_height + station.bins["source_bin"].wall
    _place(station, simulator, 0, [0.7, 0.3], z=floor + CUBE / 2 + 1e-4)
    z0 = _p(station, simulator, 0)[2]
    outcome = run_primitive(station, simulator, "pick", [0.7, 0.3, floor + CUBE], 0.0)
    assert outcome.result.status == "done", outcome.result.message
    assert outcome.result.grasped
    assert object_lifted(z0, _p(station, simulator, 0)[2])


def test_baxter_picks_a_cube():
    station, simulator = _station("baxter_bench", 1)
    _place(station, simulator, 0, [0.65, -0.25])
    z0 = _p(station, simulator, 0)[2]
    outcome = run_primitive(station, simulator, "pick", [0.65, -0.25, CUBE], 0.0)
    assert outcome.result.status == "done", outcome.result.message
    assert outcome.result.grasped
    assert object_lifted(z0, _p(station, simulator, 0)[2])


def test_a_pick_whose_arm_cannot_follow_its_path_says_so(rl_two_cubes):
    """At (0.61, 0.15) with θ 93° the IK branch drives the UR5e into the cell: the joints end up to
    0.35 rad short of the path and the tool 17 cm above the table; at 3.5° the arm follows."""
    station, simulator = rl_two_cubes
    _place(station, simulator, 0, [0.3, -0.15])
    _place(station, simulator, 1, [0.3, 0.15])
    blocked = run_primitive(station, simulator, "pick", [0.609, 0.147, CUBE], np.radians(93.0)).result
    run_primitive(station, simulator, "home")
    followed = run_primitive(station, simulator, "pick", [0.609, 0.147, CUBE], np.radians(3.5)).result
    run_primitive(station, simulator, "home")
    assert "approach: the arm ended" in blocked.message and "from its path" in blocked.message
    assert followed.status == "done" and followed.message == ""

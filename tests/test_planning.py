"""Motion planning helpers: how deep a pick goes, how fast a loaded arm moves, how a place lets go."""

import numpy as np
import pytest

from drake_manip import planning
from drake_manip.planning import (CARRY_ACCELERATION, CARRY_SPEED_FRACTION, FINGER_ROOT_CLEARANCE, FINGERTIP_BELOW_TCP,
                                  MID_HEIGHT_MARGIN, MIN_MOVE_S, RELEASE_CLEARANCE, SPEED_FRACTION,
                                  TABLE_CLEARANCE, THIN_OBJECT_HEIGHT, MotionPlanner, PlanningError, PrimitiveRequest,
                                  pick_tcp_height)
from drake_manip.scenario import EndEffectorConfig, load_scenario
from drake_manip.systems.gripper import FINGER_GAINS


def fingertip(z_surface, gripper, z_table=0.0):
    return pick_tcp_height(z_surface, z_table, gripper) - FINGERTIP_BELOW_TCP


def test_fixed_pick_depth_as_in_chapter_6():
    gripper = EndEffectorConfig(pick_depth=0.03)
    assert fingertip(0.10, gripper) == pytest.approx(0.07)
    assert fingertip(0.02, gripper) == pytest.approx(TABLE_CLEARANCE)  # never into the table


def test_mid_height_picks_close_below_the_equator_of_a_sphere_but_not_on_the_palm():
    gripper = EndEffectorConfig(pick_depth=0.03, finger_length=0.06, pick_to_mid_height=True)
    r = 0.035  # a sphere resting on the table: top at 2r, widest at r
    assert fingertip(2 * r, gripper) == pytest.approx(r - MID_HEIGHT_MARGIN)
    assert fingertip(2 * r, gripper) < fingertip(2 * r, EndEffectorConfig(pick_depth=0.03)) - 0.01
    tall = 0.20  # an upright cylinder: the fingers reach down no more than the finger length allows
    assert fingertip(tall, gripper) == pytest.approx(tall - (0.06 - FINGER_ROOT_CLEARANCE))
    flat = 0.02  # a low box: the fixed depth and the table clearance rule
    assert fingertip(flat, gripper) == pytest.approx(TABLE_CLEARANCE)
    heights = np.array([2 * r, tall])  # works on arrays (the dataset labeller)
    np.testing.assert_allclose(fingertip(heights, gripper), [fingertip(2 * r, gripper), fingertip(tall, gripper)])


def test_a_thin_object_is_picked_with_the_fingertips_nearer_the_table_where_the_gripper_says():
    thin = EndEffectorConfig(pick_depth=0.03, pick_to_mid_height=True, thin_pick_clearance=0.002)
    domino = 0.009  # lying flat
    assert fingertip(domino, thin) == pytest.approx(0.002)
    assert fingertip(domino, EndEffectorConfig(pick_depth=0.03)) == pytest.approx(TABLE_CLEARANCE)
    low_box = THIN_OBJECT_HEIGHT + 0.005  # not thin: the usual clearance
    assert fingertip(low_box, thin) == pytest.approx(TABLE_CLEARANCE)
    np.testing.assert_allclose(fingertip(np.array([domino, low_box]), thin), [0.002, TABLE_CLEARANCE])
    assert load_scenario("grasping_cell").end_effector.thin_pick_clearance == 0.002
    assert load_scenario("rl_cell").end_effector.thin_pick_clearance is None  # as its weights were trained


def test_the_grasping_cells_pick_to_mid_height_and_the_rl_cell_keeps_the_fixed_depth():
    assert load_scenario("grasping_cell").end_effector.pick_to_mid_height
    assert load_scenario("baxter_bench").end_effector.pick_to_mid_height
    assert not load_scenario("rl_cell").end_effector.pick_to_mid_height


def test_a_carry_is_time_optimal_within_the_velocity_limits_and_the_carry_acceleration():
    planner = MotionPlanner(load_scenario("grasping_cell"))
    q0 = planner.home_q
    q1 = q0 + np.array([1.2, -0.3, 0.4, 0.0, 0.2, 0.5])
    carry = planner.carry_move(q0, q1)
    times = np.linspace(0, carry.end_time(), 400)
    vmax = np.asarray(planner.arm.velocity_limits) * SPEED_FRACTION
    np.testing.assert_allclose(carry.value(0).ravel(), q0)
    np.testing.assert_allclose(carry.value(carry.end_time()).ravel(), q1)
    for t in (0.0, carry.end_time()):
        np.testing.assert_allclose(carry.EvalDerivative(t, 1).ravel(), 0.0, atol=1e-9)
    assert max(np.max(np.abs(carry.EvalDerivative(t, 1)).ravel() / vmax) for t in times) <= 1 + 1e-9
    # The leading joint accelerates at the limit half way and decelerates the rest: a triangle.
    assert max(np.abs(carry.EvalDerivative(t, 2)).max() for t in times) == pytest.approx(CARRY_ACCELERATION)
    assert carry.end_time() == pytest.approx(2 * np.sqrt(1.2 / CARRY_ACCELERATION))
    # A long carry cruises at the limit speed.
    far = planner.carry_move(q0, q0 + np.array([3.0, 0, 0, 0, 0, 0]))
    cruise = vmax[0]
    assert far.end_time() == pytest.approx(3.0 / cruise + cruise / CARRY_ACCELERATION)
    # Shorter than a free move's cubic slowed to the same peak acceleration (6·Δq/T² = a).
    assert carry.end_time() < np.sqrt(6 * 1.2 / CARRY_ACCELERATION)


def test_a_short_carry_lasts_the_minimum_and_a_slowed_planner_stretches_it():
    planner = MotionPlanner(load_scenario("grasping_cell"))
    q0 = planner.home_q
    assert planner.carry_move(q0, q0 + 0.01).end_time() == pytest.approx(MIN_MOVE_S)
    assert planner.carry_move(q0, q0).end_time() == pytest.approx(MIN_MOVE_S)
    q1 = q0 + np.array([1.2, -0.3, 0.4, 0.0, 0.2, 0.5])
    nominal = planner.carry_move(q0, q1)
    planner.speed_scale = 0.5
    slow = planner.carry_move(q0, q1)
    assert slow.end_time() == pytest.approx(2 * nominal.end_time())
    np.testing.assert_allclose(slow.value(slow.end_time() / 2), nominal.value(nominal.end_time() / 2), atol=1e-12)


def test_an_rl_cell_place_eases_the_grip_off_before_opening_and_a_grasping_cell_opens_at_once():
    def place_phases(preset):
        planner = MotionPlanner(load_scenario(preset))
        phases = planner.plan(PrimitiveRequest("place", (0.5, 0.0, 0.05), 0.0), planner.home_q).phases
        return {p.name: p for p in phases}

    rl = load_scenario("rl_cell").end_effector
    phases = place_phases("rl_cell")
    ease = phases["ease off"]
    assert ease.trajectory.end_time() == pytest.approx(rl.release_time) and rl.release_time > 0
    # from where the PD force equals the grip limit (the squeeze starts to fade) to just open
    assert ease.ee_ramp == pytest.approx((-2 * rl.max_force / FINGER_GAINS[0], RELEASE_CLEARANCE))
    assert list(phases).index("ease off") == list(phases).index("release") - 1
    assert "ease off" not in place_phases("grasping_cell")
    # The grasping cell retreats once the fingers have opened; the others hold the full release.
    assert place_phases("grasping_cell")["release"].until == "still"
    assert place_phases("rl_cell")["release"].until is None and place_phases("baxter_bench")["release"].until is None


def test_only_the_grasping_cell_carries_time_optimally():
    def carry(preset):
        planner = MotionPlanner(load_scenario(preset))
        trajectory = planner.plan(PrimitiveRequest("place", (0.5, 0.0, 0.05), 0.0), planner.home_q).phases[0].trajectory
        return planner, trajectory, trajectory.value(trajectory.end_time()).ravel()

    planner, trajectory, q_above = carry("grasping_cell")
    assert trajectory.end_time() == pytest.approx(planner.carry_move(planner.home_q, q_above).end_time())
    assert trajectory.end_time() < planner.joint_move(planner.home_q, q_above, CARRY_SPEED_FRACTION).end_time()
    planner, trajectory, q_above = carry("rl_cell")
    assert trajectory.end_time() == pytest.approx(planner.joint_move(planner.home_q, q_above, CARRY_SPEED_FRACTION).end_time())


def test_a_line_step_reseeds_when_snopt_leaves_for_another_branch(monkeypatch):
    # A greedy RoManNet test run on 30 blocks ended with this pick judged infeasible 10 times in a
    # row: seeded at the bottom of the approach, the first lift step left for another IK branch (planning._line_step).
    planner = MotionPlanner(load_scenario("rl_cell"))
    request = PrimitiveRequest("pick", (0.639, -0.049, 0.0), np.radians(79))
    phases = {p.name: p.trajectory for p in planner.plan(request, planner.home_q).phases}
    approach, lift = phases["approach"], phases["lift"]
    # the lift retraces the approach on the same IK branch
    np.testing.assert_allclose(lift.value(lift.end_time()).ravel(), approach.value(0.0).ravel(), atol=0.05)
    np.testing.assert_allclose(lift.value(0.0).ravel(), approach.value(approach.end_time()).ravel(), atol=1e-9)
    monkeypatch.setattr(planning, "LINE_RESEED_NUDGE", 0.0)  # no second seed: the case it is for
    with pytest.raises(PlanningError, match="pick lift"):
        planner.plan(request, planner.home_q)


def test_a_suction_pick_given_a_normal_meets_the_tilted_face_head_on_then_lifts_straight_up():
    scenario = load_scenario("suction_cell")
    planner = MotionPlanner(scenario)
    source = scenario.workspace.bins[0]
    p = np.array([*source.center_xy, scenario.workspace.table_height + 0.06])
    tilt = np.deg2rad(39.0)
    n = np.array([np.sin(tilt) * np.cos(0.5), np.sin(tilt) * np.sin(0.5), np.cos(tilt)])
    plan = planner.plan(PrimitiveRequest("pick", tuple(p), 0.0, normal_W=tuple(n)), planner.home_q)
    move, descend = plan.phases
    assert descend.until == "sealed"
    for t in (0.0, descend.trajectory.end_time()):
        X_WT = planner.tool_pose(descend.trajectory.value(t).ravel())
        np.testing.assert_allclose(X_WT.rotation().col(2), -n, atol=0.01)  # the cup faces the face
    start = planner.tool_pose(descend.trajectory.value(0.0).ravel()).translation()
    end = planner.tool_pose(descend.trajectory.value(descend.trajectory.end_time()).ravel()).translation()
    np.testing.assert_allclose(start, p + planning.PRE_HEIGHT * n, atol=1e-3)
    np.testing.assert_allclose(end, p - 0.02 * n, atol=1e-3)
    q_sealed = descend.trajectory.value(0.5 * descend.trajectory.end_time()).ravel()
    lift = descend.then(q_sealed).trajectory
    X_0, X_1 = (planner.tool_pose(lift.value(t).ravel()) for t in (0.0, lift.end_time()))
    np.testing.assert_allclose(X_1.translation() - X_0.translation(), [0, 0, planning.PRE_HEIGHT], atol=1e-3)
    np.testing.assert_allclose(X_1.rotation().matrix(), X_0.rotation().matrix(), atol=0.02)
    with pytest.raises(PlanningError, match="normal_W must be a unit vector with positive z"):
        planner.plan(PrimitiveRequest("pick", tuple(p), 0.0, normal_W=(0.0, 0.0, 2.0)), planner.home_q)

"""The grasp protocol's rules: a failed grasp is not repeated while the scene is unchanged, and a
held object is released clear of the basket's rim."""

from types import SimpleNamespace

import numpy as np
import pytest

from drake_manip.camera import Workspace
from drake_manip.grasp import RobotGrasp
from drake_manip.planning import FINGERTIP_BELOW_TCP, PLACE_FINGERTIP_HEIGHT, pick_tcp_height
from drake_manip.protocols.grasping import CHANGE_RADIUS, BASKET_RIM_CLEARANCE, _release_height, still_failing, untried
from drake_manip.scenario import load_scenario


def grasp(x, yaw, quality=1.0):
    return RobotGrasp(p_RG=[x, 0.0, 0.05], yaw=yaw, width=0.04, quality=quality)


def test_without_failures_the_candidates_come_first_then_turned_a_quarter():
    a, b = grasp(0.40, 0.0), grasp(0.50, 1.0)
    out = untried([a, b], [])
    assert out[:2] == [a, b]
    assert [g.yaw for g in out[2:]] == [np.pi / 2, 1.0 + np.pi / 2]


def test_a_failed_grasp_is_skipped_even_across_the_half_turn_symmetry():
    a, b = grasp(0.40, 0.1), grasp(0.50, 1.0)
    failed = [grasp(0.405, 0.1 + np.pi)]  # 5 mm away, the same jaw axis
    out = untried([a, b], failed)
    assert out[0] is b
    assert all(not (np.allclose(g.p_RG, a.p_RG) and np.isclose(g.yaw, a.yaw)) for g in out)
    assert any(np.allclose(g.p_RG, a.p_RG) and np.isclose(g.yaw, a.yaw + np.pi / 2) for g in out)


def test_a_grasp_far_enough_or_turned_enough_is_new():
    a = grasp(0.40, 0.0)
    assert untried([a], [grasp(0.43, 0.0)])[0] is a  # 3 cm away
    assert untried([a], [grasp(0.40, 0.5)])[0] is a  # 29 degrees turned


def test_a_failed_grasp_is_forgotten_only_when_the_heightmap_near_it_changes():
    workspace = Workspace(0.2, -0.224)
    then = np.zeros(workspace.shape, np.float32)
    then[100:130, 100:130] = 0.05  # the object the grasp failed on
    g = RobotGrasp(p_RG=workspace.pixel_to_world(115, 115, 0.05), yaw=0.0, width=0.06)
    far = then.copy()
    far[10:40, 10:40] = 0.05  # an object moved in far away: a success elsewhere changes nothing here
    assert [kept for kept, _ in still_failing([(g, then)], far, workspace)] == [g]
    near = then.copy()
    edge = 115 + int(0.8 * CHANGE_RADIUS / workspace.resolution)
    near[edge - 5:edge + 5, 110:120] = 0.04  # a neighbour removed (or dropped) within the radius
    assert still_failing([(g, then)], near, workspace) == []


def test_when_everything_failed_the_candidates_are_tried_again():
    a = grasp(0.40, 0.0)
    assert untried([a], [a, grasp(0.40, np.pi / 2)]) == [a]


def test_summary_counts_failed_simulations_apart():
    from drake_manip.protocols.grasping import Attempt, simulation_failure, summarize

    ok = Attempt(0, 0, "baseline", {}, "done", True, True, "box_0", {"pick": 1.0}, "in basket")
    summary = summarize([ok, simulation_failure(0, 1, "baseline", RuntimeError("NaN"))])["baseline"]
    assert summary["attempts"] == 1 and summary["successes"] == 1 and summary["simulation_failures"] == 1
    assert summary["outcomes"] == {"in basket": 1}


def test_release_keeps_everything_the_fingers_may_hold_above_the_basket_rim():
    station = SimpleNamespace(scenario=load_scenario("grasping_cell"))
    ws, ee = station.scenario.workspace, station.scenario.end_effector
    rim = ws.table_height + ws.basket.wall + ws.basket.inner_size[2]
    for top in (0.02, 0.07, 0.15):  # a flat box, a sphere, a standing cylinder
        grasp = RobotGrasp(p_RG=np.array([0.5, 0.0, ws.table_height + top]), yaw=0.0, width=0.05, quality=1.0)
        fingertip_at_pick = pick_tcp_height(grasp.p_RG[2], ws.table_height, ee) - FINGERTIP_BELOW_TCP
        hang = fingertip_at_pick - ws.table_height  # the most the object can reach below the fingertips
        fingertip_at_release = _release_height(station, grasp) + PLACE_FINGERTIP_HEIGHT
        assert fingertip_at_release - hang == pytest.approx(rim + BASKET_RIM_CLEARANCE)

"""ClutterRemoval on a real diagram with two cubes: picks remove objects, pushes into free space
change nothing, seeds make resets repeatable, ten failures in a row end an episode, an object
thrown faster than the ejection limit is taken out of play."""

import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from pydrake.multibody.math import SpatialVelocity

from drake_manip.envs import ClutterRemoval
from drake_manip.ejection import MAX_SPEED_M_S
from drake_manip.envs.base import FREE_HEIGHT

PICK, PUSH = 1, 0


@pytest.fixture(scope="module")
def env():
    env = ClutterRemoval(2, object_set="cubes")
    yield env
    env.close()


def _cell(env, p_WO) -> tuple[int, int]:
    row, col = env.obs_workspace.cell_of(np.asarray(p_WO))
    return int(row), int(col)


def _free_cell(env, info, clearance: float = 0.2) -> tuple[int, int]:
    """A workspace corner cell at least `clearance` from every object."""
    ws = env.obs_workspace
    p_WO = np.array(list(info["object_positions"].values()))[:, :2]
    for row, col in [(10, 10), (10, 213), (213, 10), (213, 213)]:
        if np.min(np.linalg.norm(p_WO - ws.center_of(row, col), axis=1)) > clearance:
            return row, col
    raise AssertionError("no free corner")


def test_picking_each_cube_removes_it_until_the_workspace_is_empty(env):
    _, info = env.reset(seed=0)
    names = sorted(info["object_positions"])
    for k, name in enumerate(names):
        row, col = _cell(env, info["object_positions"][name])
        obs, reward, terminated, truncated, info = env.step([PICK, row, col, 0])
        assert info["planner_status"] == "done", info["planner_message"]
        assert info["success"] and info["grasped"] and info["lifted_object"] == name
        assert reward == 1.0 and info["failed_attempts"] == 0
        assert name not in info["object_positions"]
        assert info["objects_removed"] == k + 1 and info["objects_in_workspace"] == len(names) - k - 1
        assert obs["depth"][row, col] < FREE_HEIGHT
    assert terminated and not truncated and info["done_reason"] == "task_done"
    assert info["progress"] == pytest.approx(1.0)


def test_a_picked_cube_is_removed_after_the_lift_and_the_arm_goes_home_empty_handed(env, monkeypatch):
    from drake_manip.envs import base

    _, info = env.reset(seed=0)
    name = sorted(info["object_positions"])[0]
    events = []
    run = base.run_recoverable
    def recorded(station, simulator, primitive, *args, **kwargs):
        events.append((primitive, int(np.count_nonzero(env._in_play))))
        return run(station, simulator, primitive, *args, **kwargs)

    monkeypatch.setattr(base, "run_recoverable", recorded)
    row, col = _cell(env, info["object_positions"][name])
    _, _, _, _, info = env.step([PICK, row, col, 0])
    assert info["success"] and info["lifted_object"] == name and info["objects_held"] == []
    assert events == [("pick", 2), ("home", 1)]  # out of play before the way home


def test_push_through_free_space_changes_nothing(env):
    _, info = env.reset(seed=0)
    row, col = _free_cell(env, info)
    angle = 0 if col < 112 else env.n_angles // 2  # push towards the middle of its edge, away from the corner
    env.skip_unreachable = False  # execute the motion
    try:
        obs, reward, terminated, truncated, info = env.step([PUSH, row, col, angle])
    finally:
        env.skip_unreachable = True
    assert info["planner_status"] == "done", info["planner_message"]
    assert not info["heightmap_changed"] and not info["success"] and reward == 0.0
    assert info["failed_attempts"] == 1 and not (terminated or truncated)


def test_same_seed_gives_the_same_initial_poses(env):
    _, a = env.reset(seed=3)
    _, b = env.reset(seed=3)
    _, c = env.reset(seed=4)
    assert a["object_positions"] == b["object_positions"]
    assert a["object_positions"] != c["object_positions"]


def test_ten_failed_attempts_in_a_row_end_the_episode(env):
    _, info = env.reset(seed=0)
    row, col = _free_cell(env, info)
    for attempt in range(1, 11):
        _, reward, terminated, truncated, info = env.step([PICK, row, col, 3])
        assert info["planner_status"] == "skipped" and not info["success"]
        assert info["failed_attempts"] == attempt
        assert truncated == (attempt == 10) and not terminated
    assert info["done_reason"] == "failed_attempts"
    with pytest.raises(ResetNeeded, match=r"the episode ended \(failed_attempts\)"):  # no 11th failure counted
        env.step([PICK, row, col, 3])


def test_a_pick_within_reach_of_an_object_is_executed_not_skipped(env):
    _, info = env.reset(seed=0)
    p_WO = np.array(next(iter(info["object_positions"].values())))
    row, col = _cell(env, p_WO + [0.0, 0.06, 0.0])  # 6 cm beside the cube, across the fingers
    _, _, _, _, info = env.step([PICK, row, col, 0])
    assert info["planner_status"] != "skipped"


def test_angle_bins_cover_half_a_turn_for_pick_and_a_full_turn_for_push(env):
    _, info = env.reset(seed=0)
    row, col = _free_cell(env, info)
    quarter = env.n_angles // 4
    assert env.step([PICK, row, col, quarter])[4]["theta"] == pytest.approx(np.pi / 4)
    assert env.step([PUSH, row, col, quarter])[4]["theta"] == pytest.approx(np.pi / 2)
    with pytest.raises(ValueError, match="action must be"):
        env.step([3, row, col, 0])
    with pytest.raises(ValueError, match=r"action must be 4 integers.*of dtype float64"):  # not truncated to ints
        env.step([1.0, row + 0.7, col + 0.9, 3.9])


def test_an_object_thrown_faster_than_the_ejection_limit_is_taken_out_of_play(env):
    _, info = env.reset(seed=0)
    first, second = sorted(info["object_positions"])
    thrown = env._bodies[[s.name for s in env.station.objects].index(second)]
    env.station.plant.SetFreeBodySpatialVelocity(env._plant_context(), thrown,
                                                 SpatialVelocity(w=[0.0, 0.0, 0.0], v=[0.0, 0.0, MAX_SPEED_M_S + 2.0]))
    row, col = _cell(env, info["object_positions"][first])
    _, _, terminated, _, info = env.step([PICK, row, col, 0])
    assert info["objects_ejected"] == 1 and second not in info["object_positions"]
    assert info["success"] and info["lifted_object"] == first
    assert terminated and info["done_reason"] == "task_done"

"""BlockStacking on a real diagram with three cubes and goal height 3: a cube placed on another
reports progress 2/3, taking it off again is a progress reversal, and the goal ends the episode."""

import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import pytest

from drake_manip.envs import BlockStacking

PICK, PLACE = 1, 2


def test_stacking_progress_reversal_and_goal():
    env = BlockStacking(goal_height=3, num_cubes=3)
    _, info = env.reset(seed=1)
    assert info["progress"] == pytest.approx(1 / 3) and info["stack_height"] == 1
    a, b, c = sorted(info["object_positions"])

    def at(name):
        row, col = env.obs_workspace.cell_of(np.asarray(info["object_positions"][name]))
        return int(row), int(col)

    def step(primitive, name):
        nonlocal info
        _, reward, terminated, truncated, info = env.step([primitive, *at(name), 0])
        assert info["planner_status"] == "done", info["planner_message"]
        return reward, terminated

    step(PICK, a)
    assert info["success"] and info["objects_held"] == [a]
    step(PLACE, b)
    assert info["success"] and info["progress"] == pytest.approx(2 / 3)
    assert info["stack_height"] == info["stack_height_depth"] == 2 and not info["progress_reversal"]
    step(PICK, a)  # a is now on top of b
    assert info["success"] and info["progress_reversal"] and info["progress"] == pytest.approx(1 / 3)
    step(PLACE, b)
    step(PICK, c)
    _, terminated = step(PLACE, b)
    assert info["success"] and info["progress"] == pytest.approx(1.0) and info["stack_height"] == 3
    assert terminated and info["done_reason"] == "task_done"
    env.close()

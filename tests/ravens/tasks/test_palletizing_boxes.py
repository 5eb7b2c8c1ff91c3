"""palletizing-boxes: the zone reward on hand-placed boxes, boxes arriving one at a time, and the
oracle stacking two layers (real Drake cell, rendered cameras)."""

import gymnasium
import numpy as np
import pytest

from drake_manip.ravens import env_id
from drake_manip.ravens.env import planar, yaw_of
from drake_manip.ravens.tasks.palletizing_boxes import BOX_SIZE, GRID, PALLET_SIZE


def _in_play(env):
    return [i for i in range(env.n_boxes) if env.in_play(i)]


def test_reward_is_the_fraction_of_box_points_over_the_pallet(pallet_env):
    _, info = pallet_env.reset(seed=4)
    env = pallet_env.unwrapped
    assert info["task_reward"] == 0.0 and len(_in_play(env)) == 1  # one box has come, off the pallet
    X_WP = env.fixture_pose(0)
    assert np.sign(env.pose(_in_play(env)[0]).translation()[1]) == -np.sign(X_WP.translation()[1])
    for i in range(3):
        env.unpark(i, env.target(0, i))
    assert env.on_pallet() == pytest.approx(3 / env.n_boxes)
    # A box across the pallet's +x edge, long side across it, its centre 9 mm out: 2 of the 5
    # columns of its points (18 mm apart) are over the pallet.
    p_WB = X_WP.multiply([PALLET_SIZE[0] / 2 + 0.009, 0.0, 0.05])
    env.unpark(3, planar(*p_WB, yaw_of(X_WP)))
    assert env.on_pallet() == pytest.approx((3 + 2 / 5) / env.n_boxes)


def test_layers_and_bad_layer_count():
    assert BOX_SIZE == pytest.approx((0.09, 0.17 / 3, 0.17 / 3))
    assert GRID[0] * GRID[1] == 6
    with pytest.raises(ValueError, match=r"layers must be an integer in 1..3, got 4"):
        gymnasium.make(env_id("palletizing-boxes"), layers=4)


@pytest.mark.slow
def test_oracle_stacks_two_layers_and_the_episode_ends_with_the_last_box(pallet_env):
    obs, info = pallet_env.reset(seed=0)
    env = pallet_env.unwrapped
    rewards, done = [], False
    while not done:
        _, reward, terminated, truncated, info = pallet_env.step(env.oracle())
        rewards.append(reward)
        done = terminated or truncated
        assert len(_in_play(env)) == min(info["steps"] + 1, env.n_boxes)  # the next box came
    assert terminated and info["success"] and info["steps"] == env.n_boxes == 12
    assert rewards == pytest.approx([1 / 12] * 12, abs=0.01)
    for layer in range(2):  # every target filled; the second layer turned a quarter from the first
        for k in range(6):
            X_WT = env.target(layer, k)
            assert any(np.linalg.norm(env.pose(i).translation() - X_WT.translation()) < 0.01 for i in range(12))

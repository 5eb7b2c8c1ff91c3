"""Tests of the TPG and baseline rewards (dissertation, chapter 6)."""

import math

import numpy as np
import pytest

from drake_manip.rl.reward import (
    GaussianSpread, Outcome, angle_spread, baseline_reward, gaussian_spread, stacking_progress, tpg_reward,
    tpg_reward_map,
)

SHAPE = (64, 64)


def test_tpg_reward_weights_push_a_fifth_of_pick_and_place():
    for primitive, weight in (("push", 0.2), ("pick", 1.0), ("place", 1.0)):
        assert tpg_reward(Outcome(primitive, True, 0.25, 0.5)) == pytest.approx(weight * 0.5)


def test_failed_primitive_and_progress_reversal_give_zero():
    assert tpg_reward(Outcome("pick", False, 0.2, 0.6)) == 0.0
    assert tpg_reward(Outcome("place", True, 0.75, 0.5)) == 0.0  # the stack fell: reversal
    assert tpg_reward(Outcome("push", True, 0.4, 0.4)) == pytest.approx(0.2 * 0.4)  # no change is no reversal


def test_baseline_reward_is_success():
    assert baseline_reward(Outcome("push", True, 0.5, 0.1)) == 1.0
    assert baseline_reward(Outcome("pick", False, 0.0, 1.0)) == 0.0


def test_outcome_is_validated():
    with pytest.raises(ValueError, match="unknown primitive"):
        Outcome("grasp", True, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"progress_after must be in \[0, 1\], got 1.5"):
        Outcome("pick", True, 0.0, 1.5)


def test_stacking_progress_is_stack_height_over_goal_capped_at_one():
    depth = np.zeros(SHAPE, np.float32)  # 2 mm cells
    depth[20:45, 20:45] = 0.10  # a 5 cm block seen on top of another
    assert stacking_progress(depth, 0.05, 0.002, 4) == pytest.approx(0.5)
    assert stacking_progress(depth, 0.05, 0.002, 2) == 1.0
    assert stacking_progress(depth, 0.05, 0.002, 1) == 1.0
    with pytest.raises(ValueError, match="goal_height"):
        stacking_progress(depth, 0.05, 0.002, 0)


def test_gaussian_is_twice_as_long_along_the_gripper_as_across():
    for theta in (0.0, math.pi / 2, math.pi / 4, 2.0):
        g = gaussian_spread(32, 32, theta, SHAPE)
        rows, cols = np.nonzero(g >= 0.5)
        along = (cols - 32) * math.cos(theta) + (rows - 32) * math.sin(theta)
        across = (rows - 32) * math.cos(theta) - (cols - 32) * math.sin(theta)
        assert np.ptp(along) == pytest.approx(2 * np.ptp(across), rel=0.25), theta
    g = gaussian_spread(32, 32, 0.0, SHAPE, GaussianSpread(sigma_across=2.0))
    assert g[32, 32 + 4] == pytest.approx(math.exp(-0.5)) == pytest.approx(g[32 + 2, 32])  # one σ each way
    assert g[32, 32 + 4] > g[32 + 4, 32]
    diagonal = gaussian_spread(32, 32, math.pi / 4, SHAPE)
    assert diagonal[32 + 4, 32 + 4] == pytest.approx(diagonal[32 + 2, 32 - 2])  # 4√2 along = 2√2 across


def test_tpg_map_keeps_the_full_reward_at_the_action_pixel_and_spreads_less_around_it():
    label = tpg_reward_map(0.6, 10, 50, 0.3, SHAPE)
    assert label[10, 50] == pytest.approx(0.6)
    assert label.max() == pytest.approx(0.6) and np.unravel_index(label.argmax(), SHAPE) == (10, 50)
    assert 0 < label[10, 51] < 0.6
    truncate = GaussianSpread().truncate * GaussianSpread().sigma_along
    rows, cols = np.nonzero(label)
    assert np.hypot(rows - 10, cols - 50).max() <= truncate  # cut off beyond 3σ, and clipped at the border
    assert label.shape == SHAPE and label.dtype == np.float32
    assert not tpg_reward_map(0.0, 10, 50, 0.3, SHAPE).any()
    with pytest.raises(ValueError, match="outside the 64×64 map"):
        gaussian_spread(64, 0, 0.0, SHAPE)


def test_angle_spread_has_a_unit_peak_wraps_around_and_is_cut_off():
    weights = angle_spread(0, 16, GaussianSpread(sigma_bins=1.0, truncate=3.0))
    assert weights.dtype == np.float32 and weights[0] == 1.0
    assert weights[1] == pytest.approx(np.exp(-0.5)) and weights[15] == weights[1]  # bin 15 neighbours bin 0
    assert weights[3] == pytest.approx(np.exp(-4.5)) and weights[4] == 0.0 and weights[8] == 0.0
    with pytest.raises(ValueError, match="outside 0..15"):
        angle_spread(16, 16)

"""RL task metrics (dissertation, chapter 6) on hand-made episode logs, against hand-computed values."""

import math

import numpy as np
import pytest

from drake_manip.rl.metrics import (
    EpisodeLog, action_efficiency, completion_rate, ideal_actions, learning_curve, pick_success, summarize,
)


def _log(ideal, steps, done_reason):
    log = EpisodeLog(ideal)
    for i, (primitive, success) in enumerate(steps):
        log.record(primitive, success, done_reason if i == len(steps) - 1 else "")
    return log


@pytest.fixture
def runs():
    return [
        # 3 objects, done in 5 actions: 4 picks of which 3 succeeded.
        _log(3, [("push", True), ("pick", True), ("pick", False), ("pick", True), ("pick", True)], "task_done"),
        # 2 objects, 2 perfect picks.
        _log(2, [("pick", True), ("pick", True)], "task_done"),
        # 10 failures in a row: not completed, left out of pick success and efficiency.
        _log(2, [("pick", False)] * 10, "failed_attempts"),
        # stopped by the action cap: the task was not finished either.
        _log(2, [("pick", True), ("push", False), ("pick", False)], "action_cap"),
    ]


def test_metrics_match_hand_computed_values(runs):
    assert completion_rate(runs) == pytest.approx(2 / 4)
    assert pick_success(runs) == pytest.approx((3 + 2) / (4 + 2))
    assert action_efficiency(runs) == pytest.approx((3 / 5 + 2 / 2) / 2)
    s = summarize(runs)
    assert (s["runs"], s["completed"], s["actions"], s["picks"]) == (4, 2, 20, 18)
    assert runs[0].efficiency == pytest.approx(0.6) and math.isnan(runs[2].efficiency)


def test_metrics_are_undefined_without_completed_runs(runs):
    failed = runs[2:]
    assert completion_rate(failed) == 0.0
    assert math.isnan(pick_success(failed)) and math.isnan(action_efficiency(failed))
    assert math.isnan(completion_rate([]))


def test_ideal_actions_per_task():
    assert ideal_actions("clutter", objects=10) == 10
    assert ideal_actions("arrangements", objects=4) == 4
    assert [ideal_actions("stacking", goal_height=h) for h in (2, 3, 4, 5)] == [2, 4, 6, 8]
    assert ideal_actions("suction", objects=10, transfers=2) == 40
    with pytest.raises(ValueError):
        ideal_actions("juggling", objects=1)


def test_episode_log_round_trips_through_a_dict(runs):
    again = EpisodeLog.from_dict(runs[0].to_dict())
    assert again == runs[0] and again.completed and again.successful_picks == 3


def test_ejections_and_a_failed_simulation_s_error_are_kept_and_counted():
    thrown = _log(2, [("pick", True), ("pick", True)], "task_done")
    thrown.record("pick", True, "task_done", ejected=1)
    failed = EpisodeLog(2, done_reason="simulation_failed", error="SceneGraph encountered a non-finite value")
    dropped = _log(4, [("pick", True), ("place", False)], "task_done")
    dropped.record("pick", True, "task_done", outside_bins=1)
    assert dropped.outside_bins == 1 and "outside_bins" not in thrown.to_dict()
    for log in (thrown, failed, dropped):
        assert EpisodeLog.from_dict(log.to_dict()) == log
    assert summarize([thrown, failed])["objects_ejected"] == 1
    assert summarize([thrown, failed])["simulation_failures"] == 1


def test_learning_curve_rolls_over_the_window():
    successes, completed_ideal = [1, 0, 1, 1], [0, 0, 2, 0]
    success, efficiency = learning_curve(successes, completed_ideal, window=3)
    np.testing.assert_allclose(success, [1, 1 / 2, 2 / 3, 2 / 3])
    np.testing.assert_allclose(efficiency, [0, 0, 2 / 3, 2 / 3])
    _, capped = learning_curve(successes, completed_ideal, window=1)
    np.testing.assert_allclose(capped, [0, 0, 1, 0])  # 2 ideal actions in a 1-action window: capped at 1
    with pytest.raises(ValueError):
        learning_curve([1], [0, 0], window=2)

"""packing-boxes: the container's floor split into boxes (Ravens' rule), the zone reward on
hand-placed boxes, and the done rule at the last box (real Drake cell, rendered cameras)."""

import itertools

import numpy as np
import pytest

from drake_manip.ravens.env import box_points, planar, yaw_of
from drake_manip.ravens.tasks.packing_boxes import GAP, MIN_SIDE, layouts, split_footprint


def test_split_cuts_only_sides_over_twice_the_smallest_and_keeps_gaps():
    rng = np.random.default_rng(3)
    assert len(split_footprint(np.zeros(2), np.array([0.09, 0.1]), rng)) == 1
    parts = split_footprint(np.zeros(2), np.array([0.2, 0.09]), rng)
    assert len(parts) >= 2 and all(hi[1] == 0.09 and lo[1] == 0.0 for lo, hi in parts)  # cut across x only
    for inner, boxes in layouts():
        assert len(boxes) >= 2
        for (c, size), (d, other) in itertools.combinations(boxes, 2):  # GAP apart on some axis
            assert np.any(np.abs(c - d) >= (size[:2] + other[:2]) / 2 + GAP - 1e-9)
        for c, size in boxes:
            assert np.all(size[:2] >= MIN_SIDE - GAP / 2 - 1e-9) and np.all(size[:2] <= 2 * MIN_SIDE + 1e-9)
            assert np.all(np.abs(c) + size[:2] / 2 <= inner / 2 - GAP + 1e-9)  # 1 cm in from the walls
        areas = [size[0] * size[1] for _, size in boxes]
        assert areas == sorted(areas, reverse=True)


def test_reward_is_the_fraction_of_box_points_over_the_container(packing):
    _, info = packing.reset(seed=0)
    env = packing.unwrapped
    boxes = env.boxes()
    assert info["task_reward"] == 0.0 and len(boxes) >= 2 and env.packed() == 0.0
    for m, (i, _) in enumerate(boxes):
        env.set_pose(i, env.slot(m))
    assert env.packed() == pytest.approx(1.0)
    # The largest box 30 cm along the container's x from its slot: out, and only its share lost.
    X_WS = env.slot(0)
    env.set_pose(boxes[0][0], planar(*X_WS.multiply([0.3, 0.0, 0.0])[:2], 0.025, yaw_of(X_WS)))
    counts = [box_points(size).shape[1] for _, size in boxes]
    assert env.packed([0]) == 0.0 and env.packed() == pytest.approx(1.0 - counts[0] / sum(counts))


def test_last_box_packed_ends_the_episode_with_success(packing):
    packing.reset(seed=0)
    env = packing.unwrapped
    boxes = env.boxes()
    for m, (i, _) in enumerate(boxes[1:], start=1):
        env.set_pose(i, env.slot(m))
    env.settle()
    _, _, terminated, truncated, info = packing.step(env.oracle())
    assert info["picked"] == env.object_specs[boxes[0][0]].name
    assert terminated and not truncated and info["success"] and info["task_reward"] == pytest.approx(1.0)

"""manipulating-rope: the rope's beads held together by their constraints, its spawn clear of the
square, the reward on hand-placed beads (either end to either corner) and one oracle step that
carries a bead on the cup's hold (real Drake cell, rendered cameras)."""

import numpy as np
import pytest

from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens.env import planar
from drake_manip.ravens.tasks.manipulating_rope import BEAD_RADIUS, LINKS, PITCH, POS_EPS, SIDE


def _beads(env) -> np.ndarray:
    return np.array([env.pose(i).translation() for i in range(LINKS)])


def _joint_gaps(env) -> np.ndarray:
    """How far apart the two points of each joint are (m; the constraints keep them together)."""
    half = [PITCH / 2, 0.0, 0.0]
    return np.array([np.linalg.norm(env.pose(i).multiply(half) - env.pose(i + 1).multiply([-h for h in half]))
                     for i in range(LINKS - 1)])


def test_rope_spawns_joined_on_the_table_clear_of_the_square(rope):
    env = rope.unwrapped
    for seed in (0, 5):
        _, info = rope.reset(seed=seed)
        assert info["task_reward"] == 0.0
        p = _beads(env)
        assert _joint_gaps(env).max() < 5e-4  # the joints hold
        assert p[:, 2] == pytest.approx(BEAD_RADIUS, abs=2e-3)  # resting on the table
        assert np.all((p[:, :2] >= spec.BOUNDS[:2, 0]) & (p[:, :2] <= spec.BOUNDS[:2, 1]))
        c = env.fixture_pose(0).translation()[:2]
        assert np.linalg.norm(p[:, :2] - c, axis=1).min() > SIDE / np.sqrt(2)


def test_targets_span_the_open_side_and_either_end_may_go_to_either_corner(rope):
    rope.reset(seed=2)
    env = rope.unwrapped
    g = env.targets()
    X_WS = env.fixture_pose(0)
    corners = [X_WS.multiply([s * SIDE / 2, SIDE / 2, 0.0])[:2] for s in (-1, 1)]
    assert g[0] == pytest.approx(corners[0]) and g[-1] == pytest.approx(corners[1])
    (stage,) = env.stages()
    normal = X_WS.rotation().col(1)[:2]
    for order in (g, g[::-1]):  # bead 0 at either corner
        for i, xy in enumerate(order):
            # beads 0-4 off by more than the tolerance, across the side; the rest within it
            off = (POS_EPS + 0.005 if i < 5 else POS_EPS - 0.005) * normal
            env.set_pose(i, planar(*(xy + off), BEAD_RADIUS, 0.0))
        assert stage.fraction() == pytest.approx((LINKS - 5) / LINKS)


def test_an_oracle_step_carries_the_farthest_bead_and_the_rope_follows(rope):
    rope.reset(seed=0)
    env = rope.unwrapped
    before = _beads(env)
    action = env.oracle()
    picked = int(np.argmin(np.linalg.norm(before[:, :2] - spec.pixel_to_xy(*action["pick"][:2]), axis=1)))
    _, _, _, _, info = rope.step(action)
    assert info["pick_status"] == "done" and info["place_status"] == "done" and info["picked"] == f"bead_{picked}"
    after = _beads(env)
    assert np.linalg.norm(after[picked, :2] - spec.pixel_to_xy(*action["place"][:2])) < POS_EPS
    assert _joint_gaps(env).max() < 1e-3
    assert env._held() is None and not any(env.station.plant.GetConstraintActiveStatus(env._plant_context(), c)
                                           for c in env._holds)  # the hold ends with the seal

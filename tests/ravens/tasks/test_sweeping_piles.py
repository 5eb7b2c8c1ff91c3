"""sweeping-piles: the spatula cell, the pile's spawn off the zone, the reward on hand-placed
blocks and one oracle push (real Drake cell, rendered cameras)."""

import numpy as np
import pytest

from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens.env import planar
from drake_manip.ravens.tasks.sweeping_piles import BLOCKS, PILE_SIZE, ZONE_SIZE


def _block_xy(env) -> np.ndarray:
    return np.array([env.pose(i).translation()[:2] for i in range(BLOCKS)])


def test_the_cell_holds_a_spatula_with_a_blade(sweep):
    env = sweep.unwrapped
    station = env.station
    assert station.scenario.end_effector.type == "spatula" and station.tool_frame.name() == "tcp"
    body = station.plant.GetBodyByName("spatula", station.end_effector)
    assert len(station.plant.GetCollisionGeometriesForBody(body)) == 1  # the blade
    assert station.sleeper is not None  # resting blocks sleep
    assert not station.plant.GetCollisionGeometriesForBody(env._fixtures[0])  # the zone is only drawn


def test_blocks_spawn_in_a_pile_off_the_zone(sweep):
    env = sweep.unwrapped
    for seed in (0, 5):
        _, info = sweep.reset(seed=seed)
        assert info["task_reward"] == 0.0
        xy = _block_xy(env)
        assert all(env.in_play(i) for i in range(BLOCKS))
        assert np.all((xy >= spec.BOUNDS[:2, 0]) & (xy <= spec.BOUNDS[:2, 1]))
        assert np.all(np.ptp(xy, axis=0) <= PILE_SIZE + 0.03)  # scattered over the pile's square, settled
        assert not env.inside().any()


def test_reward_is_the_fraction_of_blocks_inside_the_zone(sweep):
    sweep.reset(seed=2)
    env = sweep.unwrapped
    (stage,) = env.stages()
    X_WZ = env.fixture_pose(0)
    half = np.array(ZONE_SIZE) / 2
    inside = [(-0.8, -0.8), (0.8, 0.8), (0.0, 0.0), (0.8, -0.3)]
    outside = [(1.1, 0.0), (0.0, -1.2)]  # just beyond an edge, in the zone's frame
    for i, (u, v) in enumerate(inside + outside):
        p_WB = X_WZ.multiply([u * half[0], v * half[1], 0.006])
        env.set_pose(i, planar(*p_WB, 0.0))
    assert env.inside()[:len(inside)].all() and not env.inside()[len(inside):].any()
    assert stage.fraction() == pytest.approx(len(inside) / BLOCKS)


def test_an_oracle_push_sweeps_blocks_into_the_zone(sweep):
    sweep.reset(seed=0)
    env = sweep.unwrapped
    action = env.oracle()
    c = env.fixture_pose(0).translation()[:2]
    start, end = (spec.pixel_to_xy(*action[k][:2]) for k in ("pick", "place"))
    assert np.linalg.norm(end - c) < np.linalg.norm(start - c)  # towards the zone's centre
    _, reward, _, _, info = sweep.step(action)
    assert info["push_status"] == "done" and reward > 0.0 and info["task_reward"] == pytest.approx(reward)

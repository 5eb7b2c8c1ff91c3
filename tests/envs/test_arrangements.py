"""The 11 challenging arrangements: the case files hold the dissertation's object counts, and every
case settles where it was authored, with nothing sunk into another block or thrown away."""

import numpy as np
import pytest

from drake_manip.envs import ChallengingArrangements
from drake_manip.envs.arrangements import NUM_CASES, load_case

COUNTS = (4, 5, 3, 5, 5, 6, 3, 6, 6, 5, 4)


def test_case_files_hold_the_dissertation_object_counts():
    assert tuple(len(load_case(case)) for case in range(1, NUM_CASES + 1)) == COUNTS


def test_a_case_number_outside_1_to_11_is_rejected():
    with pytest.raises(ValueError, match="case must be 1..11"):
        load_case(12)


@pytest.mark.parametrize("case", range(1, NUM_CASES + 1))
def test_case_settles_where_it_was_authored(case):
    env = ChallengingArrangements(case)
    _, info = env.reset(seed=0)
    assert info["objects_total"] == info["objects_in_workspace"] == COUNTS[case - 1]
    for block, i in enumerate(env.assignment):
        p_WO = np.array(info["object_positions"][env.station.objects[i].name])
        p_authored = env.authored_pose(block).translation()
        assert np.linalg.norm(p_WO[:2] - p_authored[:2]) < 0.02, env.layout[block]
        assert abs(p_WO[2] - p_authored[2]) < 0.01, env.layout[block]
    query = env.station.diagram.GetOutputPort("query_object").Eval(env.simulator.get_context())
    assert max((pair.depth for pair in query.ComputePointPairPenetration()), default=0.0) < 0.004
    env.close()


def _settled_positions(env, seed: int) -> np.ndarray:
    _, info = env.reset(seed=seed)
    return np.array([info["object_positions"][env.station.objects[i].name] for i in env.assignment])


def test_each_seed_jitters_the_layout_and_zero_jitter_repeats_it():
    jittered, exact = ChallengingArrangements(1), ChallengingArrangements(1, jitter=(0.0, 0.0))
    a, b = _settled_positions(jittered, 0), _settled_positions(jittered, 1)
    assert 1e-4 < np.abs(a[:, :2] - b[:, :2]).max() < 0.005
    np.testing.assert_array_equal(a, _settled_positions(jittered, 0))
    np.testing.assert_allclose(_settled_positions(exact, 0), _settled_positions(exact, 1), atol=1e-9)
    jittered.close(), exact.close()

"""gymnasium's check_env on every built Ravens task (real Drake cells, three rendered cameras), the
observation against the true scene, and action checking."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from drake_manip.ravens import TASKS, env_id
from drake_manip.ravens import heightmap_spec as spec


@pytest.mark.slow
@pytest.mark.parametrize("task", list(TASKS))
def test_task_passes_gymnasium_check_env(task):
    env = gymnasium.make(env_id(task))
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.unwrapped.step(env.action_space.sample())
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_heightmap_shows_the_block_where_it_is(insertion):
    obs, info = insertion.reset(seed=3)
    assert obs["color"].shape == (320, 160, 3) and obs["color"].dtype == np.uint8
    assert obs["height"].shape == (320, 160) and obs["height"].dtype == np.float32
    X_WO = insertion.unwrapped.pose(0)
    r, c = spec.pixel_index(*spec.xy_to_pixel(X_WO.multiply([-0.02, -0.02, 0.0])[:2]))
    assert obs["height"][r, c] == pytest.approx(0.04, abs=0.003)  # the L-shaped block's top
    assert np.mean(obs["height"] < 0.003) > 0.8  # most of the workspace is bare table (rendered depth: ~1 mm)
    assert np.mean(~obs["color"].any(axis=-1)) < 0.01  # three cameras leave few pixels unseen
    assert info["task_reward"] == 0.0 and not info["success"]


def test_bad_actions_are_refused_by_name(insertion):
    insertion.reset(seed=0)
    env = insertion.unwrapped
    with pytest.raises(ValueError, match="keys 'pick' and 'place'"):
        env.step({"pick": [1, 2, 0]})
    with pytest.raises(ValueError, match=r"action\['place'\] pixel .* outside the 320x160"):
        env.step({"pick": [1, 2, 0], "place": [400, 2, 0]})
    with pytest.raises(ValueError, match=r"action\['pick'\] must be 3 finite numbers"):
        env.step({"pick": [np.nan, 2, 0], "place": [4, 2, 0]})
    with pytest.raises(ValueError, match="unknown Ravens task 'sorting'"):
        env_id("sorting")

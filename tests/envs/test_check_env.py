"""gymnasium's own API checker, run unmodified on a real ClutterRemoval diagram (two blocks).

Made through the registry so that check_env also renders and closes fresh copies from the spec.
"""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_manip.envs  # noqa: F401  (registers the environments)


def test_clutter_removal_passes_gymnasium_check_env():
    env = gymnasium.make("drake_manip/ClutterRemoval-v0", num_objects=2)
    with pytest.raises(gymnasium.error.ResetNeeded, match="never reset"):  # the unwrapped env checks it too
        env.unwrapped.step(np.zeros(4, np.int64))
    check_env(env.unwrapped)
    env.close()

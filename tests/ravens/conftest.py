"""Shared fixtures of the Ravens tests."""

import gymnasium
import pytest

from drake_manip.ravens import env_id


def module_env(task: str, **kwargs):
    """A module-scoped fixture: `gymnasium.make` of the Ravens task (keywords to its constructor),
    built once for the test module and closed after it."""

    @pytest.fixture(scope="module")
    def fixture():
        env = gymnasium.make(env_id(task), **kwargs)
        yield env
        env.close()

    return fixture


insertion = module_env("block-insertion")
packing = module_env("packing-boxes")
pallet_env = module_env("palletizing-boxes", layers=2)
kits = module_env("assembling-kits")
sweep = module_env("sweeping-piles")
rope = module_env("manipulating-rope")

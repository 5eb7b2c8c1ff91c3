"""The scripted oracle of every built task reaches the full task reward on a few seeds, and the
step rewards add up to the running total (real Drake cells, the oracle's own actions)."""

import gymnasium
import pytest

from drake_manip.ravens import env_id

SEEDS = {"place-red-in-green": (0, 1, 2), "block-insertion": (0, 1, 2), "align-box-corner": (0, 1, 2),
         "stack-block-pyramid": (0, 1), "towers-of-hanoi": (0, 1), "packing-boxes": (0, 1),
         "assembling-kits": (0, 1, 2, 3, 4), "manipulating-rope": (1001, 1003)}
# palletizing-boxes' 18 boxes take over a minute and a half: tests/ravens/tasks/test_palletizing_boxes.py
# runs its oracle on two layers. manipulating-rope's oracle fails some seeds (docs/ravens.md): two
# it reaches the full reward on, in 5 and 2 steps.
CASES = [(task, seed) for task, seeds in SEEDS.items() for seed in seeds]


@pytest.fixture(scope="module")
def envs():
    """One env per task, built on first use and shared by that task's seeds."""
    made = {}
    yield lambda task: made.setdefault(task, gymnasium.make(env_id(task)))
    for env in made.values():
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("task", "seed"), CASES, ids=[f"{t}-{s}" for t, s in CASES])
def test_oracle_reaches_full_reward(envs, task, seed):
    env = envs(task)
    env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(env.unwrapped.oracle())
        total += reward
        done = terminated or truncated
    assert info["success"] and terminated, f"{task} seed {seed}: task reward {info['task_reward']}"
    assert total == pytest.approx(info["task_reward"]) and info["task_reward"] == pytest.approx(1.0, abs=0.01)
    assert info["steps"] <= env.unwrapped.max_steps

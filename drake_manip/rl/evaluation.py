"""RoManNet's test protocol (dissertation, chapter 6) as one run per key, for `drake_manip.parallel`.

A test run is a pure function of its settings and key (case, run): it builds its own env, loads
the weights afresh (no learning carries over between runs) and acts greedily from the scene of
`episode_seed(seed, run, EVAL_STREAM)`, with frozen weights or, with `online_learning`, learning
from its own steps as the public code's test mode (see `run_greedy_episode`): on our 10-block
test it lifted pick success, on the 30-block one it ended every run in failed attempts.
So runs spread over processes or Ray workers give the sequential results, run for run.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import torch

from drake_manip.evaluation.rl_metrics import EpisodeLog
from drake_manip.models.romannet import load_romannet
from drake_manip.models.weights import read_safetensors
from drake_manip.rl.agent import Agent
from drake_manip.rl.training import (
    REWARDS, EVAL_STREAM, episode_seed, make_task_env, reward_spread, run_greedy_episode,
)


@dc.dataclass(frozen=True)
class EvalSettings:
    """What every test run of an evaluation shares: small and picklable, so any worker rebuilds
    the same env from it. `weights` must exist at this path wherever the run executes."""

    weights: Path
    task: str
    num_objects: int
    object_set: str | None
    goal_height: int
    max_actions: int | None
    seed: int
    threads: int = 1
    device: str | None = None
    online_learning: bool = False
    avoid_repeats: bool = False
    candidate_inset: float | None = None
    align_picks: bool | None = None
    perturb: float = 0.0  # drop poses moved by up to this much (m, rad): PrimitiveEnv's `perturb`
    objects_dir: str | None = None  # a folder of meshes replacing object_set (clutter, suction)


def run_test(settings: EvalSettings, key: tuple[int | None, int]) -> EpisodeLog:
    """Test run `key[1]` of arrangements case `key[0]` (None for the other tasks)."""
    case, run = key
    torch.set_num_threads(settings.threads)  # in every process alike: the greedy argmax must not depend on it
    env = make_task_env(settings.task, num_objects=settings.num_objects, object_set=settings.object_set,
                        objects_dir=settings.objects_dir,
                        case=case or 1, goal_height=settings.goal_height, max_actions=settings.max_actions,
                        object_seed=settings.seed, candidate_inset=settings.candidate_inset,
                        align_picks=settings.align_picks, perturb=settings.perturb)
    try:
        reward = training_reward(settings.weights)
        agent = Agent(load_romannet(settings.weights, settings.device), settings.device, spread=reward_spread(reward))
        return run_greedy_episode(env, agent, settings.task, episode_seed(settings.seed, run, EVAL_STREAM),
                                  learn_reward=reward if settings.online_learning else None,
                                  avoid_repeats=settings.avoid_repeats)
    finally:
        env.close()


def training_reward(weights: Path) -> str:
    """The reward the weights were trained with (their metadata; TPG when it does not say), which
    online learning at test time keeps using."""
    reward = read_safetensors(weights)[0].get("reward", "tpg")
    if reward not in REWARDS:
        raise ValueError(f"{weights}: metadata reward is {reward!r}, expected one of {', '.join(REWARDS)}")
    return reward

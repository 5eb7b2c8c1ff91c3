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

import numpy as np
import torch

from drake_manip.envs import PrimitiveEnv
from drake_manip.models.romannet import PRIMITIVES, load_romannet
from drake_manip.models.weights import read_safetensors
from drake_manip.rl.acting import act_and_step, next_prev_q, progress_reference, reward_spread, step_reward, step_transition
from drake_manip.rl.agent import Agent
from drake_manip.rl.candidates import REPEAT_RADIUS, env_candidates, failed_action_mask
from drake_manip.rl.config import REWARDS
from drake_manip.rl.metrics import SIMULATION_FAILED, EpisodeLog
from drake_manip.rl.replay import RankBasedReplay
from drake_manip.rl.task_envs import EVAL_STREAM, episode_ideal, episode_seed, make_task_env


def run_greedy_episode(env: PrimitiveEnv, agent: Agent, task: str, seed: int, *,
                       learn_reward: str | None = None, avoid_repeats: bool = False) -> EpisodeLog:
    """One test run: reset with `seed`, act greedily until the episode ends, log every step. A step
    whose simulation fails (e.g. a non-finite contact solve) ends the run as SIMULATION_FAILED:
    not completed, and counted apart by `summarize`.

    With `learn_reward` (one of REWARDS) the agent also learns online, as the public code's test
    mode does: after every step one SGD step on that step's transition alone (no replay), so a pick
    that failed on an unchanged scene is not repeated until the run gives up. The caller resets the
    weights between runs.

    With `avoid_repeats`, a failed step that left the heightmap unchanged is not tried again
    (its primitive within REPEAT_RADIUS cells of its pixel) until the heightmap changes: frozen
    weights on an unchanged scene choose the same action, which otherwise repeats until the run
    gives up, as the grasping protocols' `untried` does for GR-ConvNet."""
    obs, info = env.reset(seed=seed)
    failed: list[tuple[int, int, int]] = []
    log = EpisodeLog(episode_ideal(task, env, info))
    buffer = RankBasedReplay(1, shape=env.obs_workspace.shape, with_prev_q=agent.model.pac) if learn_reward else None
    rng = np.random.default_rng(seed)  # the one-transition buffer's draw
    prev_q, done = None, False
    while not done:
        try:
            exclude = failed_action_mask(obs["depth"].shape, failed, REPEAT_RADIUS) if failed else None
            action, next_obs, terminated, truncated, next_info = act_and_step(env, agent, obs, info, prev_q,
                                                                              exclude=exclude)
        except RuntimeError as error:
            log.done_reason, log.error = SIMULATION_FAILED, str(error)
            break
        if buffer is not None:
            reward = step_reward(learn_reward, next_info, progress_reference(info))
            buffer.add(step_transition(agent, obs, prev_q, action, next_info, reward, next_obs, terminated,
                                       env_candidates(env, next_obs, next_info)))
            agent.learn(buffer.sample(1, rng))
        if avoid_repeats:
            unchanged_failure = not (next_info["success"] or next_info["heightmap_changed"])
            failed = failed + [(PRIMITIVES.index(action.primitive), action.row, action.col)] if unchanged_failure else []
        prev_q, obs, info = next_prev_q(agent, action), next_obs, next_info
        log.record(info["primitive"], info["success"], info["done_reason"], info["objects_ejected"], info["recoveries"],
                   info.get("objects_outside_bins"))
        done = terminated or truncated
    return log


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

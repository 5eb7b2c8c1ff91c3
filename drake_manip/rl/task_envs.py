"""The task envs of training and testing: `gymnasium.make` of a task with its settings, the env of a
training config, each episode's seed and its ideal action count."""

from __future__ import annotations

import gymnasium
import numpy as np

from drake_manip.envs import TASK_IDS, PrimitiveEnv
from drake_manip.rl.config import TASKS, TrainConfig
from drake_manip.rl.metrics import ideal_actions


#: Seed streams of :func:`episode_seed`, so test scenes differ from training scenes.
TRAIN_STREAM, EVAL_STREAM = 0, 1


def make_task_env(task: str, *, num_objects: int = 10, object_set: str | None = None, case: int = 1,
                  goal_height: int = 4, max_actions: int | None = None, object_seed: int = 0,
                  candidate_inset: float | None = None, align_picks: bool | None = None,
                  perturb: float = 0.0, objects_dir: str | None = None) -> PrimitiveEnv:
    """`gymnasium.make` of a task's registered env (:data:`TASK_IDS`), the settings passed as that
    env's keywords (None keeps the env's `candidate_inset` / `align_picks`; `perturb` moves the drop
    poses, :class:`PrimitiveEnv`; `objects_dir` a folder of meshes for clutter or suction); unwrapped,
    because training and evaluation read the env's attributes."""
    if task not in TASK_IDS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    if align_picks and task != "stacking":
        raise ValueError(f"align_picks is a stacking setting, not one of task {task!r}")
    kwargs = {"max_actions": max_actions, "candidate_inset": candidate_inset, "perturb": perturb}
    if task in ("clutter", "suction"):
        kwargs |= {"num_objects": num_objects, "object_seed": object_seed}
        if object_set is not None:
            kwargs["object_set"] = object_set
        if objects_dir is not None:
            kwargs["objects_dir"] = objects_dir
    elif task == "arrangements":
        kwargs["case"] = case
    else:
        kwargs |= {"goal_height": goal_height, "num_cubes": num_objects, "align_picks": align_picks}
    return gymnasium.make(TASK_IDS[task], disable_env_checker=True, **kwargs).unwrapped


def config_env(config: TrainConfig) -> PrimitiveEnv:
    """The env a training run steps: the task and sizes of `config`, objects seeded by its seed."""
    return make_task_env(config.task, num_objects=config.num_objects, object_set=config.object_set,
                         objects_dir=config.objects_dir, case=config.case, goal_height=config.goal_height,
                         max_actions=config.max_actions, object_seed=config.seed,
                         candidate_inset=config.candidate_inset, align_picks=config.align_picks)


def episode_ideal(task: str, env: PrimitiveEnv, reset_info: dict) -> int:
    """Ideal action count of the episode that `env.reset` just started."""
    return ideal_actions(task, objects=reset_info["objects_total"], goal_height=getattr(env, "goal_height", 0),
                         transfers=getattr(env, "transfers", 1))


def episode_seed(seed: int, index: int, stream: int = TRAIN_STREAM) -> int:
    """The env seed of episode `index` of a run seeded `seed` (independent per stream)."""
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])

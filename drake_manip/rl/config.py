"""What defines a RoManNet training run: :class:`TrainConfig`, its choices, and the fields a stored
or resumed run fills in or may change."""

from __future__ import annotations

import dataclasses as dc
from typing import Mapping

from drake_manip.envs import TASK_IDS


TASKS = tuple(TASK_IDS)
REWARDS = ("base", "tp", "tpg")
EXPLORATIONS = ("egreedy", "lae")
NETWORKS = ("romannet", "pac")
ANGLE_HEADS = ("regression", "bins")
BOOTSTRAPS = ("candidates", "all")
#: The TrainConfig fields that set up each task's env (recorded in model cards).
TASK_SETTINGS = {"clutter": ("num_objects", "object_set", "objects_dir"), "arrangements": ("case",),
                 "stacking": ("goal_height", "num_objects"),
                 "suction": ("num_objects", "object_set", "objects_dir")}


@dc.dataclass
class TrainConfig:
    """What defines a training run (stored in its checkpoint; a resumed run keeps it).

    ``num_objects`` is the clutter objects / stacking cubes / suction items (arrangements: set by
    ``case``); ``object_set`` None keeps the env's default, ``objects_dir`` a folder of meshes replaces
    it (clutter, suction); ``max_actions`` None the env's cap;
    ``angle_exploration`` the probability of a drawn θ on a greedy action (:mod:`drake_manip.rl.acting`);
    ``angle_head`` "regression" (the dissertation's angle map) or "bins" (a Q map per angle bin);
    ``bootstrap`` the actions of s_t+1 whose max Q the target takes: "candidates" (those
    :func:`candidate_mask` allows there) or "all" (every action of the three maps, as runs saved before
    1569c47 did); ``candidate_inset`` (m) None keeps the env's (:attr:`PrimitiveEnv.candidate_inset`);
    ``align_picks`` None keeps stacking's (:attr:`BlockStacking.align_picks`).
    """

    task: str = "clutter"
    reward: str = "tpg"
    exploration: str = "lae"
    network: str = "romannet"
    seed: int = 0
    num_objects: int = 10
    object_set: str | None = None
    objects_dir: str | None = None
    case: int = 1
    goal_height: int = 4
    max_actions: int | None = None
    channels: int = 16
    blocks: int = 2
    batch_size: int = 4
    replay_capacity: int = 2500
    curve_window: int = 50
    angle_exploration: float = 0.25
    angle_head: str = "regression"
    bootstrap: str = "candidates"
    candidate_inset: float | None = None
    align_picks: bool | None = None

    def __post_init__(self) -> None:
        for name, allowed in (("task", TASKS), ("reward", REWARDS), ("exploration", EXPLORATIONS), ("network", NETWORKS),
                              ("angle_head", ANGLE_HEADS), ("bootstrap", BOOTSTRAPS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if min(self.batch_size, self.replay_capacity, self.curve_window, self.num_objects) < 1:
            raise ValueError("batch_size, replay_capacity, curve_window and num_objects must be positive")
        if not 0 <= self.angle_exploration <= 1:
            raise ValueError(f"angle_exploration must be in [0, 1], got {self.angle_exploration}")
        if self.align_picks and self.task != "stacking":
            raise ValueError(f"align_picks is a stacking setting, not one of task {self.task!r}")
        if self.objects_dir is not None and self.task not in ("clutter", "suction"):
            raise ValueError(f"objects_dir is a clutter or suction setting, not one of task {self.task!r}")


#: Values of TrainConfig fields added after runs were saved without them: what those runs used.
LEGACY_CONFIG = {"angle_exploration": 0.0, "angle_head": "regression", "bootstrap": "all", "align_picks": False}


#: TrainConfig fields a resumed run may change: they narrow the actions the actor chooses among
#: and the targets bootstrap over, or how a pick is turned, not the learner or the task.
RESUME_OVERRIDES = ("candidate_inset", "align_picks")


def stored_config(config: Mapping[str, object]) -> TrainConfig:
    """The TrainConfig of a checkpoint's ``config``, with :data:`LEGACY_CONFIG` for fields it predates."""
    return TrainConfig(**{**LEGACY_CONFIG, **config})

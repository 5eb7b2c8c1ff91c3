"""RoManNet's training loop (dissertation, chapter 6) over the task envs, with checkpoints that resume exactly.

One iteration is one primitive in the env and one SGD step: choose an action (the explorer's draw,
else the greedy argmax), execute it, compute the reward, store the transition, sample a batch from
the rank-based replay (importance weights with its fixed β), learn, write the batch's |TD errors|
back as priorities, and step the explorer with the TD loss (LAE follows it; ε-greedy decays).
The two halves are apart: an :class:`Actor` chooses, executes and rewards an action and reports it
as an :class:`Experience`; :meth:`Trainer.learn` does the rest. The trainer steps its own actor,
or learns from actors in other processes (:mod:`drake_manip.rl.actors`), one iteration per
experience received.

Actions are chosen among candidates (:func:`candidate_mask`), greedy and explored alike: holding
an object, only a place (on an occupied heightmap cell where the env's `place_on_objects` says a
place is useful only on an object, as in stacking); otherwise a pick on an occupied heightmap
cell (at least the env's `candidate_inset` inside an object, for stacking) or a push starting on
free table 2–6 cm from an object (the push starts at the cell's
surface and sweeps 10 cm, so it can only move something it starts beside). The net's θ becomes the env's angle bin with
:func:`~drake_manip.models.romannet.angle_bin`; the executed (binned) θ is what is stored and
learnt. ``angle_head`` "bins" trains nets with a Q map per env angle bin instead of an angle head
(:mod:`drake_manip.models.romannet`). Besides the explorer's
draws, a greedy action's θ is drawn uniformly with probability ``angle_exploration``: the angle
head learns only from rewarded angles, and without these draws (and LAE's rate near 2 %) a
clutter run picked every object at one angle.

Rewards (``reward``): ``base`` R = X; ``tp`` R_tp = W(Φ)·X·P; ``tpg`` R_tp spread over the Q label
by the TPG kernel (``tp`` and ``base`` label the action pixel alone). P before an action is the
previous step's progress, or 0 after a sub-task switch (suction: the bins swapped), where the new
sub-task's progress starts. A transition is ``done`` only when the task finished: an episode cut
short (10 failures in a row, the action cap) still has a future, so its targets bootstrap.

Checkpoints (every ``checkpoint_every`` iterations and at the end, all atomic) in ``out``:
``checkpoint.safetensors`` (config, iteration, episode counter, model and optimiser, explorer,
numpy Generator and torch RNG states, per-iteration history, finished episodes, the name of the
replay file), ``replay-NNNNNN.npz`` (the buffer, written before the checkpoint that names it; older
ones are deleted after), ``romannet.safetensors`` with its model card ``romannet.md``,
``learning_curve.csv`` / ``.png``, and TensorBoard events in ``tensorboard/``; with ``keep_every``
a copy of the weights and card every that many iterations (``romannet_itNNNNNN.safetensors``), so
checkpoints along the run can be tested. A killed run
resumed with :meth:`Trainer.resume` continues from the last checkpoint's iteration with its exact
learner and RNG state, having lost at most one interval; the env cannot be restored mid-episode,
so a resumed run starts a new episode (the next of the seeded sequence) and the interrupted one is
left out of the episode statistics. A step whose simulation fails (Drake raises) is handled alike:
dropped, its episode abandoned, the failure recorded (``sim_failures``).
"""

from __future__ import annotations

import csv
import dataclasses as dc
import math
import os
import shlex
import sys
from pathlib import Path
from typing import Iterator, Mapping

import gymnasium
import numpy as np
import torch
from scipy import ndimage

from drake_manip.checkpoint import load_checkpoint, save_checkpoint
from drake_manip.envs import TASK_IDS, PrimitiveEnv
from drake_manip.envs.base import FREE_HEIGHT
from drake_manip.evaluation.rl_metrics import SIMULATION_FAILED, EpisodeLog, ideal_actions, learning_curve, summarize
from drake_manip.models.romannet import PRIMITIVES, RoManNet, angle_bin, save_romannet
from drake_manip.rl.agent import Action, Agent
from drake_manip.rl.exploration import EpsilonGreedy, LossAdjustedExploration
from drake_manip.rl.replay import RankBasedReplay, Transition
from drake_manip.rl.reward import GaussianSpread, Outcome, baseline_reward, tpg_reward

TASKS = tuple(TASK_IDS)
REWARDS = ("base", "tp", "tpg")
EXPLORATIONS = ("egreedy", "lae")
NETWORKS = ("romannet", "pac")
ANGLE_HEADS = ("regression", "bins")
BOOTSTRAPS = ("candidates", "all")

CHECKPOINT = "checkpoint.safetensors"
WEIGHTS = "romannet.safetensors"
CURVE_CSV = "learning_curve.csv"
CURVE_PNG = "learning_curve.png"
#: Push candidates start on free table this far (m) from the nearest occupied cell.
PUSH_MIN_CLEARANCE = 0.02
PUSH_REACH = 0.06
#: Heightmap cells (1 cm at 2 mm a cell) around a failed action that `avoid_repeats` leaves out.
REPEAT_RADIUS = 5
#: The TrainConfig fields that set up each task's env (recorded in model cards).
TASK_SETTINGS = {"clutter": ("num_objects", "object_set", "objects_dir"), "arrangements": ("case",),
                 "stacking": ("goal_height", "num_objects"), "suction": ("num_objects", "object_set", "objects_dir")}
#: Simulation failures in a row (no completed iteration between them) that stop a run.
MAX_SIM_FAILURES = 3
#: Seed streams of :func:`episode_seed`, so test scenes differ from training scenes.
TRAIN_STREAM, EVAL_STREAM = 0, 1


@dc.dataclass
class TrainConfig:
    """What defines a training run (stored in its checkpoint; a resumed run keeps it).

    ``num_objects`` is the clutter objects / stacking cubes / suction items (arrangements: set by
    ``case``); ``object_set`` None keeps the env's default, ``objects_dir`` a folder of meshes replaces it; ``max_actions`` None the env's cap;
    ``angle_exploration`` the probability of a drawn θ on a greedy action (module docstring);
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


def make_task_env(task: str, *, num_objects: int = 10, object_set: str | None = None, case: int = 1,
                  goal_height: int = 4, max_actions: int | None = None, object_seed: int = 0,
                  candidate_inset: float | None = None, align_picks: bool | None = None,
                  perturb: float = 0.0, objects_dir: str | None = None) -> PrimitiveEnv:
    """`gymnasium.make` of a task's registered env (:data:`TASK_IDS`), the settings passed as that
    env's keywords (None keeps the env's `candidate_inset` / `align_picks`; `perturb` moves the drop
    poses, :class:`PrimitiveEnv`; `objects_dir` a folder of meshes for clutter or suction); unwrapped, because training and evaluation read the env's attributes."""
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


def episode_ideal(task: str, env: PrimitiveEnv, reset_info: dict) -> int:
    """Ideal action count of the episode that `env.reset` just started."""
    return ideal_actions(task, objects=reset_info["objects_total"], goal_height=getattr(env, "goal_height", 0),
                         transfers=getattr(env, "transfers", 1))


def episode_seed(seed: int, index: int, stream: int = TRAIN_STREAM) -> int:
    """The env seed of episode `index` of a run seeded `seed` (independent per stream)."""
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


def candidate_mask(depth: np.ndarray, holding: bool, resolution: float, place_on_objects: bool = False,
                   inset: float = 0.0) -> np.ndarray:
    """3×H×W bool (PRIMITIVES order) of the actions worth considering (module docstring).

    With nothing visible, push and pick may go anywhere (the env skips them as failed attempts),
    and so may a place that should go on an object. `inset` (m) keeps picks, and places on
    objects, that far inside the occupied area, where any cell is (else on the occupied area).
    """
    mask = np.zeros((len(PRIMITIVES), *depth.shape), bool)
    occupied = depth > FREE_HEIGHT
    target = occupied
    if inset > 0:
        inside = ndimage.distance_transform_edt(occupied) * resolution >= inset
        target = inside if inside.any() else occupied
    if holding:
        mask[PRIMITIVES.index("place")] = target if place_on_objects and occupied.any() else True
        return mask
    if not occupied.any():
        mask[[PRIMITIVES.index("push"), PRIMITIVES.index("pick")]] = True
        return mask
    clearance = ndimage.distance_transform_edt(~occupied) * resolution
    mask[PRIMITIVES.index("push")] = (clearance >= PUSH_MIN_CLEARANCE) & (clearance <= PUSH_REACH)
    mask[PRIMITIVES.index("pick")] = target
    return mask


def env_candidates(env: PrimitiveEnv, obs: dict, info: dict) -> np.ndarray:
    """:func:`candidate_mask` of an observation of `env` and the info that came with it."""
    return candidate_mask(obs["depth"], bool(info["objects_held"]), env.obs_workspace.resolution, env.place_on_objects,
                          env.candidate_inset)


def failed_action_mask(shape: tuple[int, int], failed: list[tuple[int, int, int]], radius: int) -> np.ndarray:
    """3×H×W bool (PRIMITIVES order): True within `radius` cells of each failed (primitive index,
    row, col), the actions a greedy test run with `avoid_repeats` leaves out."""
    mask = np.zeros((len(PRIMITIVES), *shape), bool)
    rows, cols = np.ogrid[:shape[0], :shape[1]]
    for primitive, row, col in failed:
        mask[primitive] |= (rows - row) ** 2 + (cols - col) ** 2 <= radius ** 2
    return mask


def step_reward(kind: str, info: dict, progress_before: float) -> float:
    """The reward of the step that returned `info` (kinds in :data:`REWARDS`); a progress reversal
    earns nothing under the task-progress rewards."""
    outcome = Outcome(info["primitive"], info["success"], progress_before, info["progress"])
    if kind == "base":
        return baseline_reward(outcome)
    return 0.0 if info["progress_reversal"] else tpg_reward(outcome)


def progress_reference(info: dict) -> float:
    """Progress the next step's reward compares against: 0 when a new sub-task began (bins swapped)."""
    return 0.0 if info.get("bins_swapped") else float(info["progress"])


def act_and_step(env: PrimitiveEnv, agent: Agent, obs: dict, info: dict, prev_q: np.ndarray | None = None,
                 explorer=None, rng: np.random.Generator | None = None, angle_rate: float = 0.0,
                 exclude: np.ndarray | None = None):
    """Choose an action among the candidates of (`obs`, `info`) and execute it in `env`
    (`explorer`, `rng` and `angle_rate` as for :meth:`Agent.act`); `exclude` (3×H×W bool) takes
    candidates out, unless it would leave none.

    Returns (the agent's :class:`Action`, next observation, terminated, truncated, next info).
    """
    mask = env_candidates(env, obs, info)
    if exclude is not None and (mask & ~exclude).any():
        mask &= ~exclude
    action = agent.act((obs["color"], obs["depth"]), prev_q, explorer, rng, mask, angle_rate)
    env_action = [PRIMITIVES.index(action.primitive), action.row, action.col,
                  angle_bin(action.primitive, action.theta, env.n_angles)]
    next_obs, _, terminated, truncated, next_info = env.step(env_action)
    return action, next_obs, terminated, truncated, next_info


def next_prev_q(agent: Agent, action: Action) -> np.ndarray | None:
    """PAC-RoManNet's previous-action input for the next step (None for plain RoManNet)."""
    return action.q_map if agent.model.pac else None


def step_transition(agent: Agent, obs: dict, prev_q: np.ndarray | None, action: Action, info: dict, reward: float,
                    next_obs: dict, terminated: bool, next_candidates: np.ndarray | None = None) -> Transition:
    """The replay transition of one executed step: `info` is the step's, `prev_q` what PAC-RoManNet
    was fed with `obs` (zeros at an episode's start), `next_candidates` the actions its target may
    bootstrap over (None: all)."""
    if agent.model.pac and prev_q is None:
        prev_q = np.zeros(obs["depth"].shape, np.float32)
    return Transition(obs["color"], obs["depth"], action.primitive, action.row, action.col, info["theta"],
                      reward, next_obs["color"], next_obs["depth"], bool(terminated), prev_q, next_candidates)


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
        log.record(info["primitive"], info["success"], info["done_reason"], info["objects_ejected"], info["recoveries"])
        done = terminated or truncated
    return log


# ---- acting ----------------------------------------------------------------------------------
def config_env(config: TrainConfig) -> PrimitiveEnv:
    """The env a training run steps: the task and sizes of `config`, objects seeded by its seed."""
    return make_task_env(config.task, num_objects=config.num_objects, object_set=config.object_set,
                         objects_dir=config.objects_dir, case=config.case, goal_height=config.goal_height, max_actions=config.max_actions, object_seed=config.seed,
                         candidate_inset=config.candidate_inset, align_picks=config.align_picks)


def config_agent(config: TrainConfig, env: PrimitiveEnv, device: str | None = None) -> Agent:
    """A freshly initialised agent of `config`'s network and reward, sized to `env`'s heightmaps
    (its weights come from torch's global RNG)."""
    model = RoManNet(config.channels, pac=config.network == "pac", blocks=config.blocks,
                     input_size=env.obs_workspace.shape[0], angle_bins=env.n_angles if config.angle_head == "bins" else 0)
    return Agent(model, device, spread=reward_spread(config.reward))


def reward_spread(reward: str) -> GaussianSpread | None:
    """The Q labels' spread for a reward kind: the TPG Gaussian, or None (the action pixel only)."""
    return GaussianSpread() if reward == "tpg" else None


def config_explorer(config: TrainConfig) -> LossAdjustedExploration | EpsilonGreedy:
    """The exploration schedule of `config`, at its start."""
    return LossAdjustedExploration() if config.exploration == "lae" else EpsilonGreedy()


@dc.dataclass
class Experience:
    """One executed step as an actor reports it to the learner: the transition to store, and what
    the history keeps of acting (the explorer's rate when the action was chosen, the episode that
    this step finished, if any)."""

    transition: Transition
    success: bool
    exploration_rate: float
    explored: bool
    info: dict
    episode_finished: EpisodeLog | None


@dc.dataclass
class SimFailure:
    """A step whose simulation raised: dropped, with its episode abandoned (module docstring)."""

    episode: int
    message: str


class Actor:
    """The acting half of training: steps one env with the agent, explorer and numpy Generator it
    is given (it never changes the first two), one episode of the run's seeded sequence at a time,
    and reports every step as an :class:`Experience` (or :class:`SimFailure`) for a learner."""

    def __init__(self, config: TrainConfig, env: PrimitiveEnv, agent: Agent, explorer, rng: np.random.Generator):
        self.config, self.env, self.agent, self.explorer, self.rng = config, env, agent, explorer, rng
        self.episode_index: int | None = None
        self.abandon()

    @property
    def idle(self) -> bool:
        """True when no episode is running: the next :meth:`step` needs :meth:`start_episode`."""
        return self._obs is None

    def start_episode(self, index: int) -> None:
        """Reset the env to episode `index` of the run (seed :func:`episode_seed`)."""
        self._obs, self._info = self.env.reset(seed=episode_seed(self.config.seed, index))
        self.episode_index = index
        self._episode = EpisodeLog(episode_ideal(self.config.task, self.env, self._info))
        self._prev_q, self._progress = None, progress_reference(self._info)

    def abandon(self) -> None:
        """Drop the running episode (a resume, a failed simulation): the env state is not kept."""
        self._obs = self._info = self._episode = self._prev_q = None
        self._progress = 0.0

    def step(self) -> Experience | SimFailure:
        """Choose an action (the explorer's draw, else greedy), execute it, and return its
        transition and reward. Drake raising mid-primitive (seen: non-finite poses after the
        contact solve diverged) loses the env's state: the episode is abandoned, a SimFailure returned."""
        if self.idle:
            raise RuntimeError("no episode is running: call start_episode first")
        obs, prev_q = self._obs, self._prev_q
        rate = self.explorer.rate
        try:
            action, next_obs, terminated, truncated, info = act_and_step(
                self.env, self.agent, obs, self._info, prev_q, self.explorer, self.rng, self.config.angle_exploration)
        except RuntimeError as error:
            self.abandon()
            return SimFailure(self.episode_index, str(error))
        reward = step_reward(self.config.reward, info, self._progress)
        candidates = env_candidates(self.env, next_obs, info) if self.config.bootstrap == "candidates" else None
        transition = step_transition(self.agent, obs, prev_q, action, info, reward, next_obs, terminated, candidates)
        self._episode.record(info["primitive"], info["success"], info["done_reason"], info["objects_ejected"],
                             info["recoveries"])
        finished = self._episode if terminated or truncated else None
        if finished is not None:
            self.abandon()
        else:
            self._obs, self._info = next_obs, info
            self._prev_q, self._progress = next_prev_q(self.agent, action), progress_reference(info)
        return Experience(transition, bool(info["success"]), rate, action.explored, info, finished)


# ---- model cards ------------------------------------------------------------------------------
def _cell(value) -> str:
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def metrics_table(metrics: Mapping[str, Mapping[str, object]]) -> str:
    """A markdown table with a row per section of `metrics` and a column per metric name."""
    columns = list(dict.fromkeys(k for row in metrics.values() for k in row))
    lines = ["| | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(_cell(row.get(c, "")) for c in columns) + " |" for name, row in metrics.items()]
    return "\n".join(lines)


def card_path(weights: str | os.PathLike) -> Path:
    """The model card beside a weights file: same name, ``.md``."""
    return Path(weights).with_suffix(".md")


def write_model_card(weights: str | os.PathLike, *, command: str, environment: Mapping[str, object], seed: int,
                     iterations: int, metrics: Mapping[str, Mapping[str, object]], notes: str = "") -> Path:
    """Write the markdown model card of `weights`: how it was made (command, env, seed, iterations)
    and what was measured (`metrics`: section → metric → value). Returns the card's path."""
    path = card_path(weights)
    env_lines = "\n".join(f"- {k}: {v}" for k, v in environment.items())
    text = (f"# RoManNet weights `{Path(weights).name}`\n\n"
            f"Written with `drake_manip.models.romannet.save_romannet` (architecture in the file's metadata).\n\n"
            f"## Command\n\n```\n{command}\n```\n\n## Data / environment\n\n{env_lines}\n\n"
            f"## Training\n\n- seed: {seed}\n- iterations: {iterations}\n\n"
            f"## Metrics measured\n\n{metrics_table(metrics)}\n")
    if notes:
        text += f"\n{notes}\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def append_card_section(card: str | os.PathLike, title: str, command: str,
                        metrics: Mapping[str, Mapping[str, object]]) -> Path:
    """Add a section (e.g. an evaluation's results, with the command that produced them) to a card."""
    card = Path(card)
    with open(card, "a") as f:
        f.write(f"\n## {title}\n\n```\n{command}\n```\n\n{metrics_table(metrics)}\n")
    return card


def command_line() -> str:
    """This process's command line, shell-quoted, for model cards."""
    return shlex.join([Path(sys.executable).name, *sys.argv])


# ---- the trainer -----------------------------------------------------------------------------
class Trainer:
    """Trains a RoManNet on one task env; writes everything to `out` (module docstring). Its own
    :class:`Actor` (``actor``) shares its env, agent, explorer and Generator: stepped by
    :meth:`step` and :meth:`run`, unless :meth:`run` is fed by actors elsewhere.

    Seeds torch's global RNG with the config's seed (the nets' initial weights). `device` None uses
    CUDA when present; `threads` sets torch's CPU threads (1: on shared cores, thread contention
    costs more than it gives). `command` is recorded in the model card, after those of the run's
    earlier invocations when resumed.
    """

    HISTORY = ("primitive", "success", "reward", "loss", "td_loss", "exploration_rate", "explored", "completed_ideal")

    def __init__(self, config: TrainConfig, out: str | os.PathLike, *, device: str | None = None,
                 threads: int = 1, command: str | None = None):
        torch.set_num_threads(threads)
        torch.manual_seed(config.seed)
        self.config, self.out = config, Path(out)
        self.commands = [command or command_line()]
        self.env = config_env(config)
        self.agent = config_agent(config, self.env, device)
        self.replay = RankBasedReplay(config.replay_capacity, shape=self.env.obs_workspace.shape,
                                      with_prev_q=self.agent.model.pac)
        self.explorer = config_explorer(config)
        self.rng = np.random.default_rng(config.seed)
        self.actor = Actor(config, self.env, self.agent, self.explorer, self.rng)
        self.iteration = 0
        self.episodes_started = 0
        self.history: dict[str, list] = {k: [] for k in self.HISTORY}
        self.episodes: list[EpisodeLog] = []  # finished episodes
        self.sim_failures: list[dict] = []  # dropped steps: iteration, episode index, Drake's message
        self._writer = None

    # ---- one iteration ------------------------------------------------------------------------
    def claim_episode(self) -> int:
        """The index of the next episode of the run's seeded sequence, counted as started."""
        self.episodes_started += 1
        return self.episodes_started - 1

    def act(self) -> Experience | SimFailure:
        """One step of this trainer's own actor, starting the next episode when it has none."""
        if self.actor.idle:
            self.actor.start_episode(self.claim_episode())
        return self.actor.step()

    def step(self) -> dict | None:
        """Run one training iteration (act, then :meth:`absorb`); return what it did, or None if
        the simulation failed and the step was dropped."""
        return self.absorb(self.act())

    def absorb(self, item: Experience | SimFailure) -> dict | None:
        """Learn from one actor step: an Experience makes one iteration (:meth:`learn`); a
        SimFailure is recorded, and MAX_SIM_FAILURES in a row (no iteration between them) re-raise."""
        if isinstance(item, Experience):
            return self.learn(item)
        self.sim_failures.append({"iteration": self.iteration, "episode": item.episode, "message": item.message})
        if sum(f["iteration"] == self.iteration for f in self.sim_failures) >= MAX_SIM_FAILURES:
            raise RuntimeError(f"the simulation failed {MAX_SIM_FAILURES} times in a row at iteration "
                               f"{self.iteration}; last: {item.message}")
        return None

    def learn(self, experience: Experience) -> dict:
        """Store the transition, take one SGD step on a replay batch, write its priorities back,
        step the explorer with the TD loss, record the iteration; return the history entry plus the
        step's info and finished episode."""
        self.replay.add(experience.transition)
        batch = self.replay.sample(min(self.config.batch_size, len(self.replay)), self.rng)
        learned = self.agent.learn(batch)
        self.replay.update_priorities(batch.indices, learned.td_errors)
        self.explorer.step(learned.td_loss)

        self.iteration += 1
        finished = experience.episode_finished
        entry = {"primitive": PRIMITIVES.index(experience.transition.primitive), "success": experience.success,
                 "reward": experience.transition.reward, "loss": learned.loss, "td_loss": learned.td_loss,
                 "exploration_rate": experience.exploration_rate, "explored": experience.explored,
                 "completed_ideal": finished.ideal_actions if finished is not None and finished.completed else 0}
        for k, v in entry.items():
            self.history[k].append(v)
        if finished is not None:
            self.episodes.append(finished)
        self._log(entry, finished)
        return {**entry, "info": experience.info, "episode_finished": finished}

    def rolling(self) -> tuple[float, float]:
        """Action success and action efficiency over the last `curve_window` iterations."""
        w = self.config.curve_window
        success, efficiency = learning_curve(self.history["success"][-w:], self.history["completed_ideal"][-w:], w)
        return float(success[-1]), float(efficiency[-1])

    def _log(self, entry: dict, finished: EpisodeLog | None) -> None:
        if self._writer is None:
            return
        it, add = self.iteration, self._writer.add_scalar
        for k in ("reward", "loss", "td_loss", "exploration_rate", "explored"):
            add(f"train/{k}", float(entry[k]), it)
        success, efficiency = self.rolling()
        add("train/action_success", float(entry["success"]), it)
        add("train/action_success_rolling", success, it)
        add("train/action_efficiency_rolling", efficiency, it)
        if finished is not None:
            stats = summarize([finished])
            add("episode/completed", float(finished.completed), it)
            add("episode/actions", float(finished.actions), it)
            for k in ("action_efficiency", "pick_success"):
                if not math.isnan(stats[k]):
                    add(f"episode/{k}", stats[k], it)

    # ---- running, saving, resuming -------------------------------------------------------------
    def run(self, iterations: int, *, checkpoint_every: int = 25, progress: bool = True,
            experience: Iterator[Experience | SimFailure] | None = None, keep_every: int | None = None) -> dict:
        """Train until `iterations` iterations in all (counting those before a resume), with a
        checkpoint every `checkpoint_every` and at the end (weights kept apart every `keep_every`,
        a multiple of it); return :meth:`summary`. The steps come from this trainer's own actor, or
        from `experience` (e.g. :mod:`drake_manip.rl.actors`): one iteration per Experience absorbed."""
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        if checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be positive, got {checkpoint_every}")
        if keep_every is not None and (keep_every < 1 or keep_every % checkpoint_every):
            raise ValueError(f"keep_every must be a positive multiple of checkpoint_every ({checkpoint_every}), "
                             f"got {keep_every}")
        # purge_step drops events a killed run logged after its last checkpoint.
        self._writer = SummaryWriter(str(self.out / "tensorboard"), purge_step=self.iteration + 1 if self.iteration else None)
        bar = tqdm(total=iterations, initial=self.iteration, disable=not progress, desc="RoManNet", mininterval=5.0)
        try:
            steps = iter(self.act, None) if experience is None else experience
            while self.iteration < iterations:
                done = self.absorb(next(steps))
                if done is None:
                    failure = self.sim_failures[-1]
                    bar.write(f"simulation failed in episode {failure['episode']} (seed "
                              f"{episode_seed(self.config.seed, failure['episode'])}): {failure['message']}; "
                              f"step dropped, a new episode starts")
                    continue
                bar.update(1)
                if progress:
                    success, efficiency = self.rolling()
                    bar.write(f"iter {self.iteration} {done['info']['primitive']} X={int(done['success'])} "
                              f"R={done['reward']:.3f} loss={done['loss']:.4f} E={done['exploration_rate']:.3f} "
                              f"success~{success:.2f} efficiency~{efficiency:.2f}")
                    if done["episode_finished"] is not None:
                        bar.write(f"episode {len(self.episodes)} ended ({done['info']['done_reason']}) after "
                                  f"{done['episode_finished'].actions} actions")
                if self.iteration % checkpoint_every == 0 or self.iteration == iterations:
                    self.save(keep=keep_every is not None and self.iteration % keep_every == 0)
        finally:
            bar.close()
            self._writer.close()
            self._writer = None
        return self.summary()

    def summary(self) -> dict:
        """Metrics so far: :func:`summarize` of the finished episodes, the action success and
        efficiency over the last `curve_window` iterations (``rolling_*``), and as
        ``simulation_failures`` the steps dropped because their simulation failed."""
        success, efficiency = self.rolling() if self.iteration else (math.nan, math.nan)
        return {**summarize(self.episodes), "rolling_action_success": success, "rolling_action_efficiency": efficiency,
                "simulation_failures": len(self.sim_failures)}

    def state_dict(self) -> dict:
        """Everything of the learner and the run but the replay buffer (saved on its own)."""
        return {
            "config": dc.asdict(self.config), "iteration": self.iteration, "episodes_started": self.episodes_started,
            "agent": self.agent.state_dict(), "explorer": self.explorer.state_dict(),
            "numpy_rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "history": {k: np.asarray(v) for k, v in self.history.items()},
            "episodes": [e.to_dict() for e in self.episodes], "commands": self.commands,
            "sim_failures": self.sim_failures,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore a :meth:`state_dict`; the next :meth:`step` starts a new episode."""
        if stored_config(state["config"]) != self.config:
            raise ValueError(f"checkpoint is of a run with config {state['config']}, this one is {dc.asdict(self.config)}")
        self.iteration, self.episodes_started = int(state["iteration"]), int(state["episodes_started"])
        self.agent.load_state_dict(state["agent"])
        self.explorer.load_state_dict(state["explorer"])
        self.rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        if state["cuda_rng"] and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        self.history = {k: np.asarray(state["history"][k]).tolist() for k in self.HISTORY}
        self.episodes = [EpisodeLog.from_dict(e) for e in state["episodes"]]
        self.commands = [*state["commands"], self.commands[-1]]
        self.sim_failures = list(state["sim_failures"])
        self.actor.abandon()

    def save(self, keep: bool = False) -> Path:
        """Write the checkpoint set (module docstring), replay first, atomically, and with `keep` a
        copy of the weights and card named by the iteration; return the checkpoint path."""
        self.out.mkdir(parents=True, exist_ok=True)
        replay_name = f"replay-{self.iteration:06d}.npz"
        self.replay.save(self.out / replay_name)
        path = save_checkpoint(self.out / CHECKPOINT, {**self.state_dict(), "replay_file": replay_name})
        for old in self.out.glob("replay-*.npz"):
            if old.name != replay_name:
                old.unlink()
        self.write_curves()
        self.write_weights(self.out / WEIGHTS)
        if keep:
            self.write_weights(self.out / f"romannet_it{self.iteration:06d}.safetensors")
        return path

    def write_weights(self, path: Path) -> None:
        """The model's weights at `path`, with its model card beside them."""
        weights = save_romannet(self.agent.model, path, metadata={
            "task": self.config.task, "iterations": str(self.iteration), "seed": str(self.config.seed),
            "reward": self.config.reward, "exploration": self.config.exploration})
        config = dc.asdict(self.config)
        environment = {"env": type(self.env).__name__, **{k: config[k] for k in TASK_SETTINGS[self.config.task]},
                       "max_actions": self.env.max_actions,
                       "learning": f"reward {self.config.reward}, exploration {self.config.exploration}, "
                                   f"angle exploration {self.config.angle_exploration:g}, "
                                   f"network {self.config.network}, angle head {self.config.angle_head}, "
                                   f"bootstrap over {self.config.bootstrap}, "
                                   f"batch {self.config.batch_size}"}
        if "object_set" in environment:  # the set the env used (None in the config: its default)
            environment["object_set"] = self.env.station.scenario.objects.set
        write_model_card(weights, command="\n".join(self.commands), environment=environment, seed=self.config.seed,
                         iterations=self.iteration,
                         metrics={f"training (episodes: whole run; rolling_*: last {self.config.curve_window} "
                                  f"iterations)": self.summary()})

    def write_curves(self) -> None:
        """`learning_curve.csv` and its plot (action success and efficiency against iterations)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        success, efficiency = learning_curve(self.history["success"], self.history["completed_ideal"],
                                             self.config.curve_window)
        iterations = np.arange(1, len(success) + 1)
        tmp = self.out / (CURVE_CSV + ".tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["iteration", "action_success", "action_efficiency"])
            writer.writerows(zip(iterations.tolist(), np.round(success, 6).tolist(), np.round(efficiency, 6).tolist()))
        os.replace(tmp, self.out / CURVE_CSV)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(iterations, success, label="action success")
        ax.plot(iterations, efficiency, label="action efficiency")
        ax.set(xlabel="training iteration", ylabel=f"rolling mean over {self.config.curve_window} iterations",
               ylim=(0, 1.05), title=f"RoManNet, {self.config.task} ({self.config.reward}, {self.config.exploration})")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
        fig.tight_layout()
        tmp = self.out / ("tmp-" + CURVE_PNG)
        fig.savefig(tmp, dpi=100)
        plt.close(fig)
        os.replace(tmp, self.out / CURVE_PNG)

    @classmethod
    def resume(cls, out: str | os.PathLike, overrides: Mapping[str, object] | None = None, **kwargs) -> Trainer:
        """A trainer restored from the checkpoint in `out`, with the config fields in `overrides`
        (only :data:`RESUME_OVERRIDES`) changed from now on (other keywords as for the constructor)."""
        out = Path(out)
        state = load_checkpoint(out / CHECKPOINT)
        overrides = dict(overrides or {})
        if set(overrides) - set(RESUME_OVERRIDES):
            raise ValueError(f"a resumed run may change only {RESUME_OVERRIDES}, got {sorted(overrides)}")
        config = dc.replace(stored_config(state["config"]), **overrides)
        replay = RankBasedReplay.load(out / state["replay_file"])  # before the env is built: a bad file fails at once
        trainer = cls(config, out, **kwargs)
        trainer.load_state_dict({**state, "config": dc.asdict(config)})
        trainer.replay = replay
        return trainer

    def close(self) -> None:
        self.env.close()

"""The acting half of RoManNet training: choose an action among the candidates, execute it in the
env, reward it, and report it as an :class:`Experience` for a learner (:class:`Actor`).

The net's θ becomes the env's angle bin with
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

A step whose simulation fails (Drake raises) is dropped, its episode abandoned, and reported as a
:class:`SimFailure`.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from drake_manip.envs import PrimitiveEnv
from drake_manip.models.romannet import PRIMITIVES, RoManNet, angle_bin
from drake_manip.rl.agent import Action, Agent
from drake_manip.rl.candidates import env_candidates
from drake_manip.rl.config import TrainConfig
from drake_manip.rl.exploration import EpsilonGreedy, LossAdjustedExploration
from drake_manip.rl.metrics import EpisodeLog
from drake_manip.rl.replay import Transition
from drake_manip.rl.reward import GaussianSpread, Outcome, baseline_reward, tpg_reward
from drake_manip.rl.task_envs import episode_ideal, episode_seed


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
                             info["recoveries"], info.get("objects_outside_bins"))
        finished = self._episode if terminated or truncated else None
        if finished is not None:
            self.abandon()
        else:
            self._obs, self._info = next_obs, info
            self._prev_q, self._progress = next_prev_q(self.agent, action), progress_reference(info)
        return Experience(transition, bool(info["success"]), rate, action.explored, info, finished)

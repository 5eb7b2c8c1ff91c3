"""RoManNet's training loop (dissertation, chapter 6) over the task envs, with checkpoints that resume exactly.

One iteration is one primitive in the env and one SGD step: choose an action (the explorer's draw,
else the greedy argmax), execute it, compute the reward, store the transition, sample a batch from
the rank-based replay (importance weights with its fixed β), learn, write the batch's |TD errors|
back as priorities, and step the explorer with the TD loss (LAE follows it; ε-greedy decays).
The two halves are apart: an :class:`Actor` chooses, executes and rewards an action and reports it
as an :class:`Experience`; :meth:`Trainer.learn` does the rest. The trainer steps its own actor,
or learns from actors in other processes (:mod:`drake_manip.rl.actors`), one iteration per
experience received.

With ``overlap`` (the default of :meth:`Trainer.run`), the learner learns from each step in a
worker thread while its own actor acts the next one, so on two cores the env step and the SGD step
run at the same time (measured: a learn step took 0.48 s beside an env step, as alone). The actor
acts with copies of the weights and the explorer state taken after the update before, one update
behind the learner's (as an Ape-X actor is), and draws from its own Generator, seeded by (run
seed, OVERLAP_STREAM, iteration at start); nothing depends on timing, and checkpoints are written
between the two. :meth:`Trainer.step` is always the sequential iteration.

Checkpoints (every ``checkpoint_every`` iterations and at the end, all atomic) in ``out``:
``checkpoint.safetensors`` (config, iteration, episode counter, model and optimiser, explorer,
numpy Generator and torch RNG states, per-iteration history, finished episodes, the names of the
replay files), ``replay-NNNNNN.npz`` (the transitions added since the checkpoint before, up to the
NNNNNN-th: a part of the buffer, written before the checkpoint that names it; a part whose slots
have all been written again is deleted after), ``romannet.safetensors`` with its model card
``romannet.md``, ``learning_curve.csv`` / ``.png``, and TensorBoard events in ``tensorboard/``;
with ``keep_every`` a copy of the weights and card every that many iterations
(``romannet_itNNNNNN.safetensors``), so checkpoints along the run can be tested. Parts, because
the whole buffer took 3.7 s to write at 2,475 transitions (copies of 20 from ClutterRemoval), a
part of 25 transitions 0.04 s, and 25 iterations take about 18 s. A killed run
resumed with :meth:`Trainer.resume` continues from the last checkpoint's iteration with its exact
learner and RNG state, having lost at most one interval; the env cannot be restored mid-episode,
so a resumed run starts a new episode (the next of the seeded sequence) and the interrupted one is
left out of the episode statistics. A step whose simulation fails (Drake raises) is handled alike:
dropped, its episode abandoned, the failure recorded (``sim_failures``).
"""

from __future__ import annotations

import copy
import csv
import dataclasses as dc
import math
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np
import torch

from drake_manip.checkpoint import load_checkpoint, save_checkpoint
from drake_manip.models.romannet import PRIMITIVES, save_romannet
from drake_manip.rl.acting import Actor, Experience, SimFailure, config_agent, config_explorer
from drake_manip.rl.config import TASK_SETTINGS, RESUME_OVERRIDES, TrainConfig, stored_config
from drake_manip.rl.metrics import EpisodeLog, learning_curve, summarize
from drake_manip.rl.model_card import command_line, write_model_card
from drake_manip.rl.replay import RankBasedReplay
from drake_manip.rl.task_envs import config_env, episode_seed


CHECKPOINT = "checkpoint.safetensors"
WEIGHTS = "romannet.safetensors"
CURVE_CSV = "learning_curve.csv"
CURVE_PNG = "learning_curve.png"
#: Simulation failures in a row (no completed iteration between them) that stop a run.
MAX_SIM_FAILURES = 3
#: Seed stream of the overlapped actor's Generator (scenes use 0 and 1, Ape-X actors 2).
OVERLAP_STREAM = 3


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
                 threads: int = 1, command: str | None = None, overlap: bool = True):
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
        self.overlap = overlap
        self._writer = None
        self._replay_parts: list[tuple[str, int]] = []  # saved replay files: name, `added` when written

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
        own = experience is None
        results = (self._overlapped() if self.overlap and own
                   else map(self.absorb, iter(self.act, None) if own else experience))
        try:
            while self.iteration < iterations:
                done = next(results)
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
            if hasattr(results, "close"):
                results.close()
            bar.close()
            self._writer.close()
            self._writer = None
        return self.summary()

    def _overlapped(self) -> Iterator[dict | None]:
        """:meth:`absorb`'s results for this trainer's own steps, each learnt in a worker thread
        while this thread acts the next one (module docstring); rendering and simulation stay in
        the thread that built the env. The step acted when the run ends is dropped and its episode
        abandoned."""
        own = self.actor.agent, self.actor.explorer, self.actor.rng
        self.actor.agent, self.actor.explorer = copy.deepcopy(self.agent), copy.deepcopy(self.explorer)
        self.actor.rng = np.random.default_rng([self.config.seed, OVERLAP_STREAM, self.iteration])
        pool = ThreadPoolExecutor(1, thread_name_prefix="learner")
        try:
            item = self.act()
            while True:
                learning = pool.submit(self.absorb, item)
                try:
                    item = self.act()  # with the weights from before `learning`
                finally:
                    done = learning.result()
                self.actor.agent.model.load_state_dict(self.agent.model.state_dict())
                self.actor.explorer.load_state_dict(self.explorer.state_dict())
                yield done
        finally:
            pool.shutdown(wait=True)
            self.actor.agent, self.actor.explorer, self.actor.rng = own
            self.actor.abandon()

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
        added, capacity = self.replay.added, self.replay.capacity
        since = self._replay_parts[-1][1] if self._replay_parts else None
        if since is None or added > since:
            name = f"replay-{added:06d}.npz"  # unique: named by the transitions it ends at
            self.replay.save(self.out / name, since=since)
            # A part is kept while a slot it wrote has not been written again (none is, once the
            # new file holds the whole buffer).
            self._replay_parts = [(n, end) for n, end in self._replay_parts if end + capacity > added]
            self._replay_parts.append((name, added))
        names = [n for n, _ in self._replay_parts]
        path = save_checkpoint(self.out / CHECKPOINT, {**self.state_dict(), "replay_files": names,
                                                       "replay_added": [end for _, end in self._replay_parts]})
        for old in self.out.glob("replay-*.npz"):
            if old.name not in names:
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
        # Checkpoints from before replay parts name one file of the whole buffer.
        names = list(state["replay_files"]) if "replay_files" in state else [state["replay_file"]]
        replay = RankBasedReplay.load([out / n for n in names])  # before the env is built: a bad file fails at once
        trainer = cls(config, out, **kwargs)
        trainer.load_state_dict({**state, "config": dc.asdict(config)})
        trainer.replay = replay
        added = [int(a) for a in state["replay_added"]] if "replay_files" in state else [replay.added]
        trainer._replay_parts = list(zip(names, added))
        return trainer

    def close(self) -> None:
        self.env.close()

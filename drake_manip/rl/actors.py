"""Ape-X-style experience collection for RoManNet: Ray actors step envs, the learner learns.

Each actor is a Ray actor process (one CPU) that builds its own env and agent from the run's
:class:`~drake_manip.rl.config.TrainConfig` and runs a :class:`~drake_manip.rl.acting.Actor`
on CPU. The learner, the :class:`~drake_manip.rl.trainer.Trainer` in this process, owns the
rank-based prioritized replay, does every learning step and writes the checkpoints (it builds the
env too, for the heightmap shapes and the model card, but does not step it):

    with ActorPool(trainer, actors=2) as pool:
        trainer.run(300, experience=pool.experience())

Iterations: one learner update per transition received (store it, learn on one replay batch,
step the explorer), so ``iterations`` counts transitions learnt from, as without actors. When the
run reaches its total, transitions still in flight (or left in the batch that reached it) are
dropped, not stored.

Weights: every request to an actor carries the learner's current weights and explorer state (LAE's
rate and loss window, or ε-greedy's step count); the actor loads them, steps up to ``sync_every``
times or until its episode ends, and sends those steps back. Its next request leaves before the
learner learns from those steps, so it keeps acting, with weights that lag the learner's by the
updates made meanwhile.

Episodes: the learner hands out the next index of the run's seeded episode sequence
(:meth:`Trainer.claim_episode`) to an actor that needs a new episode, so no scene repeats across
actors and the checkpoint's episode counter means what it does without actors. Each actor draws
its explorations from its own numpy Generator, seeded by (run seed, actor index, iteration at
start), so a resumed run does not repeat them. Runs with actors are not bit-reproducible: which
actor's steps arrive first depends on timing.

Checkpoints are the learner's, the same files as without actors: a run saved with actors resumes
with any number of them, or none, and (as always) starts new episodes. An actor that dies stops the
run with Ray's error; `--resume` continues it from the last checkpoint.
"""

from __future__ import annotations

import dataclasses as dc
from typing import Iterator

import numpy as np

from drake_manip.parallel import ray_session
from drake_manip.rl.acting import Actor, Experience, SimFailure, config_agent, config_explorer
from drake_manip.rl.config import TrainConfig
from drake_manip.rl.task_envs import config_env
from drake_manip.rl.trainer import Trainer

#: Steps an actor takes between weight refreshes (fewer if its episode ends first).
SYNC_EVERY = 4
#: Seed stream of the actors' exploration Generators (training/evaluation scenes use 0 and 1).
ACTOR_STREAM = 2


class RemoteActor:
    """The body of one Ray actor: an env, agent and explorer of its own, driven by :meth:`collect`."""

    def __init__(self, config: dict, index: int, start_iteration: int):
        import torch

        torch.set_num_threads(1)  # one CPU per actor
        config = TrainConfig(**config)
        env = config_env(config)
        rng = np.random.default_rng([config.seed, ACTOR_STREAM, index, start_iteration])
        self.actor = Actor(config, env, config_agent(config, env, "cpu"), config_explorer(config), rng)

    def collect(self, weights: dict, steps: int, episode: int | None) -> list[Experience | SimFailure]:
        """Load the learner's `weights` (model and explorer state), start episode `episode` if
        none is running, and step up to `steps` times or until the episode ends."""
        self.actor.agent.model.load_state_dict(weights["model"])
        self.actor.explorer.load_state_dict(weights["explorer"])
        if self.actor.idle:
            if episode is None:
                raise ValueError("this actor has no running episode: the learner must give it one")
            self.actor.start_episode(episode)
        items = []
        while len(items) < steps and not self.actor.idle:
            items.append(self.actor.step())
        return items


class ActorPool:
    """`actors` Ray actors feeding `trainer` (module docstring), for the duration of a `with` block.

    `ray_address` as in :func:`drake_manip.parallel.ray_session`: "local" starts a private cluster
    of `actors` CPUs here; "auto" or "HOST:6379" joins one started with `ray start`.
    """

    def __init__(self, trainer: Trainer, actors: int, *, ray_address: str = "local", sync_every: int = SYNC_EVERY):
        if actors < 1 or sync_every < 1:
            raise ValueError(f"actors and sync_every must be at least 1, got {actors} and {sync_every}")
        self.trainer, self.actors, self.ray_address, self.sync_every = trainer, actors, ray_address, sync_every
        self._session = self._ray = None
        self._handles: list = []

    def __enter__(self) -> ActorPool:
        self._session = ray_session(self.ray_address, self.actors)
        self._ray = self._session.__enter__()
        remote = self._ray.remote(num_cpus=1)(RemoteActor)
        config = dc.asdict(self.trainer.config)
        self._handles = [remote.remote(config, i, self.trainer.iteration) for i in range(self.actors)]
        return self

    def __exit__(self, *exc) -> None:
        for handle in self._handles:
            self._ray.kill(handle)
        self._handles = []
        self._session.__exit__(*exc)

    def _request(self, actor: int, idle: bool):
        """Send `actor` the learner's current weights (and, if it is idle, a new episode)."""
        model = {k: v.detach().cpu() for k, v in self.trainer.agent.model.state_dict().items()}
        weights = self._ray.put({"model": model, "explorer": self.trainer.explorer.state_dict()})
        episode = self.trainer.claim_episode() if idle else None
        return self._handles[actor].collect.remote(weights, self.sync_every, episode)

    def experience(self) -> Iterator[Experience | SimFailure]:
        """The actors' steps as they arrive, for :meth:`Trainer.run`; an actor whose steps arrived
        is sent fresh weights before they are handed on, so it keeps acting while they are learnt."""
        if not self._handles:
            raise RuntimeError("ActorPool.experience needs the pool started: use it inside `with ActorPool(...)`")
        in_flight = {self._request(i, idle=True): i for i in range(self.actors)}
        while True:
            ready, _ = self._ray.wait(list(in_flight), num_returns=1)
            actor = in_flight.pop(ready[0])
            items = self._ray.get(ready[0])
            last = items[-1]
            idle = isinstance(last, SimFailure) or last.episode_finished is not None
            in_flight[self._request(actor, idle)] = actor
            yield from items

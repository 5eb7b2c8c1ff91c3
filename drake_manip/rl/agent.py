"""RoManNet's learner (dissertation, chapter 6): acting with an explorer, and one SGD step on a replay batch.

Target, ``E = R(s_t+1, a_t) + η·γ·R(s_t+2, a_t+1)``, γ = 0.5, η = 1 only when the current reward is
positive (and the episode went on). The next reward is unknown when a transition is learned, so it
is estimated by the current network's largest Q over the actions of s_t+1 that the transition
stores as candidates (every action of the three maps, for transitions stored without them: Q
where nothing is ever tried, such as a place on the bare table in stacking, is never trained, and
its max inflated every stacking target). Targets are
recomputed from the current network every time a transition is sampled (never stored): a stored
target goes stale as the network changes. The estimate runs in eval mode, without gradients. For
PAC-RoManNet, s_t+1's previous-action channel is the executed net's Q map on s_t, recomputed the
same way; s_t's own channel is the one stored with the transition (it was what the net saw).

Loss, per transition and only through the net that produced the executed primitive (the others
are not run, so their gradients stay None): the Huber loss of Q against the label map
``E·G(p − a)``, summed over pixels with weights ``G(p − a)``. G is the TPG kernel of
:mod:`drake_manip.rl.reward` with unit peak, so the action pixel's term is exactly the plain TD
loss ``Huber(Q(a), E)`` and the neighbours add their G-weighted terms; the label is
``R_tpg + η·γ·G·Q̂``, the TPG reward map with the bootstrapped term spread alike. (Summing, not
averaging by ΣG, keeps the action pixel's gradient as strong as without the spread; averaging
learnt far slower in our tests.) With ``spread=None`` (the baseline reward) G is 1 at the action
pixel and 0 elsewhere. Angle: when the reward is positive, a Huber loss pulls the angle map
towards the executed angle's (cos mθ, sin mθ) under the same weights; for pick and place m = 2, so
θ and its 180°-opposite θ + π get the same label: the opposite orientation is trained by
construction. A failure says nothing about which angle would have worked, so it trains only Q.
A net with angle bins has no angle head: the loss runs through the executed bin's Q map, the label
spread over the neighbouring bins by :func:`~drake_manip.rl.reward.angle_spread` (one bin only for
the baseline reward), so a failure lowers the Q of the angle that failed.
Per-transition losses are scaled by the replay's importance weights and averaged; SGD with
lr 1e-4, momentum 0.9, weight decay 2e-5.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
import torch
import torch.nn.functional as F

from drake_manip.models.romannet import (
    ANGLE_MULTIPLE, PRIMITIVES, PrimitiveMaps, RoManNet, angle_bin, best_action, encode_angle, heightmap_to_tensor,
    stack_mask,
)
from drake_manip.rl.replay import Batch
from drake_manip.rl.reward import GaussianSpread, angle_spread, gaussian_spread

GAMMA = 0.5
LEARNING_RATE = 1e-4
MOMENTUM = 0.9
WEIGHT_DECAY = 2e-5


class Explorer(Protocol):
    """What :meth:`Agent.act` needs of an exploration schedule (see :mod:`drake_manip.rl.exploration`)."""

    def explore(self, rng: np.random.Generator) -> bool: ...


@dataclass(frozen=True)
class Action:
    """A chosen action: primitive, heightmap pixel, angle θ, the net's Q there, whether it was an
    exploration draw (``angle_explored``: the greedy pixel with a drawn θ), and the executed net's
    Q map (H×W float32: PAC-RoManNet's next ``prev_q``)."""

    primitive: str
    row: int
    col: int
    theta: float
    q: float
    explored: bool
    q_map: np.ndarray
    angle_explored: bool = False


class LearnStep(NamedTuple):
    """Result of :meth:`Agent.learn`: the optimised batch loss; ``td_loss``, the importance-weighted
    mean Huber(Q(a), E) at the action pixels alone (the loss to feed LAE: its scale does not depend
    on the spread or the angle term); and each transition's TD error Q(a) − E (for the replay's
    ``update_priorities``)."""

    loss: float
    td_loss: float
    td_errors: np.ndarray


def eta(reward: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
    """η as a bool mask: the future term counts only after a positive reward in an unfinished episode."""
    return (reward > 0) & ~done


def compute_target(reward: torch.Tensor, next_max_q: torch.Tensor, done: torch.Tensor, gamma: float = GAMMA) -> torch.Tensor:
    """``E = r + η·γ·Q̂(s_t+1)``."""
    return reward + eta(reward, done).to(reward.dtype) * gamma * next_max_q


def _draw_angle(primitive: str, rng: np.random.Generator) -> float:
    """θ uniform over the primitive's distinct angles (pick and place repeat every π)."""
    half_range = math.pi / ANGLE_MULTIPLE[primitive]
    return float(rng.uniform(-half_range, half_range))


def _q_at(maps: PrimitiveMaps, primitive: str, row: int, col: int, theta: float) -> float:
    """One observation's Q for acting at (row, col) with angle θ (its bin's Q with angle bins)."""
    channel = 0 if maps.angle is not None else angle_bin(primitive, theta, maps.q.shape[1])
    return float(maps.q[0, channel, row, col])


class Agent:
    """Acts with and trains a :class:`RoManNet` on ``device`` (CUDA when available if None).

    ``spread`` is the TPG kernel for the Q labels, or None for the baseline reward (action pixel only).
    """

    def __init__(self, model: RoManNet, device: str | torch.device | None = None, *, gamma: float = GAMMA,
                 spread: GaussianSpread | None = GaussianSpread(), lr: float = LEARNING_RATE,
                 momentum: float = MOMENTUM, weight_decay: float = WEIGHT_DECAY):
        if not isinstance(model, RoManNet):
            raise TypeError(f"Agent expects a RoManNet, got {type(model).__name__}")
        self.device = torch.device(device if device is not None else ("cuda" if torch.cuda.is_available() else "cpu"))
        self.model = model.to(self.device)
        self.gamma, self.spread = gamma, spread
        self.optimizer = torch.optim.SGD(model.parameters(), lr=lr, momentum=momentum, weight_decay=weight_decay)

    def _tensor(self, array: np.ndarray | None) -> torch.Tensor | None:
        return None if array is None else torch.as_tensor(np.asarray(array, dtype=np.float32), device=self.device)

    def _inputs(self, color, depth, prev_q) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Net input and (for PAC) the B×1×H×W previous-Q channel from heightmaps and an (B×)H×W map."""
        obs = heightmap_to_tensor(color, depth).to(self.device)
        prev = self._tensor(prev_q)
        if prev is not None:
            prev = prev.reshape(obs.shape[0], 1, *prev.shape[-2:])
        return obs, prev

    def act(self, obs: tuple[np.ndarray, np.ndarray], prev_q: np.ndarray | None = None, explorer: Explorer | None = None,
            rng: np.random.Generator | None = None, mask=None, angle_rate: float = 0.0) -> Action:
        """Choose an action for ``obs`` = (color H×W×3 uint8, depth H×W metres).

        ``prev_q`` is the previous :attr:`Action.q_map` (PAC-RoManNet only; None at an episode's
        start). If ``explorer.explore(rng)`` says so, the primitive and pixel are drawn uniformly
        among those ``mask`` allows (see :func:`~drake_manip.models.romannet.stack_mask`) and θ
        uniformly over the primitive's distinct angles; otherwise the action is the masked argmax,
        whose θ is replaced by a uniform draw with probability ``angle_rate`` (one more draw from
        ``rng`` when ``angle_rate`` > 0). The angle head learns only from rewarded angles, so
        without these draws it keeps whatever angle first succeeded.
        """
        shape = tuple(np.shape(obs[1])[-2:])
        allowed = stack_mask(mask, shape)
        needed = [p for p, any_allowed in zip(PRIMITIVES, allowed.flatten(1).any(1).tolist()) if any_allowed]
        if not needed:
            raise ValueError("mask excludes every action")
        outputs = self.model.predict(*obs, prev_q, primitives=needed)
        if (explorer is not None or angle_rate > 0) and rng is None:
            raise ValueError("an explorer or angle_rate needs rng, a numpy Generator, for its draws")
        if not 0 <= angle_rate <= 1:
            raise ValueError(f"angle_rate must be in [0, 1], got {angle_rate}")
        explored = explorer is not None and explorer.explore(rng)
        angle_explored = False
        if explored:
            candidates = np.flatnonzero(allowed.numpy())
            p, row, col = np.unravel_index(candidates[rng.integers(candidates.size)], (len(PRIMITIVES), *shape))
            primitive = PRIMITIVES[p]
            theta = _draw_angle(primitive, rng)
            q = _q_at(outputs[primitive], primitive, row, col, theta)
        else:
            primitive, row, col, theta, q = best_action(outputs, allowed)
            if angle_rate > 0 and rng.random() < angle_rate:
                theta, angle_explored = _draw_angle(primitive, rng), True
                q = _q_at(outputs[primitive], primitive, row, col, theta)
        q_map = outputs[primitive].value[0, 0].cpu().numpy()
        return Action(primitive, int(row), int(col), theta, q, explored, q_map, angle_explored)

    def _label_weights(self, batch: Batch) -> torch.Tensor:
        """B×H×W weights of the Q label around each action pixel: G(p − a), or a one-hot pixel."""
        shape = batch.depth.shape[1:]
        maps = np.zeros((len(batch.row), *shape), np.float32)
        for i, (row, col, theta) in enumerate(zip(batch.row.tolist(), batch.col.tolist(), batch.theta.tolist())):
            if self.spread is None:
                maps[i, row, col] = 1.0
            else:
                maps[i] = gaussian_spread(row, col, theta, shape, self.spread)
        return torch.from_numpy(maps).to(self.device)

    def _bin_weights(self, primitive: str, theta: torch.Tensor, bins: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Each transition's executed angle bin (B) and the label's weights over the bins (B×K):
        :func:`angle_spread` around it, or that bin alone for the baseline reward."""
        executed = [angle_bin(primitive, t, bins) for t in theta.tolist()]
        weights = np.zeros((len(executed), bins), np.float32)
        for i, k in enumerate(executed):
            if self.spread is None:
                weights[i, k] = 1.0
            else:
                weights[i] = angle_spread(k, bins, self.spread)
        return torch.as_tensor(executed, device=self.device), torch.from_numpy(weights).to(self.device)

    def targets(self, batch: Batch, obs: torch.Tensor, prev_q: torch.Tensor | None) -> torch.Tensor:
        """E for every transition of ``batch`` from the current network (eval mode, no gradients);
        ``obs``/``prev_q`` are the batch's inputs for s_t, needed to build PAC's channel for s_t+1."""
        reward, done = self._tensor(batch.reward), torch.as_tensor(batch.done, device=self.device)
        bootstrap = eta(reward, done).nonzero().flatten()  # only these need Q̂(s_t+1)
        next_max_q = torch.zeros_like(reward)
        if bootstrap.numel():
            self.model.eval()
            with torch.no_grad():
                chosen = bootstrap.cpu().numpy()
                next_obs = heightmap_to_tensor(batch.next_color[chosen], batch.next_depth[chosen]).to(self.device)
                next_prev = None
                if self.model.pac:
                    next_prev = torch.empty((bootstrap.numel(), 1, *obs.shape[-2:]), device=self.device)
                    executed = torch.as_tensor(batch.primitive, device=self.device)[bootstrap]
                    for p in executed.unique().tolist():
                        rows = (executed == p).nonzero().flatten()
                        taken = bootstrap[rows]
                        next_prev[rows] = self.model.forward_primitive(PRIMITIVES[p], obs[taken], prev_q[taken]).value
                next_max_q[bootstrap] = self._candidate_max_q(next_obs, next_prev, batch.next_candidates[chosen])
        return compute_target(reward, next_max_q, done, self.gamma)

    def _candidate_max_q(self, obs: torch.Tensor, prev_q: torch.Tensor | None, candidates: np.ndarray) -> torch.Tensor:
        """max Q over each observation's candidate actions (B×3×H×W bool), running only the nets
        that have a candidate: after a pick that holds its object only PlaceNet, for example."""
        best = torch.full((obs.shape[0],), -math.inf, device=self.device)
        allowed = torch.from_numpy(candidates).to(self.device)
        for p, primitive in enumerate(PRIMITIVES):
            rows = allowed[:, p].flatten(1).any(dim=1).nonzero().flatten()
            if not rows.numel():
                continue
            q = self.model.forward_primitive(primitive, obs[rows], None if prev_q is None else prev_q[rows]).q
            q = q.masked_fill(~allowed[rows, p, None], -math.inf)
            best[rows] = torch.maximum(best[rows], q.amax(dim=(1, 2, 3)))
        return torch.where(torch.isfinite(best), best, torch.zeros_like(best))

    def learn(self, batch: Batch) -> LearnStep:
        """One SGD step on ``batch`` (module docstring): returns the loss and the TD errors."""
        if self.model.pac != (batch.prev_q is not None):
            has = "has" if batch.prev_q is not None else "lacks"
            raise ValueError(f"model has pac={self.model.pac} but the batch {has} prev_q")
        obs, prev_q = self._inputs(batch.color, batch.depth, batch.prev_q)
        target = self.targets(batch, obs, prev_q)
        weights = self._label_weights(batch)
        positive = self._tensor(batch.reward) > 0
        importance = self._tensor(batch.weights)
        executed = torch.as_tensor(batch.primitive.astype(np.int64), device=self.device)
        rows = torch.as_tensor(batch.row.astype(np.int64), device=self.device)
        cols = torch.as_tensor(batch.col.astype(np.int64), device=self.device)
        theta = self._tensor(batch.theta)

        self.model.train()
        self.optimizer.zero_grad(set_to_none=True)
        total = torch.zeros((), device=self.device)
        td_errors = torch.zeros_like(target)
        for p in executed.unique().tolist():
            idx = (executed == p).nonzero().flatten()
            primitive = PRIMITIVES[p]
            maps = self.model.forward_primitive(primitive, obs[idx], None if prev_q is None else prev_q[idx])
            n = torch.arange(idx.numel(), device=self.device)
            if maps.angle is None:
                k, over_bins = self._bin_weights(primitive, theta[idx], maps.q.shape[1])
                w = weights[idx, None] * over_bins[:, :, None, None]
                q_loss = (w * F.huber_loss(maps.q, target[idx, None, None, None] * w, reduction="none")).sum(dim=(1, 2, 3))
                total = total + (importance[idx] * q_loss).sum()
                q_executed = maps.q.detach()[n, k, rows[idx], cols[idx]]
            else:
                q, w = maps.q[:, 0], weights[idx]
                q_loss = (w * F.huber_loss(q, target[idx, None, None] * w, reduction="none")).sum(dim=(1, 2))
                label = encode_angle(theta[idx], primitive)[:, :, None, None].expand_as(maps.angle)
                angle_w = (w * positive[idx, None, None])[:, None]
                angle_loss = (angle_w * F.huber_loss(maps.angle, label, reduction="none")).sum(dim=(1, 2, 3))
                total = total + (importance[idx] * (q_loss + angle_loss)).sum()
                q_executed = q.detach()[n, rows[idx], cols[idx]]
            td_errors[idx] = q_executed - target[idx]
        loss = total / len(target)
        loss.backward()
        self.optimizer.step()
        td_loss = (importance * F.huber_loss(td_errors, torch.zeros_like(td_errors), reduction="none")).mean()
        return LearnStep(float(loss.detach()), float(td_loss), td_errors.cpu().numpy())

    def state_dict(self) -> dict:
        """A snapshot of the model and optimizer (momentum buffers) state, for checkpoints: copied,
        since torch's own state dicts share tensors with the live model and optimizer."""
        return copy.deepcopy({"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict()})

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])

"""Exploration schedules for RoManNet (dissertation, chapter 6): loss-adjusted exploration (LAE) and ε-greedy.

Both share one interface: ``explore(rng)`` draws ξ ~ U[0, 1) from the caller's numpy Generator
(exactly one draw, so runs are reproducible) and says whether to explore (ξ < rate): pick an
action uniformly among the candidates instead of the greedy one. ``step(loss)`` is called once per
training iteration, after learning: LAE moves its rate with the loss, ε-greedy advances its decay.
``state_dict()`` holds only numbers and numpy arrays, for checkpoints.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

#: LAE constants: α from the dissertation; σ, β and the loss window from the public code.
LAE_ALPHA = 0.5
LAE_SIGMA = 0.33
LAE_BETA = 0.25
LAE_WINDOW = 10


def lae_f(loss: float, sigma: float = LAE_SIGMA, alpha: float = LAE_ALPHA) -> float:
    """``f(L, σ) = (1 − e^(−|αL|/σ)) / (1 + e^(−|αL|/σ))``: 0 at L = 0, rising to 1 as |L| → ∞."""
    decay = math.exp(-abs(alpha * loss) / sigma)
    return (1.0 - decay) / (1.0 + decay)


class LossAdjustedExploration:
    """LAE: the exploration rate follows the recent learning loss, ``E ← β·f(L̄, σ) + (1 − β)·E``
    with L̄ the mean of the last ``window`` losses; a well-fitted net (small loss) explores little.

    ``initial_rate`` is E before the first loss (no value is specified; 0.5 matches ε-greedy's start).
    """

    def __init__(self, *, alpha: float = LAE_ALPHA, sigma: float = LAE_SIGMA, beta: float = LAE_BETA,
                 window: int = LAE_WINDOW, initial_rate: float = 0.5):
        if not (sigma > 0 and 0 < beta <= 1 and window >= 1 and 0 <= initial_rate <= 1):
            raise ValueError(
                f"need sigma > 0, 0 < beta <= 1, window >= 1 and initial_rate in [0, 1]; got sigma={sigma}, "
                f"beta={beta}, window={window}, initial_rate={initial_rate}"
            )
        self.alpha, self.sigma, self.beta = alpha, sigma, beta
        self.rate = float(initial_rate)
        self._losses: deque[float] = deque(maxlen=window)

    def explore(self, rng: np.random.Generator) -> bool:
        """Whether to explore now: ξ < E for one draw ξ ~ U[0, 1)."""
        return bool(rng.random() < self.rate)

    def step(self, loss: float) -> float:
        """Record one training loss, update E from the mean of the last ``window`` losses, return E."""
        if not math.isfinite(loss):
            raise ValueError(f"loss must be finite, got {loss}")
        self._losses.append(float(loss))
        mean_loss = sum(self._losses) / len(self._losses)
        self.rate = self.beta * lae_f(mean_loss, self.sigma, self.alpha) + (1.0 - self.beta) * self.rate
        return self.rate

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"rate": np.float64(self.rate), "losses": np.array(self._losses, dtype=np.float64)}

    def load_state_dict(self, state: dict) -> None:
        losses = np.asarray(state["losses"], dtype=np.float64)
        if losses.ndim != 1 or losses.size > self._losses.maxlen:
            raise ValueError(f"losses must be a 1-D array of at most {self._losses.maxlen} values, got shape {losses.shape}")
        self.rate = float(state["rate"])
        self._losses = deque(losses.tolist(), maxlen=self._losses.maxlen)


class EpsilonGreedy:
    """ε-greedy with exponential decay per training iteration: ``ε_t = max(end, start·decay^t)``.

    The defaults (0.5 decaying by 0.9998 towards 0.1) are the public VPG code's schedule.
    """

    def __init__(self, start: float = 0.5, end: float = 0.1, decay: float = 0.9998):
        if not (0 <= end <= start <= 1 and 0 < decay <= 1):
            raise ValueError(f"need 0 <= end <= start <= 1 and 0 < decay <= 1; got start={start}, end={end}, decay={decay}")
        self.start, self.end, self.decay = start, end, decay
        self.steps = 0

    @property
    def rate(self) -> float:
        """ε now."""
        return max(self.end, self.start * self.decay**self.steps)

    def explore(self, rng: np.random.Generator) -> bool:
        """Whether to explore now: ξ < ε for one draw ξ ~ U[0, 1)."""
        return bool(rng.random() < self.rate)

    def step(self, loss: float | None = None) -> float:
        """Advance the schedule by one training iteration (the loss is not used) and return ε."""
        self.steps += 1
        return self.rate

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"steps": np.int64(self.steps)}

    def load_state_dict(self, state: dict) -> None:
        self.steps = int(state["steps"])

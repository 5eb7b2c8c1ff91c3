"""Rewards for RoManNet (dissertation, chapter 6): the task-progress-based Gaussian (TPG) reward and the
baseline ``R = X``.

``R_tp = W(Φ)·X·P``: W = 0.2 for push and 1 for pick and place, X = 1 when the primitive succeeded
(decided by the caller, e.g. with :mod:`drake_manip.success`), P ∈ [0, 1] the task
progress after the action, measured from the depth heightmap. A drop in progress gives 0.

``R_tpg = max(R_tp, R_tp ⊛ G)`` as a per-pixel label map. We read ``R_tp`` as an impulse map, zero
everywhere but the executed pixel a, where it holds R_tp. Convolving an impulse with a kernel
places a copy of the kernel at a: ``(R_tp·δ_a ⊛ G)(p) = R_tp·G(p − a)``. G is an anisotropic
Gaussian with *unit peak*, σ_along = 2·σ_across, the long axis along the gripper direction θ, cut to
zero beyond ``truncate`` standard deviations. With a unit peak the max with the unspread reward is
met by construction: the label is R_tp at a (the max) and R_tp·G(p − a) ≤ R_tp around it. (A
unit-sum kernel would leave neighbours only R_tp/(2π·σ_along·σ_across), about 2 % here, teaching the
net that a pixel next to a successful action is nearly worthless.) The learner uses this map as
the label of the Q map around the action pixel (see :mod:`drake_manip.rl.agent`). For nets with
a Q map per angle bin the label is spread over the neighbouring bins too, by a circular Gaussian
of unit peak (:func:`angle_spread`): a grasp that worked at θ says as much about θ ± 11° as a
pixel does about the pixel beside it.

Pixel convention (:class:`drake_manip.camera.Workspace`): row ↔ world y, col ↔ world x, so the
direction θ is the unit step (Δcol, Δrow) = (cos θ, sin θ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_manip.success import stack_height_from_depth

#: W(Φ): pushes only prepare the scene, so they earn a fifth of a pick's or a place's reward.
PRIMITIVE_WEIGHTS = {"push": 0.2, "pick": 1.0, "place": 1.0}


@dataclass(frozen=True)
class Outcome:
    """What a reward needs to know of one executed primitive: its type Φ, success X, and the task
    progress P before and after it (each in [0, 1])."""

    primitive: str
    succeeded: bool
    progress_before: float
    progress_after: float

    def __post_init__(self) -> None:
        if self.primitive not in PRIMITIVE_WEIGHTS:
            raise ValueError(f"unknown primitive {self.primitive!r}; expected one of {tuple(PRIMITIVE_WEIGHTS)}")
        for name in ("progress_before", "progress_after"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")


@dataclass(frozen=True)
class GaussianSpread:
    """The TPG kernel G: σ across the gripper direction (pixels), σ_along/σ_across, the cut-off
    radius in standard deviations (Mahalanobis distance) beyond which G is 0, and σ over angle bins
    (bins; for nets with a Q map per bin)."""

    sigma_across: float = 2.0
    ratio: float = 2.0
    truncate: float = 3.0
    sigma_bins: float = 1.0

    def __post_init__(self) -> None:
        if not (self.sigma_across > 0 and self.ratio > 0 and self.truncate > 0 and self.sigma_bins > 0):
            raise ValueError(f"GaussianSpread fields must be positive, got {self}")

    @property
    def sigma_along(self) -> float:
        """σ along the gripper direction θ (the x axis of G)."""
        return self.ratio * self.sigma_across


def stacking_progress(depth: np.ndarray, block_size: float, cell_size: float, goal_height: int) -> float:
    """Stacking progress: blocks in the tallest stack seen in the depth heightmap (cells `cell_size`
    metres square) / goal height, capped at 1."""
    if goal_height < 1:
        raise ValueError(f"goal_height must be at least 1 block, got {goal_height}")
    return min(stack_height_from_depth(depth, block_size, cell_size) / goal_height, 1.0)


def tpg_reward(outcome: Outcome) -> float:
    """``R_tp = W(Φ)·X·P`` with P the progress after the action; 0 when progress went backwards."""
    if outcome.progress_after < outcome.progress_before:
        return 0.0
    return PRIMITIVE_WEIGHTS[outcome.primitive] * float(outcome.succeeded) * outcome.progress_after


def baseline_reward(outcome: Outcome) -> float:
    """The baseline reward ``R = X``: 1 for a successful primitive, else 0."""
    return float(outcome.succeeded)


def gaussian_spread(row: int, col: int, theta: float, shape: tuple[int, int],
                    spread: GaussianSpread = GaussianSpread()) -> np.ndarray:
    """G(p − a) over an H×W map (float32): 1 at the action pixel a = (row, col), long axis along θ."""
    rows, cols = shape
    if not (0 <= row < rows and 0 <= col < cols):
        raise ValueError(f"action pixel ({row}, {col}) lies outside the {rows}×{cols} map")
    d_row = np.arange(rows, dtype=np.float64)[:, None] - row
    d_col = np.arange(cols, dtype=np.float64)[None, :] - col
    c, s = math.cos(theta), math.sin(theta)
    along = (d_col * c + d_row * s) / spread.sigma_along
    across = (d_row * c - d_col * s) / spread.sigma_across
    d2 = along**2 + across**2
    return np.where(d2 <= spread.truncate**2, np.exp(-0.5 * d2), 0.0).astype(np.float32)


def angle_spread(k: int, bins: int, spread: GaussianSpread = GaussianSpread()) -> np.ndarray:
    """The label's weights over ``bins`` angle bins (float32): 1 at bin ``k``, a Gaussian of the
    circular bin distance (bins wrap: the last neighbours the first), 0 beyond ``truncate`` σ."""
    if not 0 <= k < bins:
        raise ValueError(f"angle bin {k} lies outside 0..{bins - 1}")
    distance = np.abs(np.arange(bins) - k)
    distance = np.minimum(distance, bins - distance) / spread.sigma_bins
    return np.where(distance <= spread.truncate, np.exp(-0.5 * distance**2), 0.0).astype(np.float32)


def tpg_reward_map(r_tp: float, row: int, col: int, theta: float, shape: tuple[int, int],
                   spread: GaussianSpread = GaussianSpread()) -> np.ndarray:
    """``R_tpg = max(R_tp, R_tp ⊛ G)`` as an H×W label map: R_tp·G(p − a) (module docstring)."""
    return np.float32(r_tp) * gaussian_spread(row, col, theta, shape, spread)

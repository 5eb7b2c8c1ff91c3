"""Training and evaluation of GR-ConvNet on grasp datasets (dissertation, chapter 5).

Samples are cropped to the camera's workspace square and resized to 224², exactly as the grasp
detector sees them at run time, with random rotation and zoom during training. Recipes: v1 with
Adam at 1e-3; v2 with Ranger (RAdam + Lookahead) and "flat + cosine anneal" done twice. The
rectangle metric (angle within 30° and IoU above a threshold) scores the best grasp per image.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import torch
from torch.utils.data import Dataset

from drake_manip.datasets.transforms import affine_warp, augment_matrix
from drake_manip.grasp import IOU_THRESHOLDS, GraspRectangle, label_maps, rectangle_metric
from drake_manip.models.grconvnet import INPUT_SIZE, encode_targets
from drake_manip.models.inference import decode_maps, encode_input, half_turn_average, inpaint_depth

LR_MIN = 1e-7


@dc.dataclass(frozen=True)
class CropSpec:
    """The square (top, left, size) of the source images that the network sees."""

    top: int
    left: int
    size: int

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.left + (self.size - 1) / 2, self.top + (self.size - 1) / 2])


class GraspTrainingSet(Dataset):
    """(input C×224×224, target maps 4×224×224, rectangles in network pixels) per sample.

    With `augment`, each draw turns the crop by a random angle and zooms it by up to ±`zoom`,
    from a generator seeded by (seed, epoch, index) so a resumed run sees the same samples.
    """

    def __init__(self, dataset, crop: CropSpec, in_channels: int = 4, *, augment: bool = False,
                 zoom: float = 0.1, seed: int = 0):
        self.dataset, self.crop, self.in_channels = dataset, crop, in_channels
        self.augment, self.zoom, self.seed = augment, zoom, seed
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.dataset)

    def network_sample(self, i: int):
        """The warped GraspSample in network pixels (inputs and rectangles), before encoding."""
        sample = self.dataset[i]
        angle, factor = 0.0, self.crop.size / INPUT_SIZE
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            angle = rng.uniform(-np.pi, np.pi)
            factor *= rng.uniform(1 - self.zoom, 1 + self.zoom)
        matrix = augment_matrix(self.crop.centre, INPUT_SIZE, angle, factor)
        return affine_warp(sample, matrix, (INPUT_SIZE, INPUT_SIZE))

    def __getitem__(self, i: int):
        s = self.network_sample(i)
        depth = inpaint_depth(s.depth) if self.in_channels != 3 else None
        x = encode_input(s.rgb if self.in_channels != 1 else None, depth, self.in_channels)
        rects = [GraspRectangle(r) for r in s.rectangles if _inside(r)]
        q, angle, width = label_maps(rects, (INPUT_SIZE, INPUT_SIZE))
        target = torch.cat(encode_targets(*(torch.from_numpy(m)[None] for m in (q, angle, width))))
        corners = np.array([r.corners for r in rects], dtype=np.float32).reshape(-1, 4, 2)
        return torch.from_numpy(x), target, corners


def _inside(corners: np.ndarray) -> bool:
    return bool(np.all((corners >= 0) & (corners <= INPUT_SIZE - 1)))


def collate(batch):
    """Stack inputs and targets; keep each sample's rectangles as its own array."""
    xs, ys, rects = zip(*batch)
    return torch.stack(xs), torch.stack(ys), list(rects)


class Lookahead(torch.optim.Optimizer):
    """Lookahead (k fast steps, then slow weights move `alpha` toward the fast ones) around an
    inner optimiser; with RAdam inside this is the Ranger optimiser of GR-ConvNet v2."""

    def __init__(self, inner: torch.optim.Optimizer, k: int = 6, alpha: float = 0.5):
        self.inner, self.k, self.alpha = inner, k, alpha
        self.param_groups = inner.param_groups
        self.defaults = inner.defaults
        self.state = inner.state
        self._steps = 0
        self._slow = [p.detach().clone() for g in self.param_groups for p in g["params"]]

    def step(self, closure=None):
        loss = self.inner.step(closure)
        self._steps += 1
        if self._steps % self.k == 0:
            params = [p for g in self.param_groups for p in g["params"]]
            with torch.no_grad():
                for slow, fast in zip(self._slow, params):
                    slow.add_(fast - slow, alpha=self.alpha)
                    fast.copy_(slow)
        return loss

    def zero_grad(self, set_to_none: bool = True):
        self.inner.zero_grad(set_to_none=set_to_none)

    def state_dict(self):
        return {"inner": self.inner.state_dict(), "slow": self._slow, "steps": self._steps}

    def load_state_dict(self, state):
        self.inner.load_state_dict(state["inner"])
        self._steps = int(state["steps"])
        with torch.no_grad():
            for mine, saved in zip(self._slow, state["slow"]):
                mine.copy_(saved)


def make_optimizer(model: torch.nn.Module, version: int, lr: float) -> torch.optim.Optimizer:
    """v1: Adam; v2: Ranger (RAdam wrapped in Lookahead)."""
    if version == 1:
        return torch.optim.Adam(model.parameters(), lr=lr)
    return Lookahead(torch.optim.RAdam(model.parameters(), lr=lr))


def learning_rate(step: int, total: int, lr: float, version: int, *, cycles: int = 2,
                  flat_fraction: float = 0.5) -> float:
    """v2's "flat + cosine anneal" done `cycles` times (v1: constant)."""
    if version == 1:
        return lr
    length = max(1, math.ceil(total / cycles))
    s = (step % length) / length
    if s < flat_fraction:
        return lr
    t = (s - flat_fraction) / (1 - flat_fraction)
    return LR_MIN + 0.5 * (lr - LR_MIN) * (1 + math.cos(math.pi * t))


def set_lr(optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr


def best_rectangle(maps: np.ndarray, jaw_pixels: float | None = None) -> GraspRectangle:
    """The rectangle of the argmax-Q grasp from raw network maps (4×224×224)."""
    q, angle, width = decode_maps(maps)
    row, col = np.unravel_index(np.argmax(q), q.shape)
    w = float(max(width[row, col], 1.0))
    length = jaw_pixels if jaw_pixels is not None else w / 2
    return GraspRectangle.from_grasp((float(col), float(row)), float(angle[row, col]), w, length)


@torch.no_grad()
def evaluate(model, loader, device, jaw_pixels: float | None = None, average_half_turn: bool = False) -> dict:
    """Rectangle-metric accuracy at each IoU threshold, over every image of `loader`; with
    `average_half_turn` the maps are averaged with those of the input turned 180° (as the
    detector's option of that name; the loss stays that of the plain prediction)."""
    model.eval()
    correct = {t: 0 for t in IOU_THRESHOLDS}
    n, loss_sum = 0, 0.0
    from drake_manip.models.grconvnet import compute_loss

    for x, y, rects in loader:
        x = x.to(device)
        pred = model(x)
        loss_sum += float(compute_loss(pred, y.to(device).split(1, dim=1))[0]) * len(x)
        maps = torch.cat(pred, dim=1).cpu().numpy()
        if average_half_turn:
            maps = half_turn_average(model, x, maps)
        for m, truth in zip(maps, rects):
            n += 1
            if len(truth) == 0:
                continue
            guess = best_rectangle(m, jaw_pixels)
            truths = [GraspRectangle(r) for r in truth]
            for t in IOU_THRESHOLDS:
                correct[t] += rectangle_metric(guess, truths, iou_threshold=t)
    return {"images": n, "loss": loss_sum / max(n, 1),
            **{f"iou_{t:.2f}": correct[t] / max(n, 1) for t in IOU_THRESHOLDS}}

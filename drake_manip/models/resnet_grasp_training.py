"""Training and evaluation of the chapter-4 grasp predictors: the two-stage SGD schedule, the
linear-SVM baselines and the rectangle metric of one predicted grasp per image.

Stage 1 trains only the new fully connected layers with the backbone frozen. A frozen backbone
gives an image the same features every epoch, so they are computed once, for `views` augmented
views of each image, after one pass that sets the batch-norm statistics of the (untrained)
backbone on the training images. Stage 2 trains everything end to end, with the learning rate
cut on a plateau of the validation loss.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from drake_manip.datasets.transforms import affine_warp, augment_matrix
from drake_manip.grasp import IOU_THRESHOLDS, GraspRectangle, rectangle_metric
from drake_manip.models.inference import inpaint_depth
from drake_manip.models.resnet_grasp import (
    CROP_SIZE,
    INPUT_SIZE,
    decode_grasp,
    encode_grasp,
    encode_views,
    model_inputs,
    object_square,
)


class GraspImageSet(Dataset):
    """(views, target, rectangles) per sample: the three encoded inputs (:func:`encode_views`) of
    the `crop_size` square centred on the object, resized to `size`; the 6-number target of one
    labelled rectangle drawn at random; every labelled rectangle inside, in network pixels.

    `window` (top, left, size) is the camera's workspace square searched for the object. With
    `augment` each draw turns the square by a random angle, zooms it by up to ±`zoom` and moves
    it by up to `shift` pixels. Draws come from a generator seeded by (seed, epoch, index), so a
    resumed run sees the same samples.
    """

    def __init__(self, dataset, window: tuple[int, int, int], *, size: int = INPUT_SIZE,
                 crop_size: int = CROP_SIZE, augment: bool = False, zoom: float = 0.1, shift: float = 10.0,
                 seed: int = 0):
        self.dataset, self.window, self.size, self.crop_size = dataset, tuple(window), size, crop_size
        self.augment, self.zoom, self.shift, self.seed = augment, zoom, shift, seed
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.dataset)

    def network_sample(self, i: int):
        """The sample warped into network pixels (images and rectangles), before encoding."""
        rng = np.random.default_rng([self.seed, self.epoch, i])
        moves = {}
        if self.augment:
            moves = {"shift": rng.uniform(-self.shift, self.shift, size=2), "angle": rng.uniform(-np.pi, np.pi),
                     "zoom": rng.uniform(1 - self.zoom, 1 + self.zoom)}
        sample, _ = object_square(self.dataset[i], self.window, self.size, self.crop_size, **moves)
        return sample, rng

    def __getitem__(self, i: int):
        sample, rng = self.network_sample(i)
        centres = sample.rectangles.mean(axis=1)
        inside = sample.rectangles[np.all((centres >= 0) & (centres <= self.size - 1), axis=1)]
        if not len(inside):
            raise ValueError(f"sample {i} ({sample.image_id}): no labelled rectangle is centred inside its "
                             f"{self.crop_size}-pixel object square")
        views = encode_views(sample.rgb, inpaint_depth(sample.depth))
        target = encode_grasp(GraspRectangle(inside[rng.integers(len(inside))]), self.size)
        corners = np.array(inside, dtype=np.float32).reshape(-1, 4, 2)
        return {k: torch.from_numpy(v) for k, v in views.items()}, torch.from_numpy(target), corners


def collate(batch):
    """Stack views and targets; keep each sample's rectangles as its own array."""
    views, targets, rects = zip(*batch)
    return {k: torch.stack([v[k] for v in views]) for k in views[0]}, torch.stack(targets), list(rects)


def accuracy(predictions: np.ndarray, rectangles: list[np.ndarray], size: int) -> dict[str, float]:
    """Rectangle-metric accuracy (angle within 30°, IoU above each threshold) of one predicted
    grasp per image (rows of network outputs) against that image's labelled rectangles; a
    non-finite output (a diverged model) is a miss."""
    correct = {t: 0 for t in IOU_THRESHOLDS}
    for output, truth in zip(predictions, rectangles):
        if not np.all(np.isfinite(output)):
            continue
        guess = decode_grasp(output, size)
        truths = [GraspRectangle(r) for r in truth]
        for t in IOU_THRESHOLDS:
            correct[t] += rectangle_metric(guess, truths, iou_threshold=t)
    n = max(len(rectangles), 1)
    return {f"iou_{t:.2f}": correct[t] / n for t in IOU_THRESHOLDS}


@torch.no_grad()
def predict(model: nn.Module, loader: DataLoader, device="cpu") -> tuple[np.ndarray, np.ndarray, list]:
    """(outputs, targets, rectangles) of every sample of `loader`, the model in eval mode."""
    model.eval()
    outputs, targets, rects = [], [], []
    for views, target, corners in loader:
        views = {k: v.to(device) for k, v in views.items()}
        outputs.append(model(*model_inputs(model, views)).cpu().numpy())
        targets.append(target.numpy())
        rects += corners
    return np.concatenate(outputs), np.concatenate(targets), rects


def evaluate(model: nn.Module, loader: DataLoader, device="cpu") -> dict:
    """MSE loss and rectangle-metric accuracy of `model` on every image of `loader`."""
    outputs, targets, rects = predict(model, loader, device)
    size = loader.dataset.size
    return {"images": len(rects), "loss": float(np.mean((outputs - targets) ** 2)), **accuracy(outputs, rects, size)}


@torch.no_grad()
def calibrate_batch_norm(model: nn.Module, loader: DataLoader, device="cpu") -> None:
    """Set every batch-norm layer's running statistics to their average over `loader` (one pass in
    training mode, no parameter changed): an untrained backbone's features then have the scale
    that stage 1 trains the head on."""
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    saved = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the pass
    model.train()
    for views, _, _ in tqdm(loader, desc="batch-norm statistics", unit="batch", leave=False):
        views = {k: v.to(device) for k, v in views.items()}
        model.features(*model_inputs(model, views))
    for m, momentum in zip(norms, saved):
        m.momentum = momentum
    model.eval()


@torch.no_grad()
def extract_features(model: nn.Module, data: GraspImageSet, views: int = 1, batch_size: int = 32,
                     device="cpu") -> tuple[np.ndarray, np.ndarray]:
    """Backbone features and targets of `views` draws of every sample (epochs 0..views-1 of
    `data`'s augmentation), the model in eval mode."""
    model.eval()
    features, targets = [], []
    for view in range(views):
        data.epoch = view
        loader = DataLoader(data, batch_size=batch_size, collate_fn=collate)
        for batch, target, _ in tqdm(loader, desc=f"features, view {view + 1}/{views}", unit="batch", leave=False):
            batch = {k: v.to(device) for k, v in batch.items()}
            features.append(model.features(*model_inputs(model, batch)).cpu().numpy())
            targets.append(target.numpy())
    return np.concatenate(features), np.concatenate(targets)


def sgd(parameters, lr: float, momentum: float = 0.9) -> torch.optim.SGD:
    return torch.optim.SGD(parameters, lr=lr, momentum=momentum)


def decayed_lr(lr: float, decay: float, step: int) -> float:
    """Time-based decay lr / (1 + decay · step), the SGD "decay" of the dissertation's schedule."""
    return lr / (1.0 + decay * step)


def classification_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the graspability logits against 0/1 labels (softmax over two classes)."""
    return F.cross_entropy(logits, labels.long())


@torch.no_grad()
def start_at_mean(model: nn.Module, targets: np.ndarray) -> None:
    """Set the bias of the head's output layer to the mean of `targets` (rows of encoded grasps), so
    stage 1 starts from the training set's mean grasp and learns how each image differs from it."""
    output = [m for m in model.head.modules() if isinstance(m, nn.Linear)][-1]
    mean = np.asarray(targets, dtype=np.float32).mean(axis=0)
    if mean.shape != (output.out_features,):
        raise ValueError(f"targets must be rows of {output.out_features} numbers, got shape {np.shape(targets)}")
    output.bias.copy_(torch.from_numpy(mean))


def train_head(model: nn.Module, features: np.ndarray, targets: np.ndarray, *, epochs: int, lr: float,
               decay: float = 1e-6, momentum: float = 0.9, batch_size: int = 32, seed: int = 0,
               loss_fn=F.mse_loss) -> list[float]:
    """Stage 1: the head alone on cached backbone features, SGD with time-based decay, MSE (or
    `loss_fn`); the mean training loss of each epoch."""
    x, y = torch.from_numpy(features).float(), torch.from_numpy(targets).float()
    optimizer = sgd(model.head.parameters(), lr, momentum)
    generator = torch.Generator().manual_seed(seed)
    model.head.train()
    losses, step = [], 0
    for _ in range(epochs):
        order, total = torch.randperm(len(x), generator=generator), 0.0
        for start in range(0, len(x), batch_size):
            index = order[start:start + batch_size]
            for group in optimizer.param_groups:
                group["lr"] = decayed_lr(lr, decay, step)
            loss = loss_fn(model.head(x[index]), y[index])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            step += 1
            total += loss.item() * len(index)
        losses.append(total / len(x))
    model.eval()
    return losses


def train_epoch(model: nn.Module, loader: DataLoader, optimizer: torch.optim.Optimizer, device="cpu",
                desc: str = "stage 2", loss_fn=F.mse_loss) -> float:
    """Stage 2: one end-to-end epoch (MSE or `loss_fn`, every parameter); the mean training loss."""
    model.train()
    total, seen = 0.0, 0
    bar = tqdm(loader, desc=desc, unit="batch")
    for views, target, _ in bar:
        views = {k: v.to(device) for k, v in views.items()}
        loss = loss_fn(model(*model_inputs(model, views)), target.to(device))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        total += loss.item() * len(target)
        seen += len(target)
        bar.set_postfix(loss=f"{loss.item():.4f}")
    return total / max(seen, 1)


def fit_svm(features: np.ndarray, targets: np.ndarray, C: float = 1.0, seed: int = 0):
    """The linear-SVM baseline: one LinearSVR per output on standardised features."""
    from sklearn.multioutput import MultiOutputRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import LinearSVR

    svr = LinearSVR(C=C, epsilon=0.0, loss="squared_epsilon_insensitive", dual=False, max_iter=5000,
                    random_state=seed)
    return MultiOutputRegressor(make_pipeline(StandardScaler(), svr)).fit(features, targets)


class GraspabilitySet(Dataset):
    """(views, label) per draw for the graspability classifier: the `size`-pixel square of twice a
    rectangle's opening, centred on it and turned so its grasp axis runs along the image x axis;
    label 1 for a labelled rectangle, 0 for one moved off the labels (shifted by 0.5 to 1.5
    openings or turned by 45° to 90°, kept only when the rectangle metric matches no label).
    Draw `i` is image `i // 2`, a positive when `i` is even; seeded by (seed, epoch, i)."""

    def __init__(self, dataset, *, size: int = INPUT_SIZE, seed: int = 0):
        self.dataset, self.size, self.seed = dataset, size, seed
        self.epoch = 0

    def __len__(self) -> int:
        return 2 * len(self.dataset)

    def rectangle(self, sample, positive: bool, rng: np.random.Generator) -> GraspRectangle:
        """A labelled rectangle of `sample`, or one moved off every label."""
        truths = [GraspRectangle(r) for r in sample.rectangles]
        chosen = truths[rng.integers(len(truths))]
        if positive:
            return chosen
        for _ in range(100):
            centre, angle = chosen.center, chosen.angle
            if rng.random() < 0.5:
                direction = rng.uniform(-np.pi, np.pi)
                centre = centre + rng.uniform(0.5, 1.5) * chosen.width * np.array([np.cos(direction), np.sin(direction)])
            else:
                angle = angle + rng.choice([-1, 1]) * rng.uniform(np.pi / 4, np.pi / 2)
            moved = GraspRectangle.from_grasp(centre, float(angle), chosen.width, chosen.length)
            if not rectangle_metric(moved, truths):
                return moved
        raise ValueError(f"{sample.image_id}: no rectangle off the labels found in 100 draws")

    def __getitem__(self, i: int):
        sample = self.dataset[i // 2]
        rng = np.random.default_rng([self.seed, self.epoch, i])
        rect = self.rectangle(sample, i % 2 == 0, rng)
        matrix = augment_matrix(rect.center, self.size, -rect.angle, 2 * rect.width / self.size)
        patch = affine_warp(sample, matrix, (self.size, self.size))
        views = encode_views(patch.rgb, inpaint_depth(patch.depth))
        return {k: torch.from_numpy(v) for k, v in views.items()}, torch.tensor(float(i % 2 == 0)), np.zeros((0, 4, 2))


@torch.no_grad()
def classification_accuracy(model: nn.Module, loader: DataLoader, device="cpu") -> dict:
    """Share of draws whose most probable class is their label, overall and per class."""
    model.eval()
    hits, labels = [], []
    for views, label, _ in loader:
        views = {k: v.to(device) for k, v in views.items()}
        hits.append((model(*model_inputs(model, views)).argmax(dim=1).cpu() == label.long()).numpy())
        labels.append(label.numpy())
    hits, labels = np.concatenate(hits), np.concatenate(labels)
    return {"draws": len(hits), "accuracy": float(hits.mean()), "positives": float(hits[labels == 1].mean()),
            "negatives": float(hits[labels == 0].mean())}

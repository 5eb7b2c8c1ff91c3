"""The grasp predictors of the dissertation's chapter 4: one 5-D grasp (x, y, θ, h, w) per image.

- :class:`UniModalGraspNet`: a ResNet-50 on one 3-channel image (RGB, or RGD: blue replaced by
  rescaled depth); its last fully connected layer replaced by two, ReLU and dropout after the first,
  on the pooled features L2-normalised as the multi-modal model's are.
- :class:`MultiModalGraspNet`: two backbones (RGB; depth as gray repeated to 3 channels), their
  pooled features L2-normalised and concatenated, then three fully connected layers with ReLU and
  dropout after the first two. ``backbone="vgg16"`` gives the VGG16 variant.
- :class:`GraspabilityNet`: the multi-modal model with a 2-way softmax head: is this rectangle graspable?

Backbones are written here in plain torch (bottleneck ResNet-50, blocks [3, 4, 6, 3]; VGG16's 13
convolutions) and trained from scratch: no package we can install offline ships ImageNet weights.
The grasp is regressed as 6 numbers (:func:`encode_grasp`): centre and size divided by the image
side, and the angle as (cos 2θ, sin 2θ), which is continuous across the half-turn symmetry where a
raw θ jumps from +90° to -90°.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from drake_manip.datasets.transforms import affine_warp, augment_matrix
from drake_manip.grasp import GraspRectangle
from drake_manip.models.inference import normalise_rgb
from drake_manip.models.weights import WeightsError, read_safetensors, write_model

#: Output size of the regressors: x, y, cos 2θ, sin 2θ, h (jaw), w (opening).
GRASP_OUTPUTS = 6
BACKBONES = ("resnet50", "vgg16")
#: Value of the ``format`` metadata field of these models' weight files.
FORMAT = "drake_manip.resnet_grasp"
MODALITIES = ("rgb", "rgd")
#: What the uni-modal model does to its pooled features before the head: "l2" scales them to unit
#: norm (raw ones, about 0.3 each over 2048 dimensions, left SGD's head at 1e-3 far from even the
#: mean grasp after 30 epochs); "none" is what files written before that had (no field in them).
FEATURE_NORMS = ("l2", "none")
RESNET50_BLOCKS = (3, 4, 6, 3)
#: Network input side (pixels; 64, what the CPU here allowed, not the dissertation's 224) and the side
#: of the object-centred square of the camera image it shows.
INPUT_SIZE = 64
CROP_SIZE = 224
#: Pixels standing at least this much (m) above the table's median depth belong to the object.
ABOVE_TABLE = 0.01
#: VGG16 configuration D: output channels of each 3x3 convolution, "M" a 2x2 max-pool.
VGG16_LAYERS = (64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512, "M")


class Bottleneck(nn.Module):
    """ResNet bottleneck: 1x1 reduce, 3x3 (carrying the stride), 1x1 expand by 4, plus the shortcut."""

    expansion = 4

    def __init__(self, in_channels: int, width: int, stride: int = 1):
        super().__init__()
        out = width * self.expansion
        self.conv1 = nn.Conv2d(in_channels, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, out, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out)
        self.shortcut = None
        if stride != 1 or in_channels != out:
            self.shortcut = nn.Sequential(nn.Conv2d(in_channels, out, 1, stride=stride, bias=False),
                                          nn.BatchNorm2d(out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = F.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return F.relu(y + (x if self.shortcut is None else self.shortcut(x)))


class ResNet50(nn.Module):
    """ResNet-50 without its classifier: 3-channel image in, 2048 globally average-pooled features out."""

    features = 2048

    def __init__(self):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False), nn.BatchNorm2d(64),
                                  nn.ReLU(inplace=True), nn.MaxPool2d(3, stride=2, padding=1))
        stages, channels = [], 64
        for i, blocks in enumerate(RESNET50_BLOCKS):
            width = 64 * 2**i
            layers = []
            for b in range(blocks):
                layers.append(Bottleneck(channels, width, stride=2 if b == 0 and i > 0 else 1))
                channels = width * Bottleneck.expansion
            stages.append(nn.Sequential(*layers))
        self.stages = nn.Sequential(*stages)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        for block in self.modules():  # each residual branch starts as zero: the block starts as identity
            if isinstance(block, Bottleneck):
                nn.init.zeros_(block.bn3.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.flatten(F.adaptive_avg_pool2d(self.stages(self.stem(x)), 1), 1)


class VGG16(nn.Module):
    """VGG16's 13 convolutions (with batch norm, for training from scratch), 512 pooled features out."""

    features = 512

    def __init__(self):
        super().__init__()
        layers, channels = [], 3
        for spec in VGG16_LAYERS:
            if spec == "M":
                layers.append(nn.MaxPool2d(2))
            else:
                layers += [nn.Conv2d(channels, spec, 3, padding=1, bias=False), nn.BatchNorm2d(spec),
                           nn.ReLU(inplace=True)]
                channels = spec
        self.body = nn.Sequential(*layers)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.flatten(F.adaptive_avg_pool2d(self.body(x), 1), 1)


def make_backbone(name: str) -> nn.Module:
    """A backbone of BACKBONES by name, freshly initialised."""
    if name == "resnet50":
        return ResNet50()
    if name == "vgg16":
        return VGG16()
    raise ValueError(f"backbone must be one of {BACKBONES}, got {name!r}")


def fully_connected(sizes: list[int], dropout: float) -> nn.Sequential:
    """Linear layers through `sizes`, ReLU and dropout after every one but the last; Xavier init."""
    layers = []
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
        linear = nn.Linear(n_in, n_out)
        nn.init.xavier_uniform_(linear.weight)
        nn.init.zeros_(linear.bias)
        layers.append(linear)
        if i < len(sizes) - 2:
            layers += [nn.ReLU(inplace=True), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


def _check_input(x: torch.Tensor, name: str) -> None:
    if x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(f"{name} must be a batch N x 3 x H x W, got shape {tuple(x.shape)}")


class UniModalGraspNet(nn.Module):
    """One backbone on a 3-channel image (RGB or RGD), its features normalised by `feature_norm`
    (FEATURE_NORMS), then FC-ReLU-dropout-FC to the grasp."""

    def __init__(self, modality: str = "rgb", hidden: int = 512, dropout: float = 0.5,
                 backbone: str = "resnet50", feature_norm: str = "l2"):
        super().__init__()
        if modality not in MODALITIES:
            raise ValueError(f"modality must be one of {MODALITIES}, got {modality!r}")
        if feature_norm not in FEATURE_NORMS:
            raise ValueError(f"feature_norm must be one of {FEATURE_NORMS}, got {feature_norm!r}")
        self.config = {"kind": "uni", "modality": modality, "hidden": hidden, "dropout": dropout,
                       "backbone": backbone, "feature_norm": feature_norm}
        self.backbone = make_backbone(backbone)
        self.head = fully_connected([self.backbone.features, hidden, GRASP_OUTPUTS], dropout)

    def features(self, image: torch.Tensor) -> torch.Tensor:
        """The backbone's pooled features, normalised as the head sees them (the SVM baseline's input)."""
        _check_input(image, "image")
        features = self.backbone(image)
        return F.normalize(features, dim=1) if self.config["feature_norm"] == "l2" else features

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(image))


class MultiModalGraspNet(nn.Module):
    """An RGB backbone and a depth backbone; L2-normalised features concatenated, then three FC layers."""

    def __init__(self, hidden: tuple[int, int] = (512, 512), dropout: float = 0.5, backbone: str = "resnet50",
                 outputs: int = GRASP_OUTPUTS):
        super().__init__()
        self.config = {"kind": "multi", "hidden": list(hidden), "dropout": dropout, "backbone": backbone,
                       "outputs": outputs}
        self.rgb_backbone = make_backbone(backbone)
        self.depth_backbone = make_backbone(backbone)
        self.head = fully_connected([2 * self.rgb_backbone.features, *hidden, outputs], dropout)

    def features(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """Both backbones' features, each L2-normalised, concatenated (the SVM baseline's input)."""
        _check_input(rgb, "rgb")
        _check_input(depth, "depth")
        if rgb.shape != depth.shape:
            raise ValueError(f"rgb and depth batches must match, got {tuple(rgb.shape)} and {tuple(depth.shape)}")
        return torch.cat([F.normalize(self.rgb_backbone(rgb), dim=1),
                          F.normalize(self.depth_backbone(depth), dim=1)], dim=1)

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(rgb, depth))


class GraspabilityNet(MultiModalGraspNet):
    """The multi-modal model with a binary head: logits (not graspable, graspable) of the image
    patch under a rectangle; :meth:`probability` applies the softmax."""

    def __init__(self, hidden: tuple[int, int] = (512, 512), dropout: float = 0.5, backbone: str = "resnet50"):
        super().__init__(hidden, dropout, backbone, outputs=2)
        self.config["kind"] = "graspability"

    def probability(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """P(graspable) of each patch, from the softmax over the two logits."""
        return torch.softmax(self(rgb, depth), dim=1)[:, 1]


def encode_grasp(rectangle: GraspRectangle, size: int) -> np.ndarray:
    """The regression target of a rectangle in a `size`-pixel square image: x/size, y/size,
    cos 2θ, sin 2θ, jaw/size, opening/size."""
    x, y = rectangle.center
    theta = rectangle.angle
    return np.array([x / size, y / size, np.cos(2 * theta), np.sin(2 * theta),
                     rectangle.length / size, rectangle.width / size], dtype=np.float32)


def decode_grasp(output: np.ndarray, size: int) -> GraspRectangle:
    """The rectangle a 6-number network output describes, in pixels of a `size`-pixel square image
    (sizes floored at one pixel, the angle recovered as atan2(sin 2θ, cos 2θ) / 2)."""
    output = np.asarray(output, dtype=np.float64)
    if output.shape != (GRASP_OUTPUTS,):
        raise ValueError(f"a grasp output has {GRASP_OUTPUTS} numbers, got shape {output.shape}")
    x, y, c, s, jaw, opening = output
    theta = 0.5 * np.arctan2(s, c)
    return GraspRectangle.from_grasp((x * size, y * size), float(theta), max(opening * size, 1.0),
                                     max(jaw * size, 1.0))


def object_centre(depth: np.ndarray, window: tuple[int, int, int]) -> np.ndarray:
    """(x, y) of the centroid of the pixels of the square `window` (top, left, size) of `depth`
    that stand ABOVE_TABLE nearer the camera than the window's median (the table), or the
    window's centre when none does. The predictors see a square centred there, as Cornell's
    images are centred on their object."""
    top, left, size = window
    patch = depth[top:top + size, left:left + size]
    valid = np.isfinite(patch) & (patch > 0)
    if not valid.any():
        raise ValueError(f"the depth window (top={top}, left={left}, size={size}) has no valid pixel")
    rows, cols = np.nonzero(valid & (patch < np.median(patch[valid]) - ABOVE_TABLE))
    if len(rows) == 0:
        return np.array([left + (size - 1) / 2, top + (size - 1) / 2])
    return np.array([left + cols.mean(), top + rows.mean()])


def object_square(sample, window: tuple[int, int, int], size: int = INPUT_SIZE, crop_size: int = CROP_SIZE, *,
                  shift=(0.0, 0.0), angle: float = 0.0, zoom: float = 1.0):
    """`sample` (a GraspSample) warped to the `size`-pixel network square showing the `crop_size`
    square centred on its object (moved by `shift` pixels, turned by `angle`, zoomed by `zoom`),
    and the 2x3 matrix from original to network pixels. Training and the detector both use it."""
    centre = object_centre(sample.depth, window) + np.asarray(shift, dtype=np.float64)
    matrix = augment_matrix(centre, size, angle, zoom * crop_size / size)
    return affine_warp(sample, matrix, (size, size)), matrix


def encode_views(rgb: np.ndarray, depth: np.ndarray) -> dict[str, np.ndarray]:
    """The three 3 x H x W float32 inputs of one square image at network size: ``rgb``
    (normalised colour), ``rgd`` (blue replaced by the rescaled depth, then zero-mean) and
    ``depth`` (the rescaled depth as gray, repeated to 3 channels, zero-mean). Rescaled depth is
    1 at the nearest pixel and 0 at the farthest; `depth` (m) must be hole-free."""
    if not np.all(np.isfinite(depth)):
        raise ValueError("depth has NaN or infinite pixels; fill them with inpaint_depth first")
    near, far = float(depth.min()), float(depth.max())
    gray = ((far - depth) / max(far - near, 1e-6)).astype(np.float32)
    rgd = np.concatenate([rgb[..., :2].astype(np.float32) / 255.0, gray[..., None]], axis=2)
    rgd -= rgd.mean()
    return {"rgb": np.ascontiguousarray(normalise_rgb(rgb).transpose(2, 0, 1)),
            "rgd": np.ascontiguousarray(rgd.transpose(2, 0, 1)),
            "depth": np.repeat((gray - gray.mean())[None], 3, axis=0)}


def model_inputs(model: nn.Module, views: dict[str, torch.Tensor]) -> tuple[torch.Tensor, ...]:
    """The batches of `views` (see encode_views) that `model` takes, in its argument order."""
    if model.config["kind"] == "uni":
        return (views[model.config["modality"]],)
    return views["rgb"], views["depth"]


def build_model(kind: str, **config) -> nn.Module:
    """A model of `kind` ("uni", "multi" or "graspability") from its ``config`` fields."""
    classes = {"uni": UniModalGraspNet, "multi": MultiModalGraspNet, "graspability": GraspabilityNet}
    if kind not in classes:
        raise ValueError(f"kind must be one of {sorted(classes)}, got {kind!r}")
    if "hidden" in config and kind != "uni":
        config["hidden"] = tuple(config["hidden"])
    return classes[kind](**config)


def save_grasp_model(model: nn.Module, path: str | os.PathLike, metadata: dict[str, str] | None = None) -> Path:
    """Write a chapter-4 model as safetensors, its config fields in the header."""
    return write_model(model, path, FORMAT, model.config, metadata)


def load_grasp_model(path: str | os.PathLike, device: str | torch.device | None = None) -> tuple[nn.Module, dict]:
    """The model a file written by save_grasp_model describes, weights loaded strictly, in eval
    mode on `device` (CPU if None), and the file's metadata; WeightsError names the file."""
    path = Path(path)
    metadata, tensors = read_safetensors(path)
    if metadata.get("format") != FORMAT:
        raise WeightsError(f"{path}: metadata format is {metadata.get('format')!r}, expected {FORMAT!r}")
    try:
        kind = metadata["kind"]
        config = {"hidden": json.loads(metadata["hidden"]), "dropout": float(metadata["dropout"]),
                  "backbone": metadata["backbone"]}
        if kind == "uni":
            config["modality"] = metadata["modality"]
            config["feature_norm"] = metadata.get("feature_norm", "none")  # files from before the field: raw
        model = build_model(kind, **config)
    except (KeyError, ValueError, TypeError) as exc:
        raise WeightsError(f"{path}: malformed or missing architecture metadata: {exc}") from exc
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise WeightsError(f"{path}: tensors do not match the architecture {model.config}: {exc}") from exc
    return model.to(device or "cpu").eval(), metadata

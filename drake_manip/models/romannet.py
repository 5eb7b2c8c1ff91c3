"""RoManNet and PAC-RoManNet (Kumra 2022, chapter 6): one lightweight GR-ConvNet per primitive.

Each of PushNet, PickNet and PlaceNet maps the 4×224×224 RGB-D heightmap (depth first, then R, G,
B, as GR-ConvNet) to a Q map ``B×1×224×224`` and an angle map ``B×2×224×224``. PAC-RoManNet
(``pac=True``) feeds every net the previous action's Q map as a fifth input channel.

Angle representation: the angle map holds (cos mθ, sin mθ) with m = :data:`ANGLE_MULTIPLE`:
m = 2 for pick and place, whose parallel-jaw orientations θ and θ + π are the same grasp (the
encoding is π-periodic, so training θ trains its 180°-opposite too, as the dissertation asks),
and m = 1 for push, which moves 10 cm *along* θ, so θ and θ + π are different pushes. θ is
measured in the heightmap from +col (world +x) towards +row (world +y); see :func:`decode_angle`.

``angle_bins`` K > 0 replaces the angle head by a Q map per angle bin (``B×K×H×W``, bin k at
θ = k·period/K, period π for pick and place and 2π for push), as the public code's rotated
heightmaps give a Q map per rotation. A regression head learns the mean of the angles that
worked; where several did (a cube grasps at ψ and ψ + 90°, whose (cos 2θ, sin 2θ) are opposite)
that mean is no grasp at all, and failures teach it nothing. A Q per bin holds every mode, and a
failed angle lowers its own bin's Q.

The "lightweight" variant is GR-ConvNet's encoder and decoder (built by
:class:`~drake_manip.models.grconvnet.GRConvNet`, so the layer table lives in one place) with
fewer filters and residual blocks and two heads (Q, angle) instead of four.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, NamedTuple

import numpy as np
import torch
from torch import nn

from drake_manip.models.grconvnet import INPUT_SIZE, RESIDUAL_BLOCKS, GRConvNet
from drake_manip.models.weights import load_model, write_model

#: Primitive names, in the order used for stacked masks and stored action indices.
PRIMITIVES = ("push", "pick", "place")
#: m in the (cos mθ, sin mθ) angle encoding: pick and place are symmetric under θ → θ + π.
ANGLE_MULTIPLE = {"push": 1, "pick": 2, "place": 2}
#: Heights (metres above the table) are divided by this before entering the nets (5 cm → 0.5).
DEPTH_SCALE = 0.1
#: Value of the ``format`` metadata field of RoManNet weight files.
FORMAT = "drake_manip.romannet"
_ARCHITECTURE = {"channels": int, "blocks": int, "version": int, "input_size": int,
                 "pac": lambda s: {"True": True, "False": False}[s], "angle_bins": int}
#: Architecture fields added after weights were saved without them: what those weights used.
_LEGACY_ARCHITECTURE = {"angle_bins": "0"}


class PrimitiveMaps(NamedTuple):
    """One net's output: Q ``B×1×H×W`` and the angle encoding (cos mθ, sin mθ) ``B×2×H×W``; or,
    for a net with angle bins, Q ``B×K×H×W`` (one map per bin) and no angle map."""

    q: torch.Tensor
    angle: torch.Tensor | None

    @property
    def value(self) -> torch.Tensor:
        """``B×1×H×W``: each pixel's Q at its best angle (the Q map itself without angle bins)."""
        return self.q if self.angle is not None else self.q.amax(dim=1, keepdim=True)


def heightmap_to_tensor(color: np.ndarray, depth: np.ndarray) -> torch.Tensor:
    """Network input ``B×4×H×W`` float32 (depth / DEPTH_SCALE, then RGB / 255) from heightmaps.

    ``color`` is ``(B,)H×W×3`` uint8 and ``depth`` ``(B,)H×W`` heights in metres (any float dtype,
    float16 from the replay included); a single map gets a batch axis of 1.
    """
    color, depth = np.asarray(color), np.asarray(depth)
    if color.dtype != np.uint8 or color.shape[-1:] != (3,) or color.shape[:-1] != depth.shape or depth.ndim not in (2, 3):
        raise ValueError(
            f"expected color uint8 (B,)H×W×3 and depth (B,)H×W with matching H×W, got color {color.dtype} "
            f"{color.shape} and depth {depth.dtype} {depth.shape}"
        )
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth must hold heights in metres as floats, got dtype {depth.dtype}")
    if depth.ndim == 2:
        color, depth = color[None], depth[None]
    # Copies: torch refuses to share read-only arrays (the station's heightmap ports give those).
    rgb = torch.from_numpy(np.array(color, order="C")).permute(0, 3, 1, 2).float() / 255.0
    height = torch.from_numpy(np.array(depth, dtype=np.float32)).unsqueeze(1) / DEPTH_SCALE
    return torch.cat((height, rgb), dim=1)


def decode_angle(angle: torch.Tensor, primitive: str) -> torch.Tensor:
    """θ from an angle map ``(B×)2×H×W`` of (cos mθ, sin mθ).

    Push: θ in (−π, π]; pick and place: θ in (−π/2, π/2] (their θ and θ + π coincide).
    """
    m = ANGLE_MULTIPLE[primitive]
    return torch.atan2(angle[..., 1, :, :], angle[..., 0, :, :]) / m


def angle_period(primitive: str) -> float:
    """The turn after which a primitive's θ repeats: π for pick and place, 2π for push."""
    return 2 * np.pi / ANGLE_MULTIPLE[primitive]


def bin_angle(primitive: str, k: int, bins: int) -> float:
    """θ (rad) of angle bin ``k`` of ``bins`` over the primitive's period."""
    return float(k) * angle_period(primitive) / bins


def angle_bin(primitive: str, theta: float, bins: int) -> int:
    """The bin of ``bins`` nearest θ (rad), the inverse of :func:`bin_angle`."""
    period = angle_period(primitive)
    return int(round((theta % period) / (period / bins))) % bins


def encode_angle(theta: torch.Tensor, primitive: str) -> torch.Tensor:
    """(cos mθ, sin mθ) stacked on a new axis -1: the label of an executed angle θ."""
    m = ANGLE_MULTIPLE[primitive]
    return torch.stack((torch.cos(m * theta), torch.sin(m * theta)), dim=-1)


class PrimitiveNet(nn.Module):
    """A lightweight GR-ConvNet: encoder, ``blocks`` residual blocks, decoder, and a Q and an angle
    head, or (``angle_bins`` K > 0) one Q head of K maps."""

    def __init__(self, in_channels: int, channels: int, blocks: int, version: int, angle_bins: int = 0):
        super().__init__()
        if not 1 <= blocks <= RESIDUAL_BLOCKS:
            raise ValueError(f"blocks must be in [1, {RESIDUAL_BLOCKS}] (GR-ConvNet's residual stage), got {blocks}")
        if angle_bins < 0:
            raise ValueError(f"angle_bins must be 0 (an angle head) or a positive bin count, got {angle_bins}")
        # Dropout 0: dropout noise in Q would leak into the bootstrapped targets.
        base = GRConvNet(in_channels=in_channels, channels=channels, version=version, dropout=0.0)
        self.features = nn.Sequential(base.encoder, base.residual[:blocks], base.decoder)
        self.q_head = nn.Conv2d(channels, angle_bins or 1, 2)
        self.angle_head = None if angle_bins else nn.Conv2d(channels, 2, 2)

    def forward(self, x: torch.Tensor) -> PrimitiveMaps:
        features = self.features(x)
        return PrimitiveMaps(self.q_head(features), None if self.angle_head is None else self.angle_head(features))


class RoManNet(nn.Module):
    """PushNet, PickNet and PlaceNet (``nets[primitive]``); ``pac=True`` makes it PAC-RoManNet.

    ``channels`` (k) and ``blocks`` (residual blocks) set how light each net is; ``version`` picks
    GR-ConvNet's activation (1: ReLU, 2: Mish). ``input_size`` is the side of the square heightmap:
    224 for the task; GR-ConvNet's layers give same-size maps for any multiple of 4, which lets
    tests learn on small maps. ``angle_bins`` 0 gives each net an angle head (the dissertation's
    form); K > 0 a Q map per angle bin instead (module docstring).
    """

    def __init__(self, channels: int = 16, pac: bool = False, *, blocks: int = 2, version: int = 2,
                 input_size: int = INPUT_SIZE, angle_bins: int = 0):
        super().__init__()
        if not (isinstance(input_size, int) and input_size >= 8 and input_size % 4 == 0):
            raise ValueError(f"input_size must be a multiple of 4 (at least 8), got {input_size!r}")
        self.channels, self.pac, self.blocks, self.version = channels, bool(pac), blocks, version
        self.input_size, self.angle_bins = input_size, angle_bins
        in_channels = 5 if self.pac else 4
        self.nets = nn.ModuleDict({p: PrimitiveNet(in_channels, channels, blocks, version, angle_bins)
                                   for p in PRIMITIVES})
        # Channels-last weights (loading and `.to(device)` keep the layout): on one CPU thread a
        # Q map took 38 % and a learn step 27 % less time than with contiguous ones.
        self.to(memory_format=torch.channels_last)

    @property
    def config(self) -> dict[str, int | bool]:
        """Constructor arguments that rebuild this architecture (stored with saved weights)."""
        return {"channels": self.channels, "blocks": self.blocks, "version": self.version,
                "input_size": self.input_size, "pac": self.pac, "angle_bins": self.angle_bins}

    def inputs(self, obs: torch.Tensor, prev_q: torch.Tensor | None = None) -> torch.Tensor:
        """The checked net input: ``obs`` (B×4×S×S, S = input_size), plus ``prev_q`` (B×1×S×S, zeros
        when None: no previous action yet) as a fifth channel for PAC-RoManNet."""
        size = self.input_size
        expected = (4, size, size)
        if obs.ndim != 4 or tuple(obs.shape[1:]) != expected:
            raise ValueError(f"RoManNet expects obs B×{'×'.join(map(str, expected))}, got {tuple(obs.shape)}")
        if not self.pac:
            if prev_q is not None:
                raise ValueError("prev_q was given but this RoManNet has pac=False (build it with pac=True)")
            return obs
        if prev_q is None:
            prev_q = obs.new_zeros((obs.shape[0], 1, size, size))
        if tuple(prev_q.shape) != (obs.shape[0], 1, size, size):
            raise ValueError(f"prev_q must be {obs.shape[0]}×1×{size}×{size}, got {tuple(prev_q.shape)}")
        return torch.cat((obs, prev_q.to(obs.dtype)), dim=1)

    def forward_primitive(self, primitive: str, obs: torch.Tensor, prev_q: torch.Tensor | None = None) -> PrimitiveMaps:
        """One net's maps: lets a learner run (and backpropagate through) only the executed net."""
        if primitive not in self.nets:
            raise ValueError(f"unknown primitive {primitive!r}; expected one of {PRIMITIVES}")
        return self.nets[primitive](self.inputs(obs, prev_q))

    def forward(self, obs: torch.Tensor, prev_q: torch.Tensor | None = None,
                primitives=PRIMITIVES) -> dict[str, PrimitiveMaps]:
        """The maps of the nets of `primitives` (all three by default)."""
        unknown = sorted(set(primitives) - set(PRIMITIVES))
        if unknown:
            raise ValueError(f"unknown primitives {unknown}; expected a subset of {PRIMITIVES}")
        x = self.inputs(obs, prev_q)
        return {p: net(x) for p, net in self.nets.items() if p in primitives}

    def predict(self, color: np.ndarray, depth: np.ndarray, prev_q: np.ndarray | None = None,
                primitives=PRIMITIVES) -> dict[str, PrimitiveMaps]:
        """The maps of heightmaps (:func:`heightmap_to_tensor`) of the nets of `primitives` (all
        three by default: an actor skips the nets none of its candidates need), in eval mode without
        gradients on the model's device; ``prev_q`` ``(B×)H×W`` is PAC-RoManNet's previous Q map
        (None: zeros, an episode's start)."""
        device = next(self.parameters()).device
        obs = heightmap_to_tensor(color, depth).to(device)
        if prev_q is not None:
            prev_q = torch.as_tensor(np.asarray(prev_q, dtype=np.float32), device=device)
            prev_q = prev_q.reshape(obs.shape[0], 1, *prev_q.shape[-2:])
        self.eval()
        with torch.no_grad():
            return self(obs, prev_q, primitives)


class BestAction(NamedTuple):
    """The greedy action: primitive, heightmap pixel, angle θ (radians) and its Q value."""

    primitive: str
    row: int
    col: int
    theta: float
    q: float


def stack_mask(mask, shape: tuple[int, int]) -> torch.Tensor:
    """A ``3×H×W`` bool tensor (PRIMITIVES order) from None (all allowed), an H×W mask shared by
    every primitive, a 3×H×W mask, or a dict primitive → H×W (absent primitives are excluded)."""
    if mask is None:
        return torch.ones((len(PRIMITIVES), *shape), dtype=torch.bool)
    if isinstance(mask, Mapping):
        unknown = sorted(set(mask) - set(PRIMITIVES))
        if unknown:
            raise ValueError(f"mask names unknown primitives {unknown}; expected a subset of {PRIMITIVES}")
        zeros = np.zeros(shape, dtype=bool)
        mask = np.stack([np.asarray(mask.get(p, zeros)) for p in PRIMITIVES])
    mask = torch.as_tensor(np.asarray(mask))
    if mask.dtype != torch.bool:
        raise ValueError(f"mask must be boolean, got {mask.dtype}")
    if tuple(mask.shape) == tuple(shape):
        mask = mask.expand(len(PRIMITIVES), *shape)
    if tuple(mask.shape) != (len(PRIMITIVES), *shape):
        raise ValueError(f"mask must be {shape} or {(len(PRIMITIVES), *shape)}, got {tuple(mask.shape)}")
    return mask


def best_action(outputs: Mapping[str, PrimitiveMaps], mask=None) -> BestAction:
    """Argmax over the Q maps of one observation (batch 1), restricted to ``mask``
    (see :func:`stack_mask`) and to the primitives ``outputs`` holds; θ is read from the chosen
    net's angle map at the chosen pixel, or is the best bin's angle for a net with angle bins."""
    if not outputs:
        raise ValueError("best_action needs the maps of at least one primitive")
    some = next(iter(outputs.values())).value.detach()
    if some.shape[:2] != (1, 1):
        raise ValueError(f"best_action expects outputs of one observation (B×1×H×W with B = 1), got {tuple(some.shape)}")
    absent = torch.full(some.shape[2:], -torch.inf)
    q = torch.stack([outputs[p].value.detach()[0, 0].cpu() if p in outputs else absent for p in PRIMITIVES])
    allowed = stack_mask(mask, tuple(q.shape[1:]))
    if not allowed.any():
        raise ValueError("mask excludes every action")
    index = int(torch.where(allowed, q, -torch.inf).argmax())
    p, row, col = np.unravel_index(index, tuple(q.shape))
    primitive = PRIMITIVES[p]
    maps = outputs[primitive]
    if maps.angle is None:
        theta = bin_angle(primitive, int(maps.q[0, :, row, col].argmax()), maps.q.shape[1])
    else:
        theta = float(decode_angle(maps.angle[0, :, row : row + 1, col : col + 1].detach().cpu(), primitive))
    return BestAction(primitive, int(row), int(col), theta, float(q[p, row, col]))


def save_romannet(model: RoManNet, path: str | os.PathLike, metadata: Mapping[str, str] | None = None) -> Path:
    """Write ``model``'s weights and architecture (plus string ``metadata``) as safetensors, atomically."""
    if not isinstance(model, RoManNet):
        raise TypeError(f"save_romannet expects a RoManNet, got {type(model).__name__}")
    return write_model(model, path, FORMAT, _ARCHITECTURE, metadata)


def load_romannet(path: str | os.PathLike, device: str | torch.device | None = None) -> RoManNet:
    """Rebuild the RoManNet described in the file's metadata, load its weights strictly, and return
    it in eval mode on ``device`` (CPU if None); failures are :class:`WeightsError` naming the file."""
    return load_model(path, FORMAT, RoManNet, _ARCHITECTURE, device, _LEGACY_ARCHITECTURE)

"""Fast inference of a GR-ConvNet on CPU (and CUDA): the eval-mode network rewritten with the same
output (batch norm folded into the convolutions, transposed convolutions as plain ones, the last
decoder layer merged with the heads), in channels-last memory, run eagerly, by torch.compile, by
ONNX Runtime, or eagerly in bfloat16.

The float32 backends return the same :class:`GraspMaps` as the eager model in eval mode, within
1e-4; ``bf16`` within bfloat16's rounding (8 significant bits: a few 1e-3 relative to the largest
activation). Each is a snapshot of the weights at the time it is built: train the model further
and build it again.
"""

from __future__ import annotations

import copy
import importlib.util
import io
import warnings
from typing import Callable

import torch
from torch import nn

from drake_manip.models.grconvnet import INPUT_SIZE, GraspMaps, GRConvNet

#: Backend names accepted by :func:`optimize_for_inference`.
BACKENDS = ("auto", "eager", "folded", "compile", "onnx", "bf16")

_CONVOLUTIONS = (nn.Conv2d, nn.ConvTranspose2d)


def _folded_conv(conv: nn.Conv2d | nn.ConvTranspose2d, bn: nn.BatchNorm2d) -> nn.Module:
    """A copy of ``conv`` whose output equals ``bn(conv(x))`` with ``bn``'s running statistics."""
    scale = bn.running_var.add(bn.eps).rsqrt()
    if bn.affine:
        scale = scale * bn.weight
    shift = -bn.running_mean * scale
    if bn.affine:
        shift = shift + bn.bias
    folded = copy.deepcopy(conv)
    weight = conv.weight.detach()
    groups = conv.groups
    if isinstance(conv, nn.ConvTranspose2d):
        # Weight is (in, out / groups, kh, kw): output channel g * (out / groups) + j sits at [g-th block, j].
        blocks = weight.reshape(groups, weight.shape[0] // groups, weight.shape[1], *weight.shape[2:])
        weight = (blocks * scale.reshape(groups, 1, -1, 1, 1)).reshape(weight.shape)
    else:
        weight = weight * scale.reshape(-1, 1, 1, 1)
    bias = conv.bias.detach() if conv.bias is not None else torch.zeros_like(bn.running_mean)
    folded.weight = nn.Parameter(weight)
    folded.bias = nn.Parameter(bias * scale + shift)
    return folded


def _foldable(conv: nn.Module, bn: nn.Module) -> bool:
    return (
        isinstance(conv, _CONVOLUTIONS)
        and isinstance(bn, nn.BatchNorm2d)
        and bn.track_running_stats
        and bn.num_features == conv.out_channels
    )


def fold_batch_norm(model: nn.Module) -> nn.Module:
    """A copy of ``model`` in eval mode where each BatchNorm2d that directly follows a Conv2d or
    ConvTranspose2d in an ``nn.Sequential`` is merged into that convolution and replaced by an
    Identity: one layer instead of two, same eval-mode output. ``model`` itself is left untouched."""
    model = copy.deepcopy(model).eval()
    with torch.no_grad():
        for module in list(model.modules()):
            if isinstance(module, nn.Sequential):
                for i in range(len(module) - 1):
                    if _foldable(module[i], module[i + 1]):
                        module[i], module[i + 1] = _folded_conv(module[i], module[i + 1]), nn.Identity()
    return model


class _SubPixelConvTranspose(nn.Module):
    """A strided ConvTranspose2d as one Conv2d that computes its s² output phases as channels,
    interleaved by a pixel shuffle and cropped to the transposed convolution's padding."""

    def __init__(self, conv: nn.Conv2d, stride: int, crop: tuple[int, int], extra: tuple[int, int]):
        super().__init__()
        self.conv, self.stride, self.crop, self.extra = conv, stride, crop, extra

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = nn.functional.pixel_shuffle(self.conv(x), self.stride)
        (top, left), (bottom, right) = self.crop, (c - e for c, e in zip(self.crop, self.extra))
        return y[..., top : y.shape[-2] - bottom, left : y.shape[-1] - right]


def _as_conv(deconv: nn.ConvTranspose2d) -> nn.Module | None:
    """A Conv2d (stride 1) or a :class:`_SubPixelConvTranspose` (stride s) equal to ``deconv``, or
    None where this rewrite does not apply (groups, dilation, unequal strides, kernels not a
    multiple of the stride). CPU libraries run plain convolutions much faster than transposed ones:
    ONNX Runtime's transposed 9×9 is several times slower than the same Conv."""
    (sy, sx), (ky, kx) = deconv.stride, deconv.kernel_size
    if (sy != sx or ky % sy or kx % sx or deconv.groups != 1 or set(deconv.dilation) != {1}
            or any(o > p for o, p in zip(deconv.output_padding, deconv.padding))):
        return None
    s, (jy, jx) = sy, (ky // sy, kx // sx)
    weight = deconv.weight.detach()  # (in, out, ky, kx); tap ky = t·s + a feeds output phase a
    phases = weight.reshape(deconv.in_channels, deconv.out_channels, jy, s, jx, s).flip(2, 4)
    conv_weight = phases.permute(1, 3, 5, 0, 2, 4).reshape(-1, deconv.in_channels, jy, jx)
    conv = nn.Conv2d(deconv.in_channels, conv_weight.shape[0], (jy, jx), bias=deconv.bias is not None,
                     device=weight.device, dtype=weight.dtype)
    conv.weight = nn.Parameter(conv_weight.contiguous())
    if deconv.bias is not None:
        conv.bias = nn.Parameter(deconv.bias.detach().repeat_interleave(s * s))
    padding = tuple(j - 1 - p for j, p in zip((jy, jx), deconv.padding))
    if s == 1 and min(padding) >= 0:  # no phases to interleave: the crop is a smaller zero padding
        conv.padding = padding
        return conv
    conv.padding = (jy - 1, jx - 1)
    return _SubPixelConvTranspose(conv, s, tuple(deconv.padding), tuple(deconv.output_padding))


def _replace_modules(model: nn.Module, replacement: Callable[[nn.Module], nn.Module | None]) -> None:
    """Swap, in place, each submodule for ``replacement(submodule)`` where that is not None."""
    for parent in list(model.modules()):
        for name, child in parent.named_children():
            new = replacement(child)
            if new is not None:
                setattr(parent, name, new)


class _Channel(nn.Module):
    """Channel ``index`` of a B×C×H×W input, kept as B×1×H×W."""

    def __init__(self, index: int):
        super().__init__()
        self.index = index

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, self.index : self.index + 1]


def _plain(conv: nn.Module) -> bool:
    """Whether ``conv`` is a Conv2d with stride 1, no dilation, no groups, a bias and numeric zero padding."""
    return (isinstance(conv, nn.Conv2d) and conv.stride == (1, 1) and conv.dilation == (1, 1) and conv.groups == 1
            and conv.bias is not None and conv.padding_mode == "zeros" and not isinstance(conv.padding, str))


class _SpaceToDepthConv(nn.Module):
    """A stride-1 Conv2d computed at half resolution: the zero-padded input pixel-unshuffled to
    4× the channels, one convolution with 4× the outputs (a kernel of ⌊k/2⌋ + 1), pixel-shuffled
    back. Same result; for few outputs it is much faster, because oneDNN and ONNX Runtime vectorise
    over output channels (k = 32: the merged 10×10 32→4 head runs as 6×6 128→16, measured 2.6×
    faster alone in ONNX Runtime despite 1.4× the multiply-adds)."""

    def __init__(self, conv: nn.Conv2d):
        super().__init__()
        weight = conv.weight.detach()
        out_channels, in_channels, ky, kx = weight.shape
        self.kernel, self.padding = (ky, kx), conv.padding
        # Output phase a reads input phase c = (a + t) mod 2 at offset n = (a + t) // 2 for tap t.
        taps = weight.new_zeros(out_channels, 2, 2, in_channels, 2, 2, ky // 2 + 1, kx // 2 + 1)
        for a in range(2):
            for t in range(ky):
                for b in range(2):
                    for u in range(kx):
                        taps[:, a, b, :, (a + t) % 2, (b + u) % 2, (a + t) // 2, (b + u) // 2] = weight[:, :, t, u]
        self.conv = nn.Conv2d(4 * in_channels, 4 * out_channels, taps.shape[-2:], bias=conv.bias is not None,
                              device=weight.device, dtype=weight.dtype)
        self.conv.weight = nn.Parameter(taps.reshape(self.conv.weight.shape))
        if conv.bias is not None:
            self.conv.bias = nn.Parameter(conv.bias.detach().repeat_interleave(4))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        (ky, kx), (py, px), (h, w) = self.kernel, self.padding, x.shape[-2:]
        out_h, out_w = h + 2 * py - ky + 1, w + 2 * px - kx + 1
        # Pad to twice the half-resolution extent that yields ⌈out / 2⌉ outputs per phase.
        bottom, right = 2 * ((out_h + 1) // 2 + ky // 2) - h - py, 2 * ((out_w + 1) // 2 + kx // 2) - w - px
        x = nn.functional.pad(x, (px, right, py, bottom))
        y = nn.functional.pixel_shuffle(self.conv(nn.functional.pixel_unshuffle(x, 2)), 2)
        return y[..., :out_h, :out_w]


def _merge_heads(model: GRConvNet) -> None:
    """In place: the decoder's last convolution and the four head convolutions that follow it,
    with nothing but (eval-mode) dropout between them, become one convolution with four outputs
    and a kernel of both sizes less one; each head then picks its channel. k = 32: a 9×9 32→32
    and four 2×2 32→1 become one 10×10 32→4, with a sixth of the multiply-adds."""
    last, heads = model.decoder[-1], [head[-1] for head in model.heads]
    passive = all(isinstance(m, (nn.Dropout, nn.Identity)) for head in model.heads for m in list(head)[:-1])
    if not (passive and _plain(last) and all(_plain(h) and h.padding == (0, 0) for h in heads)):
        return
    inner, outer = last.weight.detach(), torch.cat([h.weight.detach() for h in heads])  # (c, i, ...), (4, c, ...)
    kernel = tuple(a + b - 1 for a, b in zip(inner.shape[2:], outer.shape[2:]))
    weight = inner.new_zeros(outer.shape[0], inner.shape[1], *kernel)
    for dy in range(outer.shape[2]):  # head tap (dy, dx) reads the decoder output shifted by it
        for dx in range(outer.shape[3]):
            weight[:, :, dy : dy + inner.shape[2], dx : dx + inner.shape[3]] += torch.einsum(
                "hc,cixy->hixy", outer[:, :, dy, dx], inner
            )
    bias = torch.cat([h.bias.detach() for h in heads]) + outer.sum((2, 3)) @ last.bias.detach()
    merged = nn.Conv2d(inner.shape[1], outer.shape[0], kernel, padding=last.padding,
                       device=weight.device, dtype=weight.dtype)
    merged.weight, merged.bias = nn.Parameter(weight), nn.Parameter(bias)
    model.decoder[-1] = _SpaceToDepthConv(merged)
    model.heads = nn.ModuleList(_Channel(i) for i in range(len(heads)))


def inference_graph(model: GRConvNet) -> GRConvNet:
    """The eval-mode network rewritten for speed, with the same output: batch norm folded
    (:func:`fold_batch_norm`), transposed convolutions as convolutions, and the last decoder
    layer merged with the four heads. ``model`` itself is left untouched."""
    model = fold_batch_norm(model)
    with torch.no_grad():
        _replace_modules(model, lambda m: _as_conv(m) if isinstance(m, nn.ConvTranspose2d) else None)
        _merge_heads(model)
    return model


class _ExpMish(nn.Module):
    """Mish as x·n/(n + 2) with n = eˣ(eˣ + 2), which equals x·tanh(softplus(x)) (eˣ clamped at
    e²⁰, where the ratio is already 1 in float32): it exports to ONNX as Exp, Mul, Add and Div,
    which ONNX Runtime vectorises, instead of its scalar Softplus (a third of the run time)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e = torch.exp(torch.clamp(x, max=20.0))
        n = e * (e + 2.0)
        return x * (n / (n + 2.0))


class InferenceModel:
    """``x -> GraspMaps`` for a B×C×224×224 input on the model's device, under inference mode;
    ``backend`` names what runs it."""

    def __init__(self, run: Callable[[torch.Tensor], tuple], backend: str):
        self._run, self.backend = run, backend

    def __call__(self, x: torch.Tensor) -> GraspMaps:
        with torch.inference_mode():
            return GraspMaps(*self._run(x))

    def __repr__(self) -> str:
        return f"InferenceModel(backend={self.backend!r})"


def _channels_last(model: nn.Module) -> Callable[[torch.Tensor], tuple]:
    """``model`` in channels-last memory, fed channels-last inputs (oneDNN's and cuDNN's fast layout)."""
    model = model.to(memory_format=torch.channels_last)
    return lambda x: model(x.contiguous(memory_format=torch.channels_last))


def _compiled(model: nn.Module) -> Callable[[torch.Tensor], tuple]:
    """``model`` compiled by inductor with frozen weights (constant folding, prepacked oneDNN
    weights and fused pointwise ops on CPU), channels-last."""
    return _channels_last(torch.compile(model, options={"freezing": True}))


def _onnx_session(model: nn.Module, example: torch.Tensor) -> Callable[[torch.Tensor], tuple]:
    """``model`` exported to ONNX (batch size left free) and run by ONNX Runtime on the CPU with
    all graph optimisations, torch's thread count and no spin-waiting threads (the cores are shared)."""
    import onnxruntime as ort  # optional dependency: the `onnx` extra

    _replace_modules(model, lambda m: _ExpMish() if isinstance(m, nn.Mish) else None)
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        # The trace turns GRConvNet's input-shape check into a constant (TracerWarning), and
        # torch >= 2.9 flags this TorchScript-based exporter as legacy (DeprecationWarning).
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            model, (example,), buffer, dynamo=False, opset_version=18,
            input_names=["x"], output_names=list(GraspMaps._fields),
            dynamic_axes={name: {0: "batch"} for name in ("x", *GraspMaps._fields)},
        )
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.intra_op_num_threads = torch.get_num_threads()
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    session = ort.InferenceSession(buffer.getvalue(), options, providers=["CPUExecutionProvider"])
    return lambda x: [torch.from_numpy(y) for y in session.run(None, {"x": x.contiguous().numpy()})]


def _bfloat16(model: nn.Module) -> Callable[[torch.Tensor], tuple]:
    """``model`` in bfloat16 and channels-last, fed float32 and returning float32: on CPUs with
    AMX or AVX-512 BF16 oneDNN runs these convolutions several times faster than in float32."""
    model = model.to(torch.bfloat16).to(memory_format=torch.channels_last)
    return lambda x: tuple(y.float() for y in model(x.to(torch.bfloat16).contiguous(memory_format=torch.channels_last)))


def bf16_available(device: torch.device | str) -> bool:
    """Whether ``device`` runs bfloat16 convolutions natively (a CUDA GPU that supports it, or a
    CPU whose oneDNN has bf16 kernels); elsewhere the ``bf16`` backend would be emulated and slow."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return device.type == "cpu" and torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()


def onnx_available() -> bool:
    """Whether the ``onnx`` backend can run here: the ``onnx`` extra (onnx, onnxruntime) is installed."""
    return all(importlib.util.find_spec(name) is not None for name in ("onnx", "onnxruntime"))


def preferred_backend(device: torch.device | str) -> str:
    """The backend ``auto`` picks on ``device``: on CPU ONNX Runtime where it is installed (the
    fastest in ``benchmarks/grconvnet.py``), else ``folded``; on CUDA ``folded`` (ONNX Runtime's
    CPU build cannot run there; compare the benchmark's CUDA rows before changing this)."""
    return "onnx" if torch.device(device).type == "cpu" and onnx_available() else "folded"


def optimize_for_inference(model: GRConvNet, backend: str = "auto") -> InferenceModel:
    """A ready-to-run inference function of ``model`` on the model's device; folding, export and
    compilation happen here (on a 1×C×224×224 example), not on the first frame.

    Backends: ``eager`` (a copy of the model in eval mode: the reference), ``folded``
    (:func:`inference_graph` in channels-last), ``compile`` (that, compiled by inductor with frozen
    weights; needs a C++ compiler on CPU), ``onnx`` (that, run by ONNX Runtime; CPU only, needs the
    ``onnx`` extra), ``bf16`` (:func:`inference_graph` in bfloat16, channels-last; needs native
    bf16, :func:`bf16_available`) and ``auto`` (:func:`preferred_backend`).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    device = next(model.parameters()).device
    backend = preferred_backend(device) if backend == "auto" else backend
    if backend == "onnx" and device.type != "cpu":
        raise ValueError(f"the onnx backend runs on the CPU only, the model is on {device}; use 'folded' or 'compile'")
    if backend == "bf16" and not bf16_available(device):
        raise ValueError(f"{device} has no native bfloat16 convolutions (AMX / AVX-512 BF16 on CPU); "
                         "use 'onnx' or 'folded'")
    example = torch.zeros(1, model.in_channels, INPUT_SIZE, INPUT_SIZE, device=device)
    if backend == "eager":
        run = copy.deepcopy(model).eval()
    elif backend == "folded":
        run = _channels_last(inference_graph(model))
    elif backend == "compile":
        run = _compiled(inference_graph(model))
    elif backend == "bf16":
        run = _bfloat16(inference_graph(model))
    else:
        run = _onnx_session(inference_graph(model), example)
    inference = InferenceModel(run, backend)
    inference(example)  # compiles (torch.compile) and warms up kernel selection
    return inference

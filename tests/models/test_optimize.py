"""Inference backends of GR-ConvNet: each matches the eager model, and the graph rewrites they
share (batch-norm folding, transposed convolutions as convolutions, merged heads, half-resolution
convolution, ONNX-friendly Mish) keep the output."""

import numpy as np
import pytest
import torch
from torch import nn

from drake_manip.models.grconvnet import GraspMaps, GRConvNet
from drake_manip.models.inference import GraspDetector
from drake_manip.models.optimize import (
    _as_conv,
    _ExpMish,
    _SpaceToDepthConv,
    bf16_available,
    fold_batch_norm,
    inference_graph,
    onnx_available,
    optimize_for_inference,
    preferred_backend,
)

TOLERANCE = 1e-4
HAS_ORT = onnx_available()


def trained_like(version: int, seed: int = 0) -> GRConvNet:
    """A k = 8 model whose batch norms have non-trivial scales, shifts and running statistics."""
    torch.manual_seed(seed)
    model = GRConvNet(channels=8, version=version)
    for module in model.modules():
        if isinstance(module, nn.BatchNorm2d):
            module.weight.data.uniform_(0.5, 1.5)
            module.bias.data.uniform_(-0.3, 0.3)
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.2, 2.0)
    return model.eval()


def maps(model, x) -> torch.Tensor:
    with torch.inference_mode():
        return torch.cat(model(x), dim=1)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def x():
    """Two frames: the backends must not fix the batch size."""
    return torch.randn(2, 4, 224, 224, generator=torch.Generator().manual_seed(1))


@pytest.mark.parametrize("version", [1, 2])
def test_folding_removes_every_batch_norm_and_keeps_the_output(version, x):
    model, x = trained_like(version), x[:1]
    folded, graph = fold_batch_norm(model), inference_graph(model)
    for rewritten in (folded, graph):
        assert not any(isinstance(m, nn.BatchNorm2d) for m in rewritten.modules())
        assert (maps(rewritten, x) - maps(model, x)).abs().max() < TOLERANCE
    assert not any(isinstance(m, nn.ConvTranspose2d) for m in graph.modules())
    assert not any(isinstance(m, nn.Conv2d) for m in graph.heads.modules())  # merged into the decoder
    assert sum(isinstance(m, nn.BatchNorm2d) for m in model.modules()) == 15  # the original is untouched


def test_model_left_in_training_mode_is_optimised_as_in_eval_mode(x):
    model, x = trained_like(2), x[:1]
    expected = maps(model, x)
    model.train()
    assert (maps(optimize_for_inference(model, "folded"), x) - expected).abs().max() < TOLERANCE
    assert model.training


@pytest.mark.parametrize(
    "config",
    [
        dict(kernel_size=4, stride=2, padding=1, output_padding=1),  # GR-ConvNet's first up-sampling
        dict(kernel_size=4, stride=2, padding=2, output_padding=1),  # its second
        dict(kernel_size=9, stride=1, padding=4),  # its last
        dict(kernel_size=3, stride=1, padding=(3, 1)),  # crops more than the kernel pads
        dict(kernel_size=(6, 3), stride=3, padding=(2, 0), bias=False),
    ],
)
def test_transposed_convolution_as_convolution(config):
    torch.manual_seed(0)
    deconv = nn.ConvTranspose2d(6, 5, **config)
    x = torch.randn(2, 6, 13, 11)
    conv = _as_conv(deconv)
    assert not isinstance(conv, nn.ConvTranspose2d)
    with torch.no_grad():
        assert (conv(x) - deconv(x)).abs().max() < 1e-5


@pytest.mark.parametrize(
    "config",
    [
        dict(kernel_size=3, stride=2, padding=1),  # kernel not a multiple of the stride
        dict(kernel_size=4, stride=2, output_padding=1),  # output padding beyond the crop
        dict(kernel_size=3, groups=2),
    ],
)
def test_transposed_convolutions_without_rewrite_are_kept(config):
    assert _as_conv(nn.ConvTranspose2d(6, 4, **config)) is None


@pytest.mark.parametrize(
    "in_channels,out_channels,kernel,padding,size",
    [(8, 4, 10, 4, (225, 225)), (3, 5, 9, 4, (17, 20)), (3, 5, (3, 4), (0, 2), (16, 15)), (3, 2, 1, 0, (7, 8))],
)
def test_space_to_depth_convolution(in_channels, out_channels, kernel, padding, size):
    """Even and odd kernels and output sizes (the merged GR-ConvNet head is the first case)."""
    torch.manual_seed(0)
    conv = nn.Conv2d(in_channels, out_channels, kernel, padding=padding)
    x = torch.randn(2, in_channels, *size)
    with torch.no_grad():
        expected, got = conv(x), _SpaceToDepthConv(conv)(x)
    assert got.shape == expected.shape and (got - expected).abs().max() < 1e-5


def test_exp_mish_equals_mish_over_the_float_range():
    x = torch.linspace(-100, 100, 100_001)
    assert (_ExpMish()(x) - nn.functional.mish(x)).abs().max() < 1e-5
    assert torch.isfinite(_ExpMish()(torch.tensor([1e30, -1e30, 3e38]))).all()


NEEDS_ORT = pytest.mark.skipif(not HAS_ORT, reason="the onnx extra (onnx, onnxruntime) is not installed")


@pytest.mark.parametrize(
    "backend,version",
    [("folded", 1), ("folded", 2), pytest.param("onnx", 1, marks=NEEDS_ORT), pytest.param("onnx", 2, marks=NEEDS_ORT)],
)
def test_backend_matches_eager(backend, version, x):
    model = trained_like(version)
    run = optimize_for_inference(model, backend)
    out = run(x)
    assert isinstance(out, GraspMaps) and run.backend == backend
    assert all(m.shape == (2, 1, 224, 224) for m in out)
    assert (torch.cat(out, dim=1) - maps(model, x)).abs().max() < TOLERANCE


@pytest.mark.skipif(not bf16_available("cpu"), reason="this CPU has no native bfloat16 convolutions")
def test_bf16_backend_matches_eager_to_bfloat16_precision(x):
    model = trained_like(2)
    run = optimize_for_inference(model, "bf16")
    out, reference = torch.cat(run(x), dim=1), maps(model, x)
    assert out.dtype == torch.float32 and run.backend == "bf16"
    assert (out - reference).abs().max() < 2e-2 * reference.abs().max()


@pytest.mark.slow
def test_compiled_backend_matches_eager(x):
    """torch.compile (v2 only: one compilation takes most of this file's time)."""
    model = trained_like(2)
    run = optimize_for_inference(model, "compile")
    assert (torch.cat(run(x[:1]), dim=1) - maps(model, x[:1])).abs().max() < TOLERANCE


def test_auto_and_bad_backend_names():
    assert preferred_backend("cpu") == ("onnx" if HAS_ORT else "folded")
    assert preferred_backend("cuda") == "folded"
    assert optimize_for_inference(trained_like(1), "auto").backend == preferred_backend("cpu")
    with pytest.raises(ValueError, match="unknown backend 'tensorrt'"):
        optimize_for_inference(trained_like(1), "tensorrt")


def test_grasp_detector_runs_the_optimised_model_and_follows_weight_changes():
    rgb = np.random.default_rng(0).integers(0, 255, (240, 320, 3), dtype=np.uint8)
    depth = np.full((240, 320), 0.7, np.float32)
    model = trained_like(2)
    plain, fast = GraspDetector(model, device="cpu", optimize=False), GraspDetector(model, device="cpu", optimize="folded")
    before = fast.predict(rgb, depth).q
    assert np.abs(before - plain.predict(rgb, depth).q).max() < TOLERANCE
    assert fast._inference.backend == "folded"
    with torch.no_grad():
        model.heads[0][-1].bias += 1.0  # in place, as an optimiser step would
    after = fast.predict(rgb, depth).q
    assert np.abs(after - before - 1.0).max() < 1e-3  # rebuilt with the new weights
    assert np.abs(after - plain.predict(rgb, depth).q).max() < TOLERANCE
    with pytest.raises(ValueError, match="unknown optimize 'fast'"):
        GraspDetector(model, optimize="fast")

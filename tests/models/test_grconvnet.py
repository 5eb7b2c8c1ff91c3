"""Tests of the GR-ConvNet architecture (dissertation, chapter 5) and its loss."""

import pytest
import torch
from torch import nn

from drake_manip.models.grconvnet import INPUT_SIZE, GraspMaps, GRConvNet, compute_loss, encode_targets


@pytest.mark.parametrize("version", [1, 2])
def test_parameter_count_matches_the_dissertation(version):
    model = GRConvNet(in_channels=4, channels=32, version=version)
    assert sum(p.numel() for p in model.parameters()) == 1_900_900


@pytest.mark.parametrize("version", [1, 2])
def test_output_is_four_maps_of_the_input_size(version):
    model = GRConvNet(in_channels=4, channels=8, version=version).eval()
    with torch.inference_mode():
        out = model(torch.randn(2, 4, INPUT_SIZE, INPUT_SIZE))
    assert isinstance(out, GraspMaps)
    assert [tuple(m.shape) for m in out] == [(2, 1, 224, 224)] * 4


def test_versions_differ_in_activation_and_dropout():
    v1, v2 = GRConvNet(channels=8, version=1), GRConvNet(channels=8, version=2, dropout=0.2)
    assert any(isinstance(m, nn.ReLU) for m in v1.modules())
    assert not any(isinstance(m, (nn.Mish, nn.Dropout)) for m in v1.modules())
    assert any(isinstance(m, nn.Mish) for m in v2.modules())
    assert not any(isinstance(m, nn.ReLU) for m in v2.modules())
    assert [m.p for m in v2.modules() if isinstance(m, nn.Dropout)] == [0.2] * 4
    assert GRConvNet(version=2).dropout == 0.1 and GRConvNet(version=1).dropout == 0.0
    config = GRConvNet(channels=8, in_channels=1).config
    assert config == {"version": 2, "in_channels": 1, "channels": 8, "dropout": 0.1}


def test_invalid_construction_raises():
    with pytest.raises(ValueError, match="version"):
        GRConvNet(version=3)
    with pytest.raises(ValueError, match="v1 has no dropout"):
        GRConvNet(version=1, dropout=0.1)
    with pytest.raises(ValueError, match="channels"):
        GRConvNet(channels=0)


def test_wrong_input_shape_names_expected_and_got():
    model = GRConvNet(in_channels=4, channels=8)
    with pytest.raises(ValueError, match=r"B×4×224×224, got \(1, 3, 224, 224\)"):
        model(torch.zeros(1, 3, 224, 224))
    with pytest.raises(ValueError, match=r"got \(1, 4, 200, 224\)"):
        model(torch.zeros(1, 4, 200, 224))
    with pytest.raises(ValueError, match=r"got \(4, 224, 224\)"):
        model(torch.zeros(4, 224, 224))


def test_loss_is_zero_on_target_and_positive_otherwise():
    torch.manual_seed(0)
    target = encode_targets(torch.rand(2, 1, 8, 8), torch.rand(2, 1, 8, 8) * 3 - 1.5, torch.rand(2, 1, 8, 8))
    total, parts = compute_loss(target, target)
    assert total.item() == 0.0 and all(v.item() == 0.0 for v in parts.values())

    pred = [t.clone().requires_grad_() for t in target]
    with torch.no_grad():
        pred[2] += 0.5  # only the sin map is wrong: Smooth-L1 of 0.5 is 0.5·0.5² = 0.125
    total, parts = compute_loss(pred, target)
    assert parts["sin"].item() == pytest.approx(0.125)
    assert parts["q"].item() == parts["cos"].item() == parts["width"].item() == 0.0
    assert total.item() == pytest.approx(sum(v.item() for v in parts.values()))
    total.backward()
    assert pred[2].grad is not None and pred[2].grad.abs().sum() > 0


def test_loss_rejects_mismatched_shapes():
    maps = [torch.zeros(1, 1, 4, 4)] * 4
    with pytest.raises(ValueError, match="4 maps"):
        compute_loss(maps[:3], maps)
    with pytest.raises(ValueError, match="width"):
        compute_loss(maps, maps[:3] + [torch.zeros(1, 1, 4, 5)])


def test_encode_targets_uses_double_angle():
    angle = torch.tensor([[[[torch.pi / 2, -torch.pi / 2, torch.pi / 4]]]])
    maps = encode_targets(torch.ones_like(angle), angle, torch.zeros_like(angle))
    torch.testing.assert_close(maps.cos, torch.tensor([[[[-1.0, -1.0, 0.0]]]]), atol=1e-6, rtol=0)
    torch.testing.assert_close(maps.sin, torch.tensor([[[[0.0, 0.0, 1.0]]]]), atol=1e-6, rtol=0)


def test_encode_targets_leave_the_angle_maps_zero_off_the_grasps():
    """The label angle map holds 0 where there is no grasp; its targets must be 0 there, not cos 0 = 1."""
    q = torch.tensor([[[[1.0, 0.0, 0.0]]]])
    angle = torch.tensor([[[[torch.pi / 4, 0.0, 0.0]]]])
    maps = encode_targets(q, angle, torch.zeros_like(q))
    torch.testing.assert_close(maps.cos, torch.tensor([[[[0.0, 0.0, 0.0]]]]), atol=1e-6, rtol=0)
    torch.testing.assert_close(maps.sin, torch.tensor([[[[1.0, 0.0, 0.0]]]]), atol=1e-6, rtol=0)

"""The chapter-4 predictors: output and feature shapes, the grasp encoding, inputs and weight files."""

import numpy as np
import pytest
import torch

from drake_manip.grasp import GraspRectangle
from drake_manip.models.resnet_grasp import (
    GRASP_OUTPUTS,
    GraspabilityNet,
    MultiModalGraspNet,
    ResNet50,
    UniModalGraspNet,
    decode_grasp,
    encode_grasp,
    encode_views,
    load_grasp_model,
    object_centre,
    save_grasp_model,
)
from drake_manip.models.weights import WeightsError

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_resnet50_has_its_25_million_parameters_and_2048_features():
    backbone = ResNet50()
    assert sum(p.numel() for p in backbone.parameters()) == pytest.approx(23.5e6, rel=0.01)  # 25.6 M less the 1000-class FC
    assert backbone(torch.randn(2, 3, 64, 64)).shape == (2, 2048)


@pytest.mark.parametrize("modality", ["rgb", "rgd"])
def test_uni_modal_regresses_one_grasp_per_image(modality):
    model = UniModalGraspNet(modality=modality, hidden=32).eval()
    assert model(torch.randn(2, 3, 64, 64)).shape == (2, GRASP_OUTPUTS)
    assert [type(m).__name__ for m in model.head] == ["Linear", "ReLU", "Dropout", "Linear"]


def test_uni_modal_head_sees_unit_features_unless_the_file_predates_them():
    model = UniModalGraspNet(hidden=8).eval()
    image = torch.randn(3, 3, 64, 64)
    assert model.config["feature_norm"] == "l2"
    torch.testing.assert_close(model.features(image).norm(dim=1), torch.ones(3))
    raw = UniModalGraspNet(hidden=8, feature_norm="none").eval()
    torch.testing.assert_close(raw.features(image), raw.backbone(image))
    with pytest.raises(ValueError, match="feature_norm must be one of"):
        UniModalGraspNet(feature_norm="standard")


def test_uni_weights_written_before_the_feature_norm_field_load_with_raw_features(tmp_path):
    from safetensors import safe_open
    from safetensors.torch import save_file

    model = UniModalGraspNet(hidden=8, feature_norm="none").eval()
    path = save_grasp_model(model, tmp_path / "new.safetensors")
    with safe_open(str(path), framework="pt") as f:
        header = {k: v for k, v in f.metadata().items() if k != "feature_norm"}  # as the earlier files were
    old = tmp_path / "old.safetensors"
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, str(old), metadata=header)
    loaded, _ = load_grasp_model(old)
    assert loaded.config["feature_norm"] == "none"
    image = torch.randn(2, 3, 32, 32)
    torch.testing.assert_close(loaded(image), model(image))


@pytest.mark.parametrize("backbone, features", [("resnet50", 2048), ("vgg16", 512)])
def test_multi_modal_concatenates_unit_features_of_both_backbones(backbone, features):
    model = MultiModalGraspNet(hidden=(32, 16), backbone=backbone).eval()
    rgb, depth = torch.randn(2, 3, 64, 64), torch.randn(2, 3, 64, 64)
    joint = model.features(rgb, depth)
    assert joint.shape == (2, 2 * features)
    assert torch.allclose(joint[:, :features].norm(dim=1), torch.ones(2), atol=1e-5)
    assert torch.allclose(joint[:, features:].norm(dim=1), torch.ones(2), atol=1e-5)
    assert model(rgb, depth).shape == (2, GRASP_OUTPUTS)
    names = [type(m).__name__ for m in model.head]
    assert names == ["Linear", "ReLU", "Dropout", "Linear", "ReLU", "Dropout", "Linear"]


def test_graspability_head_gives_a_softmax_over_two_classes():
    model = GraspabilityNet(hidden=(16, 8)).eval()
    rgb, depth = torch.randn(3, 3, 64, 64), torch.randn(3, 3, 64, 64)
    logits = model(rgb, depth)
    assert logits.shape == (3, 2)
    assert torch.allclose(model.probability(rgb, depth), torch.softmax(logits, dim=1)[:, 1])


def test_inputs_of_the_wrong_shape_are_refused_by_name():
    with pytest.raises(ValueError, match="image must be a batch N x 3 x H x W, got shape \\(2, 4, 64, 64\\)"):
        UniModalGraspNet()(torch.randn(2, 4, 64, 64))
    with pytest.raises(ValueError, match="rgb and depth batches must match"):
        MultiModalGraspNet()(torch.randn(1, 3, 64, 64), torch.randn(1, 3, 32, 32))
    with pytest.raises(ValueError, match="modality must be one of"):
        UniModalGraspNet(modality="rgbd")


@pytest.mark.parametrize("angle", [-1.5, -0.3, 0.0, 0.7, 1.5])
def test_grasp_encoding_round_trips(angle):
    rect = GraspRectangle.from_grasp((40.0, 21.0), angle, 30.0, 12.0)
    back = decode_grasp(encode_grasp(rect, 96), 96)
    np.testing.assert_allclose(back.center, rect.center, atol=1e-4)
    assert back.width == pytest.approx(30.0, abs=1e-4) and back.length == pytest.approx(12.0, abs=1e-4)
    assert abs(np.sin(back.angle - rect.angle)) < 1e-5  # same axis modulo a half turn


def test_views_put_rescaled_depth_in_blue_and_in_all_gray_channels():
    rgb = np.zeros((8, 8, 3), dtype=np.uint8)
    rgb[..., 2] = 255
    depth = np.full((8, 8), 0.9, dtype=np.float32)
    depth[2:4, 2:4] = 0.8
    views = encode_views(rgb, depth)
    assert all(v.shape == (3, 8, 8) and v.dtype == np.float32 for v in views.values())
    blue = views["rgd"][2]
    assert blue[2, 2] > blue[0, 0]  # the raised object is brighter, whatever the blue channel held
    np.testing.assert_allclose(views["depth"][0], views["depth"][2])
    assert views["depth"][0, 2, 2] > views["depth"][0, 0, 0]
    with pytest.raises(ValueError, match="inpaint_depth"):
        encode_views(rgb, np.full((8, 8), np.nan, dtype=np.float32))


def test_object_centre_is_the_centroid_of_what_stands_above_the_table():
    depth = np.full((100, 120), 0.9, dtype=np.float32)
    depth[30:40, 60:80] = 0.85
    np.testing.assert_allclose(object_centre(depth, (0, 10, 100)), [69.5, 34.5])
    np.testing.assert_allclose(object_centre(np.full((100, 120), 0.9, dtype=np.float32), (0, 10, 100)), [59.5, 49.5])


@pytest.mark.parametrize("model", [UniModalGraspNet(modality="rgd", hidden=8), MultiModalGraspNet(hidden=(8, 4)),
                                   GraspabilityNet(hidden=(8, 4))], ids=["uni", "multi", "graspability"])
def test_weights_round_trip_through_safetensors(model, tmp_path):
    path = save_grasp_model(model.eval(), tmp_path / "m.safetensors", {"seed": "3"})
    loaded, metadata = load_grasp_model(path)
    assert type(loaded) is type(model) and loaded.config == model.config and metadata["seed"] == "3"
    x = torch.randn(1, 3, 32, 32)
    inputs = (x,) if model.config["kind"] == "uni" else (x, x)
    torch.testing.assert_close(loaded(*inputs), model(*inputs))


def test_a_file_of_another_format_is_refused(tmp_path):
    from drake_manip.models.grconvnet import GRConvNet
    from drake_manip.models.weights import save_weights

    path = save_weights(GRConvNet(channels=4), tmp_path / "g.safetensors")
    with pytest.raises(WeightsError, match="expected 'drake_manip.resnet_grasp'"):
        load_grasp_model(path)

"""Tests of safetensors weight files: round trip and every documented failure."""

import json
import os
import struct

import pytest
import torch
from safetensors.torch import save_file

from drake_manip.models.grconvnet import GRConvNet
from drake_manip.models.weights import FORMAT, WeightsError, load_grconvnet, read_metadata, save_weights


def trained_like(model: GRConvNet) -> GRConvNet:
    """Give the BatchNorm running statistics non-default values, so the round trip covers buffers."""
    model.train()
    with torch.no_grad():
        model(torch.randn(2, model.in_channels, 224, 224))
    return model.eval()


def rewrite_metadata(path, **changes):
    """Edit the safetensors header metadata in place (None deletes a field)."""
    data = path.read_bytes()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    for key, value in changes.items():
        if value is None:
            header["__metadata__"].pop(key, None)
        else:
            header["__metadata__"][key] = value
    encoded = json.dumps(header).encode()
    encoded += b" " * (-len(encoded) % 8)
    path.write_bytes(struct.pack("<Q", len(encoded)) + encoded + data[8 + n :])


@pytest.fixture
def saved(tmp_path):
    torch.manual_seed(0)
    model = trained_like(GRConvNet(in_channels=4, channels=4, version=2, dropout=0.2))
    path = save_weights(model, tmp_path / "grconvnet.safetensors", {"dataset": "synthetic", "epochs": "3"})
    return model, path


def test_round_trip_gives_identical_outputs_and_metadata(saved):
    model, path = saved
    loaded = load_grconvnet(path)
    assert not loaded.training
    assert loaded.config == model.config
    x = torch.randn(1, 4, 224, 224)
    with torch.inference_mode():
        assert all(torch.equal(a, b) for a, b in zip(model(x), loaded(x)))
    metadata = read_metadata(path)
    assert metadata["format"] == FORMAT and metadata["dataset"] == "synthetic" and metadata["channels"] == "4"
    assert not path.with_name(path.name + ".tmp").exists()


def test_file_is_not_a_pickle(saved):
    _, path = saved
    assert path.read_bytes()[:2] != b"\x80\x04"  # pickle protocol header
    (n,) = struct.unpack("<Q", path.read_bytes()[:8])
    assert json.loads(path.read_bytes()[8 : 8 + n])["__metadata__"]["version"] == "2"


def test_v1_round_trip(tmp_path):
    model = trained_like(GRConvNet(in_channels=1, channels=4, version=1))
    loaded = load_grconvnet(save_weights(model, tmp_path / "v1.safetensors"), device="cpu")
    assert loaded.config == {"version": 1, "in_channels": 1, "channels": 4, "dropout": 0.0}


def test_missing_file(tmp_path):
    with pytest.raises(WeightsError, match="nothing.safetensors.*no such weights file"):
        load_grconvnet(tmp_path / "nothing.safetensors")


def test_truncated_file(saved):
    _, path = saved
    path.write_bytes(path.read_bytes()[:-1000])
    with pytest.raises(WeightsError, match=f"{path.name}.*corrupt or truncated"):
        load_grconvnet(path)


def test_random_bytes(tmp_path):
    path = tmp_path / "random.safetensors"
    path.write_bytes(os.urandom(4096))
    with pytest.raises(WeightsError, match="random.safetensors"):
        load_grconvnet(path)


def test_header_claiming_another_width_is_rejected(tmp_path):
    path = save_weights(GRConvNet(channels=16), tmp_path / "k16.safetensors")
    rewrite_metadata(path, channels="32")
    with pytest.raises(WeightsError, match=r"k16.safetensors.*shape \(16, 4, 9, 9\).*expects \(32, 4, 9, 9\)"):
        load_grconvnet(path)


def test_missing_metadata(tmp_path):
    path = tmp_path / "bare.safetensors"
    save_file(GRConvNet(channels=4).state_dict(), str(path))
    with pytest.raises(WeightsError, match="bare.safetensors.*no metadata"):
        load_grconvnet(path)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"format": "drake_manip.romannet"}, "format is 'drake_manip.romannet'"),
        ({"dropout": None}, r"lacks architecture fields \['dropout'\]"),
        ({"channels": "eight"}, "malformed"),
        ({"version": "3"}, "invalid architecture"),
    ],
)
def test_wrong_metadata(saved, changes, message):
    _, path = saved
    rewrite_metadata(path, **changes)
    with pytest.raises(WeightsError, match=f"{path.name}.*{message}"):
        load_grconvnet(path)


def test_weights_error_is_a_value_error():
    assert issubclass(WeightsError, ValueError)


def test_save_rejects_bad_metadata(tmp_path):
    model = GRConvNet(channels=4)
    with pytest.raises(ValueError, match="channels"):
        save_weights(model, tmp_path / "a.safetensors", {"channels": "64"})
    with pytest.raises(TypeError, match="epochs"):
        save_weights(model, tmp_path / "a.safetensors", {"epochs": 3})
    with pytest.raises(TypeError, match="GRConvNet"):
        save_weights(torch.nn.Linear(2, 2), tmp_path / "a.safetensors", {})

"""Checkpoint round trips of nested training state, and clear errors on bad files."""

import numpy as np
import pytest
import torch

from drake_manip.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


def test_optimizer_and_rng_state_round_trip(tmp_path):
    model = torch.nn.Linear(3, 2)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    model(torch.randn(4, 3)).sum().backward()
    opt.step()
    rng = np.random.default_rng(7)
    state = {"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": 3,
             "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
             "history": [{"loss": 0.5}, {"loss": 0.25}], "array": np.arange(5)}
    path = save_checkpoint(tmp_path / "ck.safetensors", state)
    back = load_checkpoint(path)
    assert back["epoch"] == 3 and back["history"][1]["loss"] == 0.25
    np.testing.assert_array_equal(back["array"], np.arange(5))
    opt2 = torch.optim.Adam(torch.nn.Linear(3, 2).parameters(), lr=1e-3)
    opt2.load_state_dict(back["optimizer"])
    assert opt2.state_dict()["state"][0]["step"] == opt.state_dict()["state"][0]["step"]
    rng2 = np.random.default_rng()
    rng2.bit_generator.state = back["rng"]
    assert rng2.random() == rng.random()
    assert torch.equal(back["torch_rng"], state["torch_rng"])


def test_bad_files_fail_clearly(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        load_checkpoint(junk)
    with pytest.raises(TypeError, match="object"):
        save_checkpoint(tmp_path / "x.safetensors", {"bad": object()})

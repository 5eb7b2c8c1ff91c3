"""Tests of RoManNet / PAC-RoManNet (dissertation, chapter 6): maps, angle encoding, argmax action, weights."""

import math

import numpy as np
import pytest
import torch

from drake_manip.models.romannet import (
    DEPTH_SCALE, PRIMITIVES, PrimitiveMaps, RoManNet, angle_bin, best_action, bin_angle, decode_angle, encode_angle,
    heightmap_to_tensor, load_romannet, save_romannet,
)
from drake_manip.models.weights import WeightsError

S = 32  # small maps keep the tests fast; the layers are the same at 224


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_three_nets_give_a_q_map_and_an_angle_map_of_the_input_size():
    model = RoManNet(channels=4, blocks=1, input_size=S).eval()
    with torch.no_grad():
        out = model(torch.randn(2, 4, S, S))
    assert list(out) == list(PRIMITIVES)
    for maps in out.values():
        assert isinstance(maps, PrimitiveMaps)
        assert tuple(maps.q.shape) == (2, 1, S, S) and tuple(maps.angle.shape) == (2, 2, S, S)
    assert sum(p.numel() for p in model.nets["push"].parameters()) == sum(p.numel() for p in model.nets["pick"].parameters())


def test_default_model_gives_three_224_maps_for_one_observation():
    """Shapes only; the time this takes is measured by benchmarks/rl.py, not asserted here."""
    model = RoManNet().eval()
    with torch.no_grad():
        out = model(torch.randn(1, 4, 224, 224))
    assert set(out) == {"push", "pick", "place"}
    assert all(tuple(out[p].q.shape) == (1, 1, 224, 224) for p in out)


def test_pac_takes_the_previous_q_map_as_a_fifth_channel():
    torch.manual_seed(0)
    model = RoManNet(channels=4, blocks=1, pac=True, input_size=S).eval()
    assert model.nets["pick"].features[0][0].in_channels == 5
    obs = torch.randn(1, 4, S, S)
    with torch.no_grad():
        none, zeros, ones = (model(obs, prev)["pick"].q for prev in (None, torch.zeros(1, 1, S, S), torch.ones(1, 1, S, S)))
    assert torch.equal(none, zeros)  # no previous action yet reads as an all-zero Q map
    assert not torch.allclose(none, ones)
    assert RoManNet(channels=4, blocks=1, input_size=S).nets["pick"].features[0][0].in_channels == 4


def test_bad_inputs_name_expected_and_got():
    model = RoManNet(channels=4, blocks=1, input_size=S)
    with pytest.raises(ValueError, match=r"B×4×32×32, got \(1, 3, 32, 32\)"):
        model(torch.zeros(1, 3, S, S))
    with pytest.raises(ValueError, match="pac=False"):
        model(torch.zeros(1, 4, S, S), torch.zeros(1, 1, S, S))
    pac = RoManNet(channels=4, blocks=1, pac=True, input_size=S)
    with pytest.raises(ValueError, match=r"prev_q must be 1×1×32×32, got \(1, 32, 32\)"):
        pac(torch.zeros(1, 4, S, S), torch.zeros(1, S, S))
    with pytest.raises(ValueError, match="multiple of 4"):
        RoManNet(input_size=30)
    with pytest.raises(ValueError, match="blocks"):
        RoManNet(blocks=6)


def test_heightmap_to_tensor_stacks_scaled_depth_then_rgb():
    color = np.zeros((S, S, 3), np.uint8)
    color[1, 2] = (255, 0, 51)
    depth = np.zeros((S, S), np.float16)
    depth[1, 2] = 0.05
    x = heightmap_to_tensor(color, depth)
    assert tuple(x.shape) == (1, 4, S, S) and x.dtype == torch.float32
    assert x[0, :, 1, 2].tolist() == pytest.approx([0.05 / DEPTH_SCALE, 1.0, 0.0, 0.2], abs=1e-3)
    assert tuple(heightmap_to_tensor(np.stack([color] * 3), np.stack([depth] * 3)).shape) == (3, 4, S, S)
    with pytest.raises(ValueError, match="color uint8"):
        heightmap_to_tensor(color.astype(np.float32), depth)
    with pytest.raises(ValueError, match="floats"):
        heightmap_to_tensor(color, depth.astype(np.int32))


def test_pick_and_place_angles_are_pi_periodic_push_is_not():
    theta = torch.tensor([0.3, -1.2, 1.5])
    for primitive in ("pick", "place"):
        assert torch.allclose(encode_angle(theta, primitive), encode_angle(theta + math.pi, primitive), atol=1e-6)
    assert not torch.allclose(encode_angle(theta, "push"), encode_angle(theta + math.pi, "push"), atol=1e-3)
    push_angle = encode_angle(torch.tensor([2.5]), "push").T[:, :, None]  # 2×1×1 map
    assert decode_angle(push_angle, "push").item() == pytest.approx(2.5)
    pick_angle = encode_angle(torch.tensor([2.5]), "pick").T[:, :, None]
    assert decode_angle(pick_angle, "pick").item() == pytest.approx(2.5 - math.pi)


def _maps(peaks: dict[str, tuple[int, int, float]], theta: float = 0.4) -> dict[str, PrimitiveMaps]:
    """Hand-made outputs: Q = 0 except one peak per primitive, a uniform angle θ."""
    out = {}
    for primitive in PRIMITIVES:
        q = torch.zeros(1, 1, S, S)
        row, col, value = peaks[primitive]
        q[0, 0, row, col] = value
        angle = encode_angle(torch.full((S, S), theta), primitive).permute(2, 0, 1)[None]
        out[primitive] = PrimitiveMaps(q, angle)
    return out


def test_best_action_is_the_argmax_over_the_three_q_maps():
    outputs = _maps({"push": (3, 4, 0.5), "pick": (10, 20, 0.9), "place": (5, 6, 0.7)})
    action = best_action(outputs)
    assert (action.primitive, action.row, action.col) == ("pick", 10, 20)
    assert action.q == pytest.approx(0.9) and action.theta == pytest.approx(0.4)
    no_pick = best_action(outputs, {"push": np.ones((S, S), bool), "place": np.ones((S, S), bool)})
    assert (no_pick.primitive, no_pick.row, no_pick.col) == ("place", 5, 6)
    shared = np.ones((S, S), bool)
    shared[10, 20] = False
    assert best_action(outputs, shared).primitive == "place"
    with pytest.raises(ValueError, match="excludes every action"):
        best_action(outputs, np.zeros((S, S), bool))
    with pytest.raises(ValueError, match="mask must be"):
        best_action(outputs, np.ones((S, S + 1), bool))


@pytest.mark.parametrize("primitive, theta, expected", [
    ("pick", 0.0, 0), ("pick", np.pi / 16, 1), ("pick", -np.pi / 16, 15), ("pick", np.pi / 2, 8),
    ("pick", np.pi - 0.01, 0), ("place", -np.pi / 2, 8), ("push", np.pi, 8), ("push", -np.pi / 8, 15),
    ("push", np.pi / 8 * 0.49, 0),
])
def test_angle_bin(primitive, theta, expected):
    assert angle_bin(primitive, theta, 16) == expected
    assert angle_bin(primitive, bin_angle(primitive, expected, 16), 16) == expected


def test_angle_bins_give_a_q_map_per_bin_and_the_best_bin_sets_theta():
    model = RoManNet(channels=4, blocks=1, input_size=S, angle_bins=16).eval()
    with torch.no_grad():
        out = model(torch.randn(2, 4, S, S))
    assert all(tuple(out[p].q.shape) == (2, 16, S, S) and out[p].angle is None for p in PRIMITIVES)
    assert torch.equal(out["pick"].value, out["pick"].q.amax(dim=1, keepdim=True))
    q = torch.zeros(1, 16, S, S)
    q[0, 5, 10, 20], q[0, 9, 10, 20], q[0, 3, 4, 4] = 0.9, 0.6, 0.8  # two angles work at (10, 20)
    outputs = {p: PrimitiveMaps(q if p == "pick" else torch.zeros(1, 16, S, S), None) for p in PRIMITIVES}
    action = best_action(outputs)
    assert (action.primitive, action.row, action.col, action.q) == ("pick", 10, 20, pytest.approx(0.9))
    assert action.theta == pytest.approx(5 * math.pi / 16)
    push = best_action({**outputs, "push": PrimitiveMaps(q, None)}, {"push": np.ones((S, S), bool)})
    assert push.theta == pytest.approx(5 * 2 * math.pi / 16)  # push bins span a whole turn
    with pytest.raises(ValueError, match="angle_bins must be"):
        RoManNet(channels=4, blocks=1, input_size=S, angle_bins=-1)


def test_weights_round_trip_and_reject_other_files(tmp_path):
    torch.manual_seed(0)
    model = RoManNet(channels=4, blocks=1, pac=True, input_size=S, version=1).eval()
    path = save_romannet(model, tmp_path / "romannet.safetensors", {"task": "stacking"})
    loaded = load_romannet(path)
    assert loaded.config == model.config == {"channels": 4, "blocks": 1, "version": 1, "input_size": S, "pac": True,
                                             "angle_bins": 0}
    x = torch.randn(1, 4, S, S)
    with torch.no_grad():
        assert torch.equal(model(x)["place"].q, loaded(x)["place"].q)
    with pytest.raises(ValueError, match="set from the model"):
        save_romannet(model, tmp_path / "x.safetensors", {"pac": "False"})
    from drake_manip.models.grconvnet import GRConvNet
    from drake_manip.models.weights import save_weights
    other = save_weights(GRConvNet(channels=4), tmp_path / "grconvnet.safetensors")
    with pytest.raises(WeightsError, match="expected 'drake_manip.romannet'"):
        load_romannet(other)


def test_angle_bins_round_trip_and_files_saved_before_them_load_with_an_angle_head(tmp_path):
    torch.manual_seed(0)
    binned = RoManNet(channels=4, blocks=1, input_size=S, angle_bins=8).eval()
    loaded = load_romannet(save_romannet(binned, tmp_path / "binned.safetensors"))
    x = torch.randn(1, 4, S, S)
    with torch.no_grad():
        assert loaded.angle_bins == 8 and torch.equal(binned(x)["pick"].q, loaded(x)["pick"].q)
    from safetensors.torch import save_file
    legacy = {k: v for k, v in {"format": "drake_manip.romannet", **{k: str(v) for k, v in binned.config.items()}}.items()
              if k != "angle_bins"}
    old = RoManNet(channels=4, blocks=1, input_size=S).eval()
    save_file({k: v.contiguous() for k, v in old.state_dict().items()}, str(tmp_path / "old.safetensors"), metadata=legacy)
    assert load_romannet(tmp_path / "old.safetensors").angle_bins == 0

"""Tests of RoManNet's learner (dissertation, chapter 6): target, gradients, acting, learning, state."""

import copy
import math

import numpy as np
import pytest
import torch

from drake_manip.models.romannet import PRIMITIVES, RoManNet, best_action, heightmap_to_tensor
from drake_manip.rl.agent import Agent, compute_target
from drake_manip.rl.exploration import EpsilonGreedy
from drake_manip.rl.replay import Batch

S = 32  # small heightmaps: the layers are those of the 224 model, the tests run in seconds


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _scene() -> tuple[np.ndarray, np.ndarray]:
    """A 3×3 px, 5 cm tall block in the middle of an empty S×S table."""
    color, depth = np.zeros((S, S, 3), np.uint8), np.zeros((S, S), np.float32)
    c = S // 2
    color[c - 1 : c + 2, c - 1 : c + 2] = 200
    depth[c - 1 : c + 2, c - 1 : c + 2] = 0.05
    return color, depth


def _batch(primitive, rows, cols, reward, *, theta=None, done=None, next_scene=None, prev_q=None,
           next_candidates=None) -> Batch:
    """A batch of transitions on the fixed scene, with uniform importance weights (every action a
    candidate in the next state unless `next_candidates`, 3×S×S, says otherwise)."""
    n = len(rows)
    color, depth = _scene()
    next_color, next_depth = next_scene or (color, depth)
    stack = lambda a, dtype=None: np.repeat(a[None], n, 0).astype(dtype or a.dtype)
    return Batch(
        color=stack(color), depth=stack(depth, np.float16), primitive=np.full(n, PRIMITIVES.index(primitive), np.int8),
        row=np.asarray(rows, np.int16), col=np.asarray(cols, np.int16),
        theta=np.zeros(n, np.float32) if theta is None else np.asarray(theta, np.float32),
        reward=np.asarray(reward, np.float32), next_color=stack(next_color), next_depth=stack(next_depth, np.float16),
        done=np.zeros(n, bool) if done is None else np.asarray(done), prev_q=prev_q,
        next_candidates=stack(np.ones((3, S, S), bool) if next_candidates is None else next_candidates),
        indices=np.arange(n), weights=np.ones(n, np.float32),
    )


def _agent(pac=False, **kwargs) -> Agent:
    torch.manual_seed(0)
    return Agent(RoManNet(channels=4, blocks=1, pac=pac, input_size=S), "cpu", **kwargs)


def test_target_bootstraps_only_after_a_positive_reward():
    reward = torch.tensor([0.0, 0.5, 1.0, 0.2])
    next_max_q = torch.tensor([3.0, 0.8, 0.6, 2.0])
    done = torch.tensor([False, False, False, True])
    target = compute_target(reward, next_max_q, done)
    assert target.tolist() == pytest.approx([0.0, 0.5 + 0.5 * 0.8, 1.0 + 0.5 * 0.6, 0.2])


def test_targets_are_recomputed_from_the_current_network():
    agent = _agent()
    color, depth = _scene()
    batch = _batch("pick", [16, 3], [16, 3], [0.7, 0.0])
    agent.model.eval()
    with torch.no_grad():
        out = agent.model(heightmap_to_tensor(color, depth))
    next_max = max(float(out[p].q.max()) for p in PRIMITIVES)
    obs = heightmap_to_tensor(batch.color, batch.depth)
    assert agent.targets(batch, obs, None).tolist() == pytest.approx([0.7 + 0.5 * next_max, 0.0], abs=1e-5)
    with torch.no_grad():
        for p in agent.model.nets["place"].q_head.parameters():
            p.add_(1.0)  # a changed network changes the target of the same stored transition
    assert agent.targets(batch, obs, None)[0] > 0.7 + 0.5 * next_max + 0.5


def test_target_bootstraps_over_the_next_states_candidates_only():
    agent = _agent()
    color, depth = _scene()
    agent.model.eval()
    with torch.no_grad():
        out = agent.model(heightmap_to_tensor(color, depth))
    place_on_block = np.zeros((3, S, S), bool)
    place_on_block[PRIMITIVES.index("place"), S // 2, S // 2] = True  # holding: only this place
    batch = _batch("pick", [16], [16], [0.5], next_candidates=place_on_block)
    expected = 0.5 + 0.5 * float(out["place"].q[0, :, S // 2, S // 2].max())
    obs = heightmap_to_tensor(batch.color, batch.depth)
    assert agent.targets(batch, obs, None).item() == pytest.approx(expected, abs=1e-5)
    unmasked = 0.5 + 0.5 * max(float(out[p].q.max()) for p in PRIMITIVES)
    assert agent.targets(_batch("pick", [16], [16], [0.5]), obs, None).item() == pytest.approx(unmasked, abs=1e-5)
    assert unmasked > expected


def test_pac_target_feeds_the_executed_nets_q_map_on_s_t_to_s_t1():
    agent = _agent(pac=True)
    color, depth = _scene()
    prev = np.random.default_rng(0).random((1, S, S)).astype(np.float16)
    moved = (np.roll(color, 5, axis=1), np.roll(depth, 5, axis=1))
    batch = _batch("push", [16], [10], [0.2], next_scene=moved, prev_q=prev)
    obs = heightmap_to_tensor(batch.color, batch.depth)
    prev_t = torch.from_numpy(prev.astype(np.float32))[:, None]
    agent.model.eval()
    with torch.no_grad():
        q_t = agent.model.forward_primitive("push", obs, prev_t).q
        out = agent.model(heightmap_to_tensor(*moved), q_t)
    expected = 0.2 + 0.5 * max(float(out[p].q.max()) for p in PRIMITIVES)
    assert agent.targets(batch, obs, prev_t).item() == pytest.approx(expected, abs=1e-5)
    assert agent.learn(batch).td_errors.shape == (1,)


def test_gradients_reach_only_the_executed_net():
    agent = _agent()
    before = copy.deepcopy(agent.model.state_dict())
    agent.learn(_batch("pick", [16, 5], [16, 9], [1.0, 0.0]))
    for primitive, net in agent.model.nets.items():
        grads = [p.grad for p in net.parameters()]
        if primitive == "pick":
            assert all(g is not None for g in grads) and any(g.abs().sum() > 0 for g in grads)
        else:
            assert all(g is None for g in grads), primitive
    changed = {name for name, value in agent.model.state_dict().items() if not torch.equal(value, before[name])}
    assert changed and all(name.startswith("nets.pick.") for name in changed)  # weight decay spared the others too


def test_pick_label_and_its_opposite_orientation_train_alike_push_does_not():
    def params_after(primitive, theta):
        agent = _agent()
        agent.learn(_batch(primitive, [16], [16], [1.0], theta=[theta], done=[True]))
        return torch.cat([p.detach().flatten() for p in agent.model.nets[primitive].parameters()])

    assert torch.allclose(params_after("pick", 0.4), params_after("pick", 0.4 + math.pi), atol=1e-6)
    assert torch.allclose(params_after("place", -1.0), params_after("place", -1.0 + math.pi), atol=1e-6)
    assert not torch.allclose(params_after("push", 0.4), params_after("push", 0.4 + math.pi), atol=1e-6)


def test_act_explores_uniformly_within_the_mask_and_is_reproducible():
    agent = _agent()
    mask = {"pick": np.zeros((S, S), bool)}
    mask["pick"][2:4, 5:7] = True
    always = EpsilonGreedy(start=1.0, end=1.0)
    actions = [agent.act(_scene(), None, always, np.random.default_rng(s), mask) for s in range(30)]
    assert all(a.explored and a.primitive == "pick" and 2 <= a.row < 4 and 5 <= a.col < 7 for a in actions)
    assert all(-math.pi / 2 <= a.theta <= math.pi / 2 for a in actions)
    assert len({(a.row, a.col) for a in actions}) == 4
    again = agent.act(_scene(), None, always, np.random.default_rng(3), mask)
    assert (again.row, again.col, again.theta) == (actions[3].row, actions[3].col, actions[3].theta)
    greedy = agent.act(_scene(), mask=mask)
    assert not greedy.explored and greedy.primitive == "pick" and greedy.q == pytest.approx(greedy.q_map[greedy.row, greedy.col])
    assert greedy.q == pytest.approx(greedy.q_map[2:4, 5:7].max())


def test_act_runs_only_the_nets_its_candidates_need_and_picks_what_all_three_maps_would():
    agent = _agent()
    ran = []
    for primitive, net in agent.model.nets.items():
        net.register_forward_hook(lambda module, args, out, p=primitive: ran.append(p))
    mask = np.zeros((3, S, S), bool)
    mask[PRIMITIVES.index("push"), :, : S // 2] = True
    mask[PRIMITIVES.index("pick"), S // 2 - 2 : S // 2 + 2] = True
    greedy = agent.act(_scene(), mask=mask)
    assert sorted(ran) == ["pick", "push"]
    everything = best_action(agent.model.predict(*_scene()), mask)
    assert (greedy.primitive, greedy.row, greedy.col) == (everything.primitive, everything.row, everything.col)
    assert greedy.theta == pytest.approx(everything.theta)
    with pytest.raises(ValueError, match="mask excludes every action"):
        agent.act(_scene(), mask=np.zeros((3, S, S), bool))


def test_angle_draws_keep_the_greedy_pixel_and_draw_only_theta():
    agent = _agent()
    mask = {"pick": np.zeros((S, S), bool)}
    mask["pick"][2:4, 5:7] = True
    greedy = agent.act(_scene(), mask=mask)
    drawn = [agent.act(_scene(), None, None, np.random.default_rng(s), mask, angle_rate=1.0) for s in range(20)]
    assert all(a.angle_explored and not a.explored for a in drawn)
    assert all((a.primitive, a.row, a.col, a.q) == (greedy.primitive, greedy.row, greedy.col, greedy.q) for a in drawn)
    thetas = np.array([a.theta for a in drawn])
    assert np.all(np.abs(thetas) <= math.pi / 2) and np.ptp(thetas) > 1.5  # spread over pick's half turn
    kept = agent.act(_scene(), None, None, np.random.default_rng(0), mask, angle_rate=0.0)
    assert not kept.angle_explored and kept.theta == greedy.theta
    with pytest.raises(ValueError, match="angle_rate must be in"):
        agent.act(_scene(), None, None, np.random.default_rng(0), mask, angle_rate=1.5)
    with pytest.raises(ValueError, match="needs rng"):
        agent.act(_scene(), mask=mask, angle_rate=0.5)


@pytest.mark.parametrize("spread", ["tpg", "baseline"])
def test_learning_raises_q_where_picking_succeeds(spread):
    """Picking at the block's centre always pays 1, anywhere else 0: a few hundred steps make the
    PickNet's Q there the largest (the TPG spread may tie it with its neighbours along θ)."""
    agent = _agent(**({} if spread == "tpg" else {"spread": None}))
    rng = np.random.default_rng(0)
    c = S // 2
    for _ in range(300):
        rows, cols = rng.integers(0, S, 8), rng.integers(0, S, 8)
        rows[1:4], cols[1:4] = c + rng.integers(-8, 9, 3), c + rng.integers(-8, 9, 3)  # negatives near the block
        rows[0], cols[0] = c, c
        step = agent.learn(_batch("pick", rows, cols, (rows == c) & (cols == c), done=np.ones(8, bool)))
    assert step.td_loss < 0.1
    agent.model.eval()
    with torch.no_grad():
        q = agent.model.forward_primitive("pick", heightmap_to_tensor(*_scene())).q[0, 0].numpy()
    rest = q.copy()
    rest[c - 2 : c + 3, c - 2 : c + 3] = -np.inf
    assert q[c, c] > rest.max() + 0.05
    if spread == "baseline":
        assert np.unravel_index(q.argmax(), q.shape) == (c, c)


def test_with_angle_bins_a_failure_lowers_the_q_of_the_angle_that_failed_and_its_neighbours():
    """A block that picks at bin 4 and fails at bin 12 (its diagonal): after learning, the greedy
    pick on the block uses bin 4's neighbourhood; bins far from both are left near where they began."""
    torch.manual_seed(0)
    agent = Agent(RoManNet(channels=4, blocks=1, input_size=S, angle_bins=16), "cpu")
    c = S // 2
    good, bad = 4 * math.pi / 16, 12 * math.pi / 16
    agent.model.eval()
    with torch.no_grad():
        before = agent.model.forward_primitive("pick", heightmap_to_tensor(*_scene())).q[0, :, c, c].numpy()
    for _ in range(200):
        agent.learn(_batch("pick", [c, c], [c, c], [1.0, 0.0], theta=[good, bad], done=[True, True]))
    agent.model.eval()
    with torch.no_grad():
        q = agent.model.forward_primitive("pick", heightmap_to_tensor(*_scene())).q[0, :, c, c].numpy()
    assert q[4] == pytest.approx(1.0, abs=0.1) and abs(q[12]) < 0.1
    assert q[3] > 0.4 and q[5] > 0.4 and q[4] > q[0] + 0.3  # the spread reaches the next bins only
    action = agent.act(_scene(), mask={"pick": np.pad(np.ones((1, 1), bool), ((c, S - c - 1), (c, S - c - 1)))})
    assert (action.row, action.col, action.theta) == (c, c, pytest.approx(good))
    assert action.q == pytest.approx(q[4], abs=1e-5) and action.q_map[c, c] == pytest.approx(q.max(), abs=1e-5)
    assert np.abs(q - before)[[0, 8]].max() < np.abs(q - before)[4]


def test_state_round_trip_restores_weights_and_momentum():
    agent = _agent()
    batch = _batch("place", [4], [20], [1.0])
    agent.learn(batch)
    restored = _agent()
    restored.load_state_dict(agent.state_dict())
    a, b = agent.learn(batch), restored.learn(batch)
    assert a.loss == pytest.approx(b.loss) and np.allclose(a.td_errors, b.td_errors)
    for (name, x), y in zip(agent.model.state_dict().items(), restored.model.state_dict().values()):
        assert torch.allclose(x, y), name


def test_device_defaults_to_cuda_when_available_and_batch_must_match_pac():
    agent = Agent(RoManNet(channels=4, blocks=1, input_size=S))
    assert agent.device.type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="pac=False but the batch has prev_q"):
        _agent().learn(_batch("pick", [1], [1], [0.0], prev_q=np.zeros((1, S, S), np.float16)))

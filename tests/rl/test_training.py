"""RoManNet training loop on a tiny ClutterRemoval (2 cubes, small nets): outputs, checkpoints,
exact restoration of the learner and RNG state on resume, and the helpers of one iteration."""

import copy
import dataclasses as dc
import math
import shutil
import threading

import numpy as np
import pytest
import torch
from safetensors import safe_open

from drake_manip.checkpoint import load_checkpoint, save_checkpoint
from drake_manip.models.romannet import PRIMITIVES, load_romannet
from drake_manip.rl.acting import progress_reference, step_reward
from drake_manip.rl.candidates import candidate_mask, failed_action_mask
from drake_manip.rl.config import TrainConfig, stored_config
from drake_manip.rl.model_card import card_path
from drake_manip.rl.task_envs import config_env, episode_seed, make_task_env
from drake_manip.rl.trainer import CHECKPOINT, CURVE_CSV, CURVE_PNG, WEIGHTS, Trainer

TINY = TrainConfig(num_objects=2, object_set="cubes", channels=8, blocks=1, batch_size=2, replay_capacity=64,
                   curve_window=4)
PUSH, PICK, PLACE = (PRIMITIVES.index(p) for p in ("push", "pick", "place"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A run killed after its checkpoint at iteration 3 (a copy of `out` taken then, with the
    in-memory state at that moment) that then goes on, uninterrupted, to iteration 6."""
    out = tmp_path_factory.mktemp("run")
    trainer = Trainer(TINY, out, command="pytest")
    trainer.run(3, checkpoint_every=3, progress=False)
    killed = tmp_path_factory.mktemp("killed") / "out"
    shutil.copytree(out, killed)
    at_3 = {"state": trainer.state_dict(), "replay": {k: np.copy(v) for k, v in trainer.replay.state_dict().items()}}
    resumed = Trainer.resume(killed, command="pytest")
    restored = {"state": resumed.state_dict(), "replay": resumed.replay.state_dict()}  # torch's RNG is global: read it now
    probe = resumed.env.reset(seed=123)  # one scene both learners decide on
    decisions = [_decide(t.agent, t.explorer, t.rng, probe, t.env) for t in (trainer, resumed)]
    trainer.run(6, checkpoint_every=3, progress=False)
    yield {"out": out, "trainer": trainer, "at_3": at_3, "resumed": resumed, "restored": restored,
           "decisions": decisions}
    trainer.close()
    resumed.close()


def _decide(agent, explorer, rng, probe, env):
    """The action a learner chooses on `probe`, drawing from copies of its explorer and RNG."""
    obs, info = probe
    mask = candidate_mask(obs["depth"], bool(info["objects_held"]), env.obs_workspace.resolution)
    return agent.act((obs["color"], obs["depth"]), None, copy.deepcopy(explorer), copy.deepcopy(rng), mask,
                     TINY.angle_exploration)


def _assert_same(a, b, path="state"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{path}/{i}")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), path
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b, path


@pytest.mark.slow
def test_run_writes_checkpoint_weights_card_and_curves(runs):
    out, trainer = runs["out"], runs["trainer"]
    assert trainer.iteration == 6 and len(trainer.replay) == 6
    state = load_checkpoint(out / CHECKPOINT)
    # One part per checkpoint, each of the transitions added since the one before.
    assert state["iteration"] == 6 and state["replay_files"] == ["replay-000003.npz", "replay-000006.npz"]
    assert sorted(p.name for p in out.glob("replay-*.npz")) == state["replay_files"]
    assert load_romannet(out / WEIGHTS).config["channels"] == 8
    card = card_path(out / WEIGHTS).read_text()
    assert "pytest" in card and "iterations: 6" in card and "ClutterRemoval" in card
    rows = (out / CURVE_CSV).read_text().splitlines()
    assert rows[0] == "iteration,action_success,action_efficiency" and len(rows) == 7
    assert (out / CURVE_PNG).stat().st_size > 0
    assert any((out / "tensorboard").iterdir())
    h = trainer.history
    assert all(len(v) == 6 for v in h.values())
    assert all(math.isfinite(x) for x in h["loss"] + h["td_loss"])


def test_checkpoints_keep_the_replay_parts_not_yet_written_over(tmp_path):
    """Each checkpoint writes the transitions added since the one before; a part whose slots were
    all written again is deleted, and a resumed run reads the rest back into the same buffer."""
    from drake_manip.rl.replay import Transition

    trainer = Trainer(dc.replace(TINY, replay_capacity=4), tmp_path, command="pytest")
    try:
        rows, cols = trainer.env.obs_workspace.shape
        for count in (3, 2, 3):
            for i in range(count):
                depth = np.full((rows, cols), 0.01 * (trainer.replay.added + 1), np.float32)
                color = np.zeros((rows, cols, 3), np.uint8)
                trainer.replay.add(Transition(color, depth, "push", 1, 2, 0.0, 0.0, color, depth, False))
            trainer.save()
        # 8 added into 4 slots: the part of iteration 3 (transitions 0-2) is all overwritten.
        state = load_checkpoint(tmp_path / CHECKPOINT)
        assert state["replay_files"] == ["replay-000005.npz", "replay-000008.npz"]
        assert sorted(p.name for p in tmp_path.glob("replay-*.npz")) == state["replay_files"]
        old = {k: v for k, v in state.items() if k not in ("replay_files", "replay_added")}
        trainer.replay.save(tmp_path / "whole.npz")
        save_checkpoint(tmp_path / "old" / CHECKPOINT, {**old, "replay_file": "../whole.npz"})  # before parts
        for out in (tmp_path, tmp_path / "old"):
            resumed = Trainer.resume(out, command="pytest")
            try:
                for key, value in trainer.replay.state_dict().items():
                    assert np.array_equal(resumed.replay.state_dict()[key], value), (out, key)
            finally:
                resumed.close()
    finally:
        trainer.close()


@pytest.mark.slow
def test_resume_restores_learner_replay_and_rng_state_exactly(runs):
    at_3, restored = runs["at_3"], runs["restored"]
    state = restored["state"]
    for key in ("config", "iteration", "episodes_started", "agent", "explorer", "numpy_rng", "torch_rng",
                "history", "episodes", "sim_failures"):
        _assert_same(state[key], at_3["state"][key], key)
    _assert_same(restored["replay"], at_3["replay"], "replay")
    assert state["iteration"] == 3 and restored["replay"]["size"] == 3
    assert state["agent"]["optimizer"]["state"]  # momentum buffers came back too
    assert state["commands"] == ["pytest", "pytest"]  # the first invocation's command, then the resume's


@pytest.mark.slow
def test_resumed_run_chooses_the_same_next_action_as_the_uninterrupted_one(runs):
    uninterrupted, resumed = runs["decisions"]
    assert (uninterrupted.primitive, uninterrupted.row, uninterrupted.col, uninterrupted.explored) == \
        (resumed.primitive, resumed.row, resumed.col, resumed.explored)
    assert uninterrupted.theta == resumed.theta and uninterrupted.q == resumed.q
    np.testing.assert_array_equal(uninterrupted.q_map, resumed.q_map)


@pytest.mark.slow
def test_resumed_run_continues_in_a_new_episode(runs):
    resumed, at_3 = runs["resumed"], runs["at_3"]["state"]
    resumed.step()
    assert resumed.iteration == 4 and len(resumed.replay) == 4
    assert resumed.episodes_started == at_3["episodes_started"] + 1


@pytest.mark.slow
def test_a_failed_simulation_drops_the_step_and_abandons_the_episode(runs, monkeypatch):
    resumed = runs["resumed"]
    iteration, started, replay = resumed.iteration, resumed.episodes_started, len(resumed.replay)

    def diverge(action):
        raise RuntimeError("SceneGraph encountered a non-finite value")

    monkeypatch.setattr(resumed.env, "step", diverge)
    assert resumed.step() is None and resumed.step() is None
    assert (resumed.iteration, len(resumed.replay)) == (iteration, replay)
    assert [f["iteration"] for f in resumed.sim_failures] == [iteration, iteration]
    # the first failure abandoned the running episode, the second the fresh one started after it
    assert [f["episode"] for f in resumed.sim_failures] == [started - 1, started]
    with pytest.raises(RuntimeError, match="3 times in a row"):
        resumed.step()


@pytest.mark.slow
def test_a_greedy_test_run_whose_simulation_fails_ends_as_such(runs, monkeypatch):
    from drake_manip.rl.metrics import SIMULATION_FAILED, summarize
    from drake_manip.rl.evaluation import run_greedy_episode

    trainer = runs["trainer"]

    def diverge(action):
        raise RuntimeError("SceneGraph encountered a non-finite value")

    monkeypatch.setattr(trainer.env, "step", diverge)
    log = run_greedy_episode(trainer.env, trainer.agent, "clutter", seed=5)
    assert log.done_reason == SIMULATION_FAILED and not log.completed and log.actions == 0
    assert summarize([log])["simulation_failures"] == 1


@pytest.mark.slow
def test_a_test_run_learns_online_from_each_step_alone_and_a_frozen_one_does_not(runs, monkeypatch):
    from drake_manip.rl.evaluation import run_greedy_episode

    trainer = runs["trainer"]
    for learn_reward in ("tpg", None):
        agent = copy.deepcopy(trainer.agent)
        before = {k: v.clone() for k, v in agent.model.state_dict().items()}
        batches, learn = [], agent.learn
        monkeypatch.setattr(agent, "learn", lambda batch: batches.append(len(batch.indices)) or learn(batch))
        log = run_greedy_episode(trainer.env, agent, "clutter", seed=5, learn_reward=learn_reward)
        changed = [k for k, v in agent.model.state_dict().items() if not torch.equal(before[k], v)]
        if learn_reward:  # one SGD step per executed action, on that action's transition only
            assert log.actions >= 1 and batches == [1] * log.actions and changed
        else:
            assert batches == [] and changed == []


@pytest.mark.slow
def test_a_checkpoint_refuses_a_different_config(runs):
    state = runs["trainer"].state_dict()
    state["config"] = {**state["config"], "reward": "base"}
    with pytest.raises(ValueError, match="config"):
        runs["resumed"].load_state_dict(state)


@pytest.mark.slow
def test_a_checkpoint_saved_before_a_config_field_existed_resumes_with_what_it_ran_with(runs):
    config = runs["trainer"].state_dict()["config"]
    assert config["angle_exploration"] == TINY.angle_exploration > 0
    del config["angle_exploration"], config["angle_head"], config["bootstrap"]  # as the runs saved before them
    assert stored_config(config) == TrainConfig(**{**config, "angle_exploration": 0.0, "angle_head": "regression",
                                                   "bootstrap": "all"})
    with pytest.raises(ValueError, match="angle_exploration must be in"):
        TrainConfig(angle_exploration=-0.1)
    with pytest.raises(ValueError, match="angle_head must be one of"):
        TrainConfig(angle_head="rotations")
    with pytest.raises(ValueError, match="bootstrap must be one of"):
        TrainConfig(bootstrap="some")


@pytest.mark.slow
def test_transitions_store_the_next_states_candidates_unless_the_run_bootstraps_over_all(runs, tmp_path):
    stored = runs["trainer"].replay.sample(6, np.random.default_rng(0)).next_candidates
    assert not stored[:, PLACE].any()  # clutter: nothing is held after a step, so no place is a candidate
    assert stored[:, PICK].any(axis=(1, 2)).all() and not stored[:, PICK].all(axis=(1, 2)).any()
    trainer = Trainer(dc.replace(TINY, bootstrap="all"), tmp_path, command="pytest")
    try:
        trainer.run(1, checkpoint_every=1, progress=False)
        assert trainer.replay.sample(1, np.random.default_rng(0)).next_candidates.all()
    finally:
        trainer.close()


@pytest.mark.slow
def test_an_overlapped_run_learns_in_a_worker_thread_acts_here_and_repeats_exactly(tmp_path):
    """`Trainer.run` learns from each step in a worker thread while it acts the next one in the
    thread that built the env (rendering needs it); two such runs end in the same state, and
    one without overlap acts with the newest weights instead, so it runs another course."""
    main = threading.get_ident()
    ends = {}
    for name, overlap in (("a", True), ("b", True), ("sequential", False)):
        trainer = Trainer(TINY, tmp_path / name, command="pytest", overlap=overlap)
        threads = {"act": set(), "absorb": set()}
        for method in threads:
            def recorded(*args, _inner=getattr(trainer, method), _seen=threads[method]):
                _seen.add(threading.get_ident())
                return _inner(*args)
            setattr(trainer, method, recorded)
        try:
            trainer.run(5, checkpoint_every=5, progress=False)
        finally:
            trainer.close()
        assert threads["act"] == {main}
        assert (threads["absorb"] != {main}) == overlap
        state = trainer.state_dict()
        ends[name] = {k: state[k] for k in ("iteration", "agent", "history")}
    _assert_same(ends["a"], ends["b"])
    assert ends["a"]["iteration"] == ends["sequential"]["iteration"] == 5
    overlapped, sequential = ends["a"]["agent"]["model"], ends["sequential"]["agent"]["model"]
    assert any(not torch.equal(overlapped[k], sequential[k]) for k in overlapped)


def test_a_run_with_angle_bins_learns_a_q_map_per_env_angle_bin_and_keeps_weights_along_the_way(tmp_path):
    trainer = Trainer(dc.replace(TINY, angle_head="bins"), tmp_path, command="pytest")
    try:
        with pytest.raises(ValueError, match="multiple of checkpoint_every"):
            trainer.run(3, checkpoint_every=2, keep_every=3, progress=False)
        trainer.run(3, checkpoint_every=1, keep_every=2, progress=False)
        assert trainer.agent.model.angle_bins == trainer.env.n_angles
    finally:
        trainer.close()
    weights = load_romannet(tmp_path / WEIGHTS)
    assert weights.angle_bins == trainer.env.n_angles and weights.nets["pick"].angle_head is None
    assert "angle head bins" in card_path(tmp_path / WEIGHTS).read_text()
    kept = tmp_path / "romannet_it000002.safetensors"  # weights kept at iteration 2, not at 1 or 3
    assert {p.name for p in tmp_path.glob("romannet_it*")} == {kept.name, card_path(kept).name}
    with safe_open(str(kept), "pt") as f:
        assert f.metadata()["iterations"] == "2"


def test_candidate_mask():
    depth = np.zeros((100, 100), np.float32)
    depth[48:52, 48:52] = 0.05  # an 8 mm block at 2 mm cells, its left edge at column 48
    mask = candidate_mask(depth, False, 0.002)
    assert not mask[PLACE].any()
    assert np.array_equal(mask[PICK], depth > 0.005)
    assert not (mask[PUSH] & mask[PICK]).any()
    push_row = mask[PUSH][50]  # along row 50, 2–6 cm (10–30 cells) left of column 48
    assert push_row[38] and push_row[20] and not push_row[40] and not push_row[5]
    held = candidate_mask(depth, True, 0.002)
    assert held[PLACE].all() and not held[[PUSH, PICK]].any()
    on_objects = candidate_mask(depth, True, 0.002, place_on_objects=True)
    assert np.array_equal(on_objects[PLACE], depth > 0.005) and not on_objects[[PUSH, PICK]].any()
    assert candidate_mask(np.zeros_like(depth), True, 0.002, place_on_objects=True)[PLACE].all()
    empty = candidate_mask(np.zeros_like(depth), False, 0.002)
    assert empty[[PUSH, PICK]].all() and not empty[PLACE].any()


def test_candidate_inset_keeps_picks_and_places_off_an_objects_edges():
    depth = np.zeros((100, 100), np.float32)
    depth[20:45, 20:45] = 0.05  # a 5 cm cube at 2 mm cells
    depth[70:72, 70:72] = 0.05  # a 4 mm sliver: nothing lies 10 mm inside it
    inset = candidate_mask(depth, False, 0.002, inset=0.01)[PICK]
    rows, cols = np.nonzero(inset)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (24, 40, 24, 40) and not inset[70:72, 70:72].any()
    placed = candidate_mask(depth, True, 0.002, place_on_objects=True, inset=0.01)[PLACE]
    assert np.array_equal(placed, inset)
    assert candidate_mask(depth, True, 0.002, inset=0.01)[PLACE].all()  # a place that may go to the table
    sliver = np.where(depth > 0, 0.05, 0.0)[60:80, 60:80]
    assert np.array_equal(candidate_mask(sliver, False, 0.002, inset=0.01)[PICK], sliver > 0.005)


@pytest.mark.slow
def test_a_runs_candidate_inset_overrides_the_envs_and_must_be_a_distance(runs):
    env = config_env(dc.replace(TINY, candidate_inset=0.02))
    try:
        assert env.candidate_inset == 0.02 and type(env).candidate_inset == 0.0
    finally:
        env.close()
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="candidate_inset must be a distance >= 0 m"):
            config_env(dc.replace(TINY, candidate_inset=bad))
    with pytest.raises(ValueError, match="a resumed run may change only"):
        Trainer.resume(runs["out"], {"reward": "base"}, command="pytest")


def test_aligned_picks_are_a_stacking_setting_and_runs_saved_before_it_took_the_nets_angle():
    with pytest.raises(ValueError, match="align_picks is a stacking setting, not one of task 'clutter'"):
        dc.replace(TINY, align_picks=True)
    with pytest.raises(ValueError, match="align_picks is a stacking setting"):
        make_task_env("suction", align_picks=True)
    assert stored_config(dc.asdict(TINY) | {"align_picks": None}).align_picks is None
    legacy = {k: v for k, v in dc.asdict(dc.replace(TINY, task="stacking")).items() if k != "align_picks"}
    assert stored_config(legacy).align_picks is False


def test_failed_action_mask_covers_a_disc_around_each_failure_for_its_primitive_only():
    mask = failed_action_mask((100, 100), [(PICK, 50, 50), (PICK, 50, 53), (PUSH, 0, 0)], radius=2)
    assert mask.shape == (3, 100, 100) and not mask[PLACE].any()
    assert mask[PICK, 50, 48] and mask[PICK, 50, 55] and mask[PICK, 52, 50] and not mask[PICK, 53, 50]
    assert mask[PICK].sum() == 13 + 13 - 2  # two 13-cell discs, 3 columns apart, sharing 2 cells
    assert mask[PUSH, 0, 2] and mask[PUSH].sum() == 6  # a disc clipped by the corner
    assert not failed_action_mask((100, 100), [], radius=2).any()


def test_step_reward_and_progress_reference():
    info = {"primitive": "push", "success": True, "progress": 0.5, "progress_reversal": False}
    assert step_reward("base", info, 0.2) == 1.0
    assert step_reward("tp", info, 0.2) == pytest.approx(0.2 * 0.5)
    assert step_reward("tpg", {**info, "primitive": "pick"}, 0.2) == pytest.approx(0.5)
    assert step_reward("tpg", {**info, "progress_reversal": True}, 0.2) == 0.0
    assert step_reward("tp", info, 0.7) == 0.0  # progress went down
    assert step_reward("tp", {**info, "success": False}, 0.2) == 0.0
    assert progress_reference(info) == 0.5 and progress_reference({**info, "bins_swapped": True}) == 0.0


def test_episode_seeds_are_distinct_per_index_and_stream():
    seeds = {episode_seed(0, i, s) for i in range(50) for s in (0, 1)}
    assert len(seeds) == 100 and episode_seed(0, 3) == episode_seed(0, 3)

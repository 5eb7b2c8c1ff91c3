"""Ape-X-style training on a tiny ClutterRemoval (2 cubes, a 4-channel net): two Ray actors feed
the learner, which checkpoints; the run then resumes from that checkpoint with actors again
(through the CLI) and without them."""

import pytest

from drake_manip.checkpoint import load_checkpoint
from drake_manip.parallel import LOCAL_OBJECT_STORE_BYTES
from drake_manip.rl.actors import ActorPool
from drake_manip.rl.config import TrainConfig
from drake_manip.rl.trainer import CHECKPOINT, Trainer

TINY = TrainConfig(num_objects=2, object_set="cubes", channels=4, blocks=1, batch_size=2, replay_capacity=32,
                   curve_window=4)


@pytest.fixture(scope="module")
def ray_cluster():
    """One local 2-CPU cluster for the module: ActorPool uses a connection already made."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=LOCAL_OBJECT_STORE_BYTES)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def actor_run(ray_cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("actors")
    trainer = Trainer(TINY, out, command="pytest")
    try:
        with ActorPool(trainer, 2, sync_every=2) as pool:
            summary = trainer.run(4, checkpoint_every=2, progress=False, experience=pool.experience())
    finally:
        trainer.close()
    return out, trainer, summary


@pytest.mark.slow
def test_two_actors_feed_the_learner_one_update_per_transition(actor_run):
    out, trainer, summary = actor_run
    assert trainer.iteration == 4 and len(trainer.replay) == 4
    assert all(len(v) == 4 for v in trainer.history.values())
    assert trainer.episodes_started >= 2  # each actor was handed an episode of its own
    assert summary["simulation_failures"] == 0
    state = load_checkpoint(out / CHECKPOINT)
    assert state["iteration"] == 4 and state["replay_files"] == ["replay-000002.npz", "replay-000004.npz"]


@pytest.mark.slow
def test_an_actor_run_resumes_with_actors_and_without(actor_run, script):
    out, trainer, _ = actor_run
    script("training/train_romannet.py").main(["--out", str(out), "--iterations", "6", "--resume", "--actors", "2",
                                               "--no-progress"])
    state = load_checkpoint(out / CHECKPOINT)
    assert state["iteration"] == 6 and len(state["history"]["success"]) == 6
    assert state["episodes_started"] > trainer.episodes_started  # the resumed actors began new episodes
    assert len(state["commands"]) == 2  # the first invocation's command, then the resume's
    alone = Trainer.resume(out, command="pytest")
    try:
        alone.run(7, checkpoint_every=7, progress=False)
    finally:
        alone.close()
    assert load_checkpoint(out / CHECKPOINT)["iteration"] == 7 and len(alone.replay) == 7


@pytest.mark.slow
def test_the_pool_refuses_no_actors_and_use_outside_with(actor_run):
    _, trainer, _ = actor_run
    with pytest.raises(ValueError, match="at least 1"):
        ActorPool(trainer, 0)
    with pytest.raises(RuntimeError, match="with ActorPool"):
        next(ActorPool(trainer, 1).experience())

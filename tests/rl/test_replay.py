"""Tests of the rank-based prioritized replay (dissertation, chapter 6): sampling, weights, storage, state."""

import dataclasses as dc

import numpy as np
import pytest

from drake_manip.rl.replay import RankBasedReplay, ReplayFileError, Transition

SHAPE = (8, 8)


def _transition(i: int, shape=SHAPE, prev_q: bool = False) -> Transition:
    """A transition whose contents encode ``i`` (so stored items can be told apart)."""
    color = np.full((*shape, 3), i % 256, np.uint8)
    depth = np.full(shape, 0.001 * i, np.float32)
    return Transition(color, depth, ("push", "pick", "place")[i % 3], i % shape[0], (2 * i) % shape[1], 0.1 * i,
                      float(i % 2), color, depth + 0.01, i % 5 == 0, np.full(shape, 0.5, np.float32) if prev_q else None)


def test_bytes_per_transition_of_224_heightmaps():
    plain, pac = RankBasedReplay(2), RankBasedReplay(2, with_prev_q=True)
    maps = 2 * (224 * 224 * 3 + 224 * 224 * 2)  # colour uint8 + depth float16, before and after
    candidates = 3 * 224 * 224 // 8  # the next state's candidate actions, a bit each
    scalars = 1 + 2 + 2 + 4 + 4 + 1 + 8  # primitive, row, col, theta, reward, done, priority
    assert plain.bytes_per_transition == maps + candidates + scalars == 520_598
    assert pac.bytes_per_transition == maps + candidates + scalars + 224 * 224 * 2 == 620_950
    assert plain.nbytes == 2 * 520_598


def test_add_and_sample_return_what_was_stored():
    buffer = RankBasedReplay(10, shape=SHAPE)
    for i in range(4):
        assert buffer.add(_transition(i)) == i
    batch = buffer.sample(16, np.random.default_rng(0))
    for k, i in enumerate(batch.indices):
        t = _transition(int(i))
        assert batch.color[k, 0, 0, 0] == t.color[0, 0, 0] and batch.color.dtype == np.uint8
        assert batch.depth.dtype == np.float16 and batch.depth[k, 0, 0] == pytest.approx(t.depth[0, 0], abs=1e-4)
        assert (batch.primitive[k], batch.row[k], batch.col[k]) == (("push", "pick", "place").index(t.primitive), t.row, t.col)
        assert batch.theta[k] == pytest.approx(t.theta) and batch.reward[k] == t.reward and batch.done[k] == t.done
    assert batch.prev_q is None and set(batch.indices) <= {0, 1, 2, 3}


def test_float16_depth_is_finer_than_a_quarter_millimetre():
    heights = np.linspace(0.0, 0.4, 64, dtype=np.float32).reshape(SHAPE)
    buffer = RankBasedReplay(1, shape=SHAPE)
    t = _transition(0)
    t.depth = heights
    buffer.add(t)
    stored = buffer.sample(1, np.random.default_rng(0)).depth[0].astype(np.float32)
    assert np.abs(stored - heights).max() < 2.5e-4


def test_ring_buffer_overwrites_the_oldest():
    buffer = RankBasedReplay(3, shape=SHAPE)
    for i in range(5):
        buffer.add(_transition(i))
    assert len(buffer) == 3
    colors = {int(c) for c in buffer.sample(30, np.random.default_rng(1)).color[:, 0, 0, 0]}
    assert colors == {2, 3, 4}


def test_rank_based_sampling_follows_the_rank_distribution():
    n, alpha = 20, 0.7
    buffer = RankBasedReplay(n, shape=SHAPE, alpha=alpha)
    for i in range(n):
        buffer.add(_transition(i))
    buffer.update_priorities(np.arange(n), np.linspace(0.05, 1.0, n))  # item n−1 has rank 1
    rng = np.random.default_rng(42)
    counts = np.bincount(np.concatenate([buffer.sample(8, rng).indices for _ in range(2000)]), minlength=n)
    frequency = counts[::-1] / counts.sum()  # by rank
    expected = np.arange(1, n + 1) ** -alpha
    expected /= expected.sum()
    assert counts[n - 1] > 3 * counts[0]  # the largest |TD error| is drawn far more often than the smallest
    assert np.abs(frequency - expected).max() < 0.01
    assert np.all(np.diff(frequency[:5]) < 0)


def test_importance_weights_are_normalised_by_the_largest():
    n, alpha, beta = 10, 0.7, 0.5
    buffer = RankBasedReplay(n, shape=SHAPE, alpha=alpha, beta=beta)
    for i in range(n):
        buffer.add(_transition(i))
    buffer.update_priorities(np.arange(n), np.arange(1, n + 1, dtype=float))
    batch = buffer.sample(n, np.random.default_rng(3))
    p = np.arange(1, n + 1) ** -alpha
    p /= p.sum()
    rank = n - batch.indices  # priority i + 1 → rank n − i
    expected = (n * p[rank - 1]) ** -beta / (n * p[-1]) ** -beta
    assert batch.weights == pytest.approx(expected, rel=1e-5)
    assert batch.weights.max() <= 1.0 and batch.weights.min() > 0
    assert buffer.sample(n, np.random.default_rng(3), beta=0.0).weights == pytest.approx(np.ones(n))


def test_new_items_get_the_largest_priority_so_far():
    buffer = RankBasedReplay(4, shape=SHAPE)
    buffer.add(_transition(0))
    buffer.add(_transition(1))
    buffer.update_priorities(np.array([0, 1]), np.array([-3.0, 0.5]))  # priority is |TD error|
    buffer.add(_transition(2))
    assert buffer.state_dict()["priority"].tolist() == [3.0, 0.5, 3.0]


def test_state_round_trips_through_npz_without_pickle(tmp_path):
    buffer = RankBasedReplay(6, shape=SHAPE, with_prev_q=True)
    for i in range(8):
        buffer.add(_transition(i, prev_q=True))
    buffer.update_priorities(np.array([1, 4]), np.array([5.0, 0.01]))
    path = buffer.save(tmp_path / "replay.npz")
    with np.load(path, allow_pickle=False) as stored:
        assert all(stored[key].dtype != object for key in stored.files)
    loaded = RankBasedReplay.load(path)
    a, b = buffer.sample(5, np.random.default_rng(9)), loaded.sample(5, np.random.default_rng(9))
    names = ("color", "depth", "primitive", "row", "col", "theta", "reward", "next_depth", "done", "prev_q", "indices", "weights")
    for name in names:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert buffer.add(_transition(9, prev_q=True)) == loaded.add(_transition(9, prev_q=True)) == 2
    with pytest.raises(ValueError, match=r"\(capacity, shape, with_prev_q\)"):
        RankBasedReplay(7, shape=SHAPE, with_prev_q=True).load_state_dict(buffer.state_dict())


def test_parts_saved_since_each_checkpoint_rebuild_the_buffer_across_wrap_around(tmp_path):
    """A part holds only the slots written since `since`; the first file and its parts in order
    give the buffer, also once the ring has wrapped; a part over a whole round is the whole buffer."""
    buffer = RankBasedReplay(5, shape=SHAPE, with_prev_q=True)
    paths, since = [], None
    for step, count in enumerate((3, 2, 4, 1)):  # 10 added: twice round the ring
        for i in range(count):
            buffer.add(_transition(10 * step + i, prev_q=True))
        buffer.update_priorities(np.array([0, len(buffer) - 1]), np.array([2.0 + step, 0.1]))
        paths.append(buffer.save(tmp_path / f"part{step}.npz", since=since))
        since = buffer.added
    with np.load(paths[1]) as part:
        assert part["slots"].tolist() == [3, 4] and part["data/depth"].shape == (2, *SHAPE)
    with np.load(paths[2]) as part:
        assert part["slots"].tolist() == [0, 1, 2, 3]
    loaded = RankBasedReplay.load(paths)
    for key, value in buffer.state_dict().items():
        assert np.array_equal(loaded.state_dict()[key], value), key
    assert loaded.added == buffer.added == 10
    # The last two parts wrote every slot again (the trainer then deletes the first two).
    assert np.array_equal(RankBasedReplay.load(paths[2:]).state_dict()["data/depth"], buffer.state_dict()["data/depth"])
    with pytest.raises(ReplayFileError, match=r"part2.npz: .* leave 1 of 5 slots unwritten \(a part missing\?\)"):
        RankBasedReplay.load(paths[2:3])
    assert "slots" not in buffer.state_dict(since=buffer.added - 5)  # a whole round: every slot
    with pytest.raises(ValueError, match=r"since must lie in \[0, 10\]"):
        buffer.state_dict(since=11)


def test_missing_truncated_and_foreign_replay_files_are_named(tmp_path):
    buffer = RankBasedReplay(4, shape=SHAPE)
    for i in range(4):
        buffer.add(_transition(i))
    data = buffer.save(tmp_path / "replay.npz").read_bytes()
    with pytest.raises(ReplayFileError, match=r"missing.npz: replay file not found"):
        RankBasedReplay.load(tmp_path / "missing.npz")
    for name, content in [("half.npz", data[: len(data) // 2]), ("tail.npz", data[:-40]), ("text.npz", b"not a zip")]:
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ReplayFileError, match=rf"{name}: not a readable replay file \(truncated or corrupt\?\)"):
            RankBasedReplay.load(tmp_path / name)
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))  # an .npz, but not a buffer's
    with pytest.raises(ReplayFileError, match=r"other.npz: .*KeyError"):
        RankBasedReplay.load(tmp_path / "other.npz")


def test_a_saved_buffer_of_table_heightmaps_is_compressed(tmp_path):
    """A flat table with one block (what heightmaps mostly are) is stored far below its raw bytes."""
    shape = (224, 224)
    color = np.full((*shape, 3), 120, np.uint8)
    depth = np.zeros(shape, np.float32)
    color[100:125, 80:130], depth[100:125, 80:130] = (200, 40, 40), 0.05
    buffer = RankBasedReplay(4, shape=shape)
    for _ in range(4):
        buffer.add(Transition(color, depth, "pick", 112, 105, 0.0, 1.0, color, depth, False))
    path = buffer.save(tmp_path / "replay.npz")
    assert path.stat().st_size < buffer.nbytes / 20
    assert np.array_equal(RankBasedReplay.load(path).state_dict()["data/depth"], buffer.state_dict()["data/depth"])


def test_next_candidates_round_trip_and_default_to_every_action(tmp_path):
    buffer = RankBasedReplay(3, shape=SHAPE)
    mask = np.random.default_rng(1).random((3, *SHAPE)) < 0.3
    buffer.add(_transition(0))
    buffer.add(dc.replace(_transition(1), next_candidates=mask))
    loaded = RankBasedReplay.load(buffer.save(tmp_path / "replay.npz"))
    batch = loaded.sample(2, np.random.default_rng(0))
    stored = {int(i): batch.next_candidates[k] for k, i in enumerate(batch.indices)}
    assert stored[0].all() and np.array_equal(stored[1], mask)
    with pytest.raises(ValueError, match=r"next_candidates: expected bool \(3, 8, 8\), got int64 \(8, 8\)"):
        buffer.add(dc.replace(_transition(2), next_candidates=np.ones(SHAPE, int)))


def test_a_buffer_saved_without_next_candidates_loads_with_every_action(tmp_path):
    """Replay files saved before next-state candidates were stored (1569c47) have none: their targets took every action."""
    buffer = RankBasedReplay(2, shape=SHAPE)
    buffer.add(dc.replace(_transition(0), next_candidates=np.zeros((3, *SHAPE), bool)))
    state = {k: v for k, v in buffer.state_dict().items() if k != "data/next_candidates"}
    np.savez(tmp_path / "old.npz", **state)
    assert RankBasedReplay.load(tmp_path / "old.npz").sample(1, np.random.default_rng(0)).next_candidates.all()


def test_bad_transitions_name_expected_and_got():
    buffer = RankBasedReplay(2, shape=SHAPE)
    t = _transition(1)
    t.color = t.color.astype(np.float32)
    with pytest.raises(ValueError, match="color: expected dtype uint8, got float32"):
        buffer.add(t)
    t = _transition(1)
    t.next_depth = np.zeros((8, 9), np.float32)
    with pytest.raises(ValueError, match=r"next_depth: expected shape \(8, 8\), got \(8, 9\)"):
        buffer.add(t)
    with pytest.raises(ValueError, match="lacks prev_q"):
        RankBasedReplay(2, shape=SHAPE, with_prev_q=True).add(_transition(1))
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(1, np.random.default_rng(0))
    assert len(buffer) == 0

"""drake_manip.parallel: local processes and a local Ray cluster give the sequential results seed
for seed, also when a worker dies mid-run after finishing its episode (which is reported); one
worker's memory stays bounded over many episodes."""

import os

import numpy as np
import pytest

from drake_manip import parallel
from drake_manip.parallel import WorkerDied, run_episodes
from drake_manip.protocols.results import outcomes
from drake_manip.scenarios import isolated

CRASH_SEED = 2  # of the isolated runs below: its worker dies once, after running it
ISOLATED = ["--policy", "baseline", "--runs", "4", "--seed", "0"]


def draw(seed):
    """A cheap episode that depends only on its seed (importable by spawned workers)."""
    return np.random.default_rng(seed).integers(0, 1000, 3).tolist()


LEAK_MB = 8
_kept = []  # what leaking episodes keep alive in their process


def leak(seed):
    """An episode that leaves LEAK_MB alive in its process, as each Drake station built does (about
    80 MB, benchmarks/station_memory.py), and returns (process id, resident MB after it)."""
    _kept.append(np.ones(LEAK_MB * 2**20, np.uint8))  # written, so resident
    with open("/proc/self/statm") as f:
        return os.getpid(), int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def crash_once(monkeypatch, tmp_path, seed):
    """Arm the test hook: the worker that runs `seed` dies on its first try; returns the marker."""
    marker = tmp_path / "crashed"
    monkeypatch.setenv(parallel.CRASH_KEY, repr(seed))
    monkeypatch.setenv(parallel.CRASH_MARKER, str(marker))
    return marker


def test_in_process_returns_seed_order_and_reports_each_seed_once():
    seen = []
    assert run_episodes(draw, [3, 1, 2], progress=lambda s, r: seen.append(s)) == [draw(3), draw(1), draw(2)]
    assert seen == [3, 1, 2]


def test_rejects_duplicate_seeds_and_worker_counts_below_one():
    with pytest.raises(ValueError, match="unique"):
        run_episodes(draw, [1, 1])
    with pytest.raises(ValueError, match="at least 1"):
        run_episodes(draw, [1], workers=0)


def test_processes_rerun_the_episode_of_a_dead_worker_count_it_once_and_say_so(tmp_path, monkeypatch):
    marker = crash_once(monkeypatch, tmp_path, 3)
    seen, reruns = [], []
    results = run_episodes(draw, range(6), workers=2, progress=lambda s, r: seen.append(s),
                           rerun=lambda s, deaths: reruns.append((s, deaths)))
    assert marker.exists()
    assert results == [draw(s) for s in range(6)]
    assert sorted(seen) == list(range(6))
    assert (3, 1) in reruns  # episodes in flight beside it lost the pool too, and are re-run as well


def test_memory_stays_flat_over_30_episodes_on_one_worker():
    """--workers 1 (and so --meshcat / --record) ran every episode in this process: 30 leaking
    episodes grew it by 30 x LEAK_MB. Now no process runs more than TASKS_PER_WORKER of them."""
    try:
        measured = run_episodes(leak, range(30), workers=1)
    finally:
        _kept.clear()
    pids = [pid for pid, _ in measured]
    assert len(set(pids)) == 30 // parallel.TASKS_PER_WORKER and os.getpid() not in pids
    resident = [mb for _, mb in measured]
    assert max(resident) - min(resident) < (parallel.TASKS_PER_WORKER + 2) * LEAK_MB


def test_an_episode_whose_worker_dies_on_every_allowed_try_is_reported(tmp_path, monkeypatch):
    crash_once(monkeypatch, tmp_path, 1)
    with pytest.raises(WorkerDied, match=r"episode\(s\) \[1\] lost their worker on each of 1 tries"):
        run_episodes(draw, [1], workers=2, max_retries=0)


def test_with_lost_a_hopeless_episode_gets_a_stand_in_and_the_others_go_on(tmp_path, monkeypatch):
    crash_once(monkeypatch, tmp_path, 1)
    stand_in = lambda seed, error: ["lost", seed, str(error)]
    seeds = range(parallel.TASKS_PER_WORKER + 2)  # one recycled worker: no other episode shares the crash
    results = run_episodes(draw, seeds, max_retries=0, lost=stand_in)
    assert [r for s, r in zip(seeds, results) if s != 1] == [draw(s) for s in seeds if s != 1]
    assert results[1][:2] == ["lost", 1] and "lost their worker" in results[1][2]


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    return isolated.main([*ISOLATED, "--out", str(tmp_path_factory.mktemp("sequential"))])


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A local 2-CPU Ray cluster whose workers carry the crash hook for ("baseline", CRASH_SEED);
    the hook is disarmed while its marker file exists."""
    ray = pytest.importorskip("ray")
    marker = tmp_path_factory.mktemp("ray") / "crashed"
    ray.init(address="local", num_cpus=2, include_dashboard=False,
             object_store_memory=parallel.LOCAL_OBJECT_STORE_BYTES,
             runtime_env={"env_vars": {parallel.CRASH_KEY: repr(("baseline", CRASH_SEED)),
                                       parallel.CRASH_MARKER: str(marker)}})
    yield marker
    ray.shutdown()


def _on_ray(tmp_path):
    return isolated.main([*ISOLATED, "--workers", "2", "--ray-address", "local", "--out", str(tmp_path)])


@pytest.mark.slow
def test_ray_cluster_of_two_workers_reproduces_the_sequential_metrics(ray_cluster, sequential, tmp_path):
    ray_cluster.touch()
    results = _on_ray(tmp_path)
    assert results["complete"] and outcomes(results) == outcomes(sequential)
    assert results["summary"]["baseline"]["pick_success_rate"] == sequential["summary"]["baseline"]["pick_success_rate"]


@pytest.mark.slow
def test_ray_worker_killed_mid_run_still_gives_complete_unduplicated_results(ray_cluster, sequential, tmp_path,
                                                                            capsys):
    ray_cluster.unlink(missing_ok=True)
    results = _on_ray(tmp_path)
    assert ray_cluster.exists(), "the worker running the crash seed did not die"
    assert results["runs_finished"] == 4 and outcomes(results) == outcomes(sequential)
    assert results["worker_deaths"] == [{"policy": "baseline", "run": CRASH_SEED, "deaths": 1}]  # and in the log:
    assert f"baseline run {CRASH_SEED}: its worker process died (time 1); running it again" in capsys.readouterr().out

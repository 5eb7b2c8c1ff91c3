"""The clutter protocol end to end with the baseline policy: a short run writes a valid
results.json, and spreading it over worker processes changes no attempt."""

import json
import sys

import pytest

from drake_manip.scenarios import clutter
from drake_manip.scenarios._protocol_cli import outcomes

SHORT = ["--policy", "baseline", "--objects", "3", "--runs", "1"]


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    out = tmp_path_factory.mktemp("clutter")
    return clutter.main([*SHORT, "--out", str(out)]), out / "results.json"


def test_short_clutter_run_completes_and_writes_valid_results(sequential):
    results, path = sequential
    assert json.loads(path.read_text()) == results
    assert results["protocol"] == "clutter" and results["objects_per_run"] == 3 and results["complete"]
    attempts = results["attempts"]
    assert 1 <= len(attempts) <= 3 + 10  # each object, or the run ended after failures
    assert [a["index"] for a in attempts] == list(range(len(attempts)))
    assert {a["outcome"] for a in attempts} <= {"in basket", "dropped on table", "dropped off table", "not lifted"}
    assert not any(a["success"] and a["outcome"] == "not lifted" for a in attempts)
    summary = results["summary"]["baseline"]
    assert summary["attempts"] == len(attempts) and summary["successes"] == sum(a["success"] for a in attempts)


@pytest.mark.slow
def test_two_workers_give_identical_attempts(sequential, tmp_path):
    assert outcomes(clutter.main([*SHORT, "--workers", "2", "--out", str(tmp_path)])) == outcomes(sequential[0])


def test_live_view_with_workers_and_ray_without_ray_fail_clearly(tmp_path, monkeypatch):
    with pytest.raises(SystemExit, match="--workers 1"):
        clutter.main([*SHORT, "--meshcat", "--workers", "2", "--out", str(tmp_path)])
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(SystemExit, match=r"drake-manip\[ray\]"):
        clutter.main([*SHORT, "--ray-address", "auto", "--out", str(tmp_path)])


def test_a_failed_simulation_ends_its_run_and_is_recorded_not_counted(tmp_path, monkeypatch):
    from drake_manip.scenarios import _protocol_cli

    real = _protocol_cli.attempt_pick_and_place

    def blow_up_on_the_second(station, simulator, policy, name, run, index, failed):
        if index == 1:
            raise RuntimeError("SceneGraph encountered a non-finite value (test)")
        return real(station, simulator, policy, name, run, index, failed)

    monkeypatch.setattr(_protocol_cli, "attempt_pick_and_place", blow_up_on_the_second)
    results = clutter.main([*SHORT, "--out", str(tmp_path)])
    attempts = results["attempts"]
    assert len(attempts) == 2 and attempts[1]["outcome"] == "simulation failed"
    assert "non-finite value (test)" in attempts[1]["pick_status"]
    summary = results["summary"]["baseline"]
    assert summary["attempts"] == 1 and summary["simulation_failures"] == 1


@pytest.mark.slow
def test_resume_keeps_the_finished_runs_and_runs_only_the_new_ones(sequential, tmp_path, monkeypatch):
    from drake_manip.scenarios import _protocol_cli

    results, path = sequential
    (tmp_path / "results.json").write_text(path.read_text())
    seeds_run = []
    real = _protocol_cli.run_one
    monkeypatch.setattr(_protocol_cli, "run_one", lambda settings, key, **kw: seeds_run.append(key) or real(settings, key, **kw))
    resumed = clutter.main([*SHORT[:-1], "2", "--resume", "--out", str(tmp_path)])
    assert seeds_run == [("baseline", 1)]  # run 0 came from the file
    assert resumed["runs_finished"] == 2 and {a["run"] for a in resumed["attempts"]} == {0, 1}
    assert outcomes(resumed)[:len(results["attempts"])] == outcomes(results)


def test_resume_refuses_results_of_other_settings_naming_them(sequential, tmp_path):
    (tmp_path / "results.json").write_text(sequential[1].read_text())
    with pytest.raises(SystemExit, match=r"objects_per_run 3 \(now 4\)"):
        clutter.main(["--policy", "baseline", "--objects", "4", "--runs", "1", "--resume", "--out", str(tmp_path)])
    (tmp_path / "results.json").write_text("{not json")
    with pytest.raises(SystemExit, match="not a protocol results file"):
        clutter.main([*SHORT, "--resume", "--out", str(tmp_path)])

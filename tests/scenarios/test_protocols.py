"""The clutter protocol end to end with the baseline policy: a short run writes a valid
results.json, and spreading it over worker processes changes no attempt."""

import json
import os
import sys

import pytest

from drake_manip.protocols.results import outcomes
from drake_manip.scenarios import clutter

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


def test_failed_simulations_are_undone_recorded_and_the_run_goes_on(tmp_path, monkeypatch):
    from drake_manip import recovery

    real, picks = recovery.run_primitive, []

    def faulty(station, simulator, primitive, *args, **kwargs):
        """The second pick and its safe retry fail (not recovered); the fourth pick fails once (recovered)."""
        if primitive == "pick":
            picks.append(len(picks) + 1)
            if picks[-1] in (2, 3, 5):
                raise RuntimeError(f"SceneGraph encountered a non-finite value (test, pick call {picks[-1]})")
        return real(station, simulator, primitive, *args, **kwargs)

    monkeypatch.setattr(recovery, "run_primitive", faulty)
    results = clutter.main([*SHORT, "--perturb", "1e-6", "--out", str(tmp_path)])
    assert results["perturb"] == 1e-6 and results["complete"]
    attempts = results["attempts"]
    failed = [a for a in attempts if a["outcome"] == "simulation failed"]
    assert len(failed) == 1 and "pick call 3" in failed[0]["pick_status"]
    assert [r["recovered"] for r in failed[0]["recoveries"]] == [False]
    recovered = [r for a in attempts for r in a["recoveries"] if r["recovered"]]
    assert len(recovered) == 1 and "pick call 5" in recovered[0]["error"]
    assert attempts.index(failed[0]) < len(attempts) - 1  # the run went on from the state before it
    summary = results["summary"]["baseline"]
    assert summary["attempts"] == len(attempts) - 1 and summary["simulation_failures"] == 1
    assert summary["recoveries"] == 2 and summary["recovered"] == 1


@pytest.mark.slow
def test_resume_keeps_the_finished_runs_and_runs_only_the_new_ones(sequential, tmp_path, monkeypatch):
    from drake_manip.protocols import runner

    results, path = sequential
    (tmp_path / "results.json").write_text(path.read_text())
    seeds_run = []
    real = runner.run_one
    monkeypatch.setattr(runner, "run_one", lambda settings, key, **kw: seeds_run.append(key) or real(settings, key, **kw))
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


def test_a_finished_results_file_is_kept_unless_resumed_or_overwritten(sequential, tmp_path, monkeypatch):
    from drake_manip.protocols import runner

    finished = sequential[1].read_text()
    (tmp_path / "results.json").write_text(finished)
    with pytest.raises(SystemExit, match="results.json exists: pass --resume .*, --overwrite to replace it"):
        clutter.main(["--policy", "baseline", "--objects", "1", "--runs", "1", "--out", str(tmp_path)])
    assert (tmp_path / "results.json").read_text() == finished
    monkeypatch.setattr(runner, "run_one", lambda settings, key, **kw: [])  # no simulation needed here
    replaced = clutter.main(["--policy", "baseline", "--objects", "1", "--runs", "1", "--overwrite", "--out", str(tmp_path)])
    assert replaced["objects_per_run"] == 1 and json.loads((tmp_path / "results.json").read_text()) == replaced


@pytest.mark.parametrize("flags, message", [
    (["--runs", "-1"], "argument --runs: expected an integer >= 1, got '-1'"),
    (["--objects", "0"], "argument --objects: expected an integer >= 1, got '0'"),
    (["--objects", "-3"], "argument --objects: expected an integer >= 1, got '-3'"),
    (["--max-failures", "0"], "argument --max-failures: expected an integer >= 1, got '0'"),
    (["--max-failures", "-1"], "argument --max-failures: expected an integer >= 1, got '-1'"),
    (["--workers", "0"], "argument --workers: expected an integer >= 1, got '0'"),
    (["--resume", "--overwrite"], "argument --overwrite: not allowed with argument --resume"),
])
def test_nonsense_counts_are_refused_naming_the_flag(flags, message, tmp_path, capsys):
    with pytest.raises(SystemExit):
        clutter.main(["--policy", "baseline", *flags, "--out", str(tmp_path)])
    assert message in capsys.readouterr().err and not (tmp_path / "results.json").exists()


def test_more_objects_than_the_workspace_holds_and_an_unusable_out_are_refused(tmp_path):
    with pytest.raises(SystemExit, match="--objects 1000: the ur5e cell's workspace holds at most 64 objects"):
        clutter.main(["--policy", "baseline", "--objects", "1000", "--out", str(tmp_path)])
    (tmp_path / "afile").write_text("")
    with pytest.raises(SystemExit, match=r"afile/sub: cannot create the output folder \(Not a directory"):
        clutter.main([*SHORT, "--out", str(tmp_path / "afile" / "sub")])


def test_a_second_run_on_the_same_out_is_refused_while_the_first_holds_it(tmp_path):
    from drake_manip.live_results import exclusive

    with exclusive(tmp_path / "results.json"):
        with pytest.raises(SystemExit, match=rf"results.json is being written by process {os.getpid()}"):
            clutter.main([*SHORT, "--out", str(tmp_path)])
    assert not (tmp_path / "results.json").exists()


def test_wrong_weights_are_refused_before_any_run_starts(tmp_path, monkeypatch):
    from safetensors.torch import save_file

    from drake_manip.models.grconvnet import GRConvNet
    from drake_manip.models.weights import read_metadata, save_weights
    from drake_manip.protocols import runner

    monkeypatch.setattr(runner, "run_episodes", lambda *a, **kw: pytest.fail("a run started"))
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"\x00" * 64)
    header = read_metadata(save_weights(GRConvNet(channels=8), tmp_path / "real.safetensors"))
    narrow = tmp_path / "narrow.safetensors"  # its header says 8 channels, its tensors have 4
    save_file(GRConvNet(channels=4).state_dict(), str(narrow), metadata=header)
    for weights, message in [(garbage, "garbage.safetensors: not a readable safetensors file"),
                             (narrow, "narrow.safetensors: .* tensors have the wrong shape")]:
        with pytest.raises(SystemExit, match=f"--weights: .*{message}"):
            clutter.main(["--policy", "grconvnet", "--weights", str(weights), "--runs", "1", "--out",
                          str(tmp_path / weights.stem)])

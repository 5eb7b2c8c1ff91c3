"""The RoManNet CLIs end to end on a tiny env: a training run killed with SIGKILL resumes from its
last checkpoint; flags that contradict the stored run are refused; evaluation writes its report,
resumes a stopped one to the uninterrupted runs, and on two worker processes gives the sequential
runs exactly. Only the killed run and the evaluation's workers are subprocesses; the rest call the
scripts' `main` in this process (each fresh interpreter costs seconds of imports on shared cores)."""

import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_manip.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--task", "clutter", "--num-objects", "2", "--object-set", "cubes", "--channels", "8", "--blocks", "1",
        "--batch-size", "2", "--replay-capacity", "64", "--curve-window", "4"]


def _checkpoint_iteration(out: Path) -> int:
    return load_checkpoint(out / "checkpoint.safetensors")["iteration"] if (out / "checkpoint.safetensors").exists() else 0


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory, script):
    out = tmp_path_factory.mktemp("cli") / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "training" / "train_romannet.py"), "--out", str(out),
                             "--iterations", "40", "--checkpoint-every", "1", "--no-progress", *TINY],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while _checkpoint_iteration(out) < 1:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "no checkpoint within 90 s"
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = _checkpoint_iteration(out)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        script("training/train_romannet.py").main(["--out", str(out), "--iterations", str(saved + 2), "--resume",
                                                   "--no-progress"])
    return out, saved, printed.getvalue()


@pytest.mark.slow
def test_killed_run_resumes_from_its_last_checkpoint(killed_and_resumed):
    out, saved, printed = killed_and_resumed
    assert f"at iteration {saved}" in printed
    state = load_checkpoint(out / "checkpoint.safetensors")
    assert state["iteration"] == saved + 2 and len(state["history"]["success"]) == saved + 2
    assert state["episodes_started"] >= 2  # the resumed run began a new episode
    assert sorted(p.name for p in out.glob("replay-*.npz")) == state["replay_files"] and not list(out.glob("*.tmp"))
    assert len((out / "learning_curve.csv").read_text().splitlines()) == saved + 3


@pytest.mark.slow
def test_resume_refuses_flags_that_contradict_the_stored_run(killed_and_resumed, script):
    out, _, _ = killed_and_resumed
    train_cli = script("training/train_romannet.py")
    with pytest.raises(SystemExit, match="reward"):
        train_cli.main(["--out", str(out), "--iterations", "99", "--resume", "--reward", "base"])
    with pytest.raises(SystemExit, match="--resume"):
        train_cli.main(["--out", str(out), "--iterations", "99"])


@pytest.mark.slow
def test_resume_may_change_the_candidate_inset_and_says_so(killed_and_resumed, tmp_path, capsys, script):
    out = tmp_path / "run"
    shutil.copytree(killed_and_resumed[0], out)
    saved = _checkpoint_iteration(out)
    script("training/train_romannet.py").main(["--out", str(out), "--iterations", str(saved + 1), "--resume",
                                               "--candidate-inset", "0.01", "--no-progress"])
    assert f"candidate_inset changes from None to 0.01 from iteration {saved} on" in capsys.readouterr().out
    state = load_checkpoint(out / "checkpoint.safetensors")
    assert state["iteration"] == saved + 1 and state["config"]["candidate_inset"] == 0.01


@pytest.mark.slow
def test_evaluation_reports_metrics_and_extends_the_model_card(killed_and_resumed, tmp_path, capsys, script):
    out, _, _ = killed_and_resumed
    report_path = tmp_path / "eval.json"
    script("training/evaluate_romannet.py").main(["--weights", str(out / "romannet.safetensors"), "--task", "clutter", "--num-objects", "2",
                       "--object-set", "cubes", "--runs", "1", "--max-actions", "2", "--out", str(report_path),
                       "--card", "--avoid-repeated-failures", "--perturb", "1e-6"])
    report = json.loads(report_path.read_text())
    assert report["avoid_repeated_failures"] is True and report["perturb"] == 1e-6
    metrics = report["results"]["clutter"]
    assert metrics["runs"] == 1 and 1 <= metrics["actions"] <= 2
    assert set(metrics) >= {"completion_rate", "pick_success", "action_efficiency"}
    printed = capsys.readouterr().out
    assert "completion_rate" in printed
    run = report["runs"][0]
    assert run["recoveries"] == []  # no failed simulation in this short run
    picks = [s for p, s in zip(run["primitives"], run["successes"]) if p == "pick"]
    assert f"clutter run 1/1: {run['done_reason']} after {len(run['primitives'])} actions, " \
           f"{sum(picks)}/{len(picks)} picks successful" in printed  # a stopped evaluation keeps its figures
    assert "## Evaluation: clutter" in (out / "romannet.md").read_text()


@pytest.mark.slow
def test_evaluation_on_two_worker_processes_equals_the_sequential_one(killed_and_resumed, tmp_path, script):
    out, _, _ = killed_and_resumed
    evaluate = script("training/evaluate_romannet.py").main
    common = ["--weights", str(out / "romannet.safetensors"), "--task", "clutter", "--num-objects", "2",
              "--object-set", "cubes", "--runs", "3", "--max-actions", "2", "--seed", "5"]
    sequential = evaluate([*common, "--workers", "1", "--out", str(tmp_path / "sequential.json")])
    parallel = evaluate([*common, "--workers", "2", "--out", str(tmp_path / "parallel.json")])
    assert [r["run"] for r in parallel["runs"]] == [0, 1, 2]
    assert parallel["runs"] == sequential["runs"] and parallel["results"] == sequential["results"]


@pytest.mark.slow
def test_a_stopped_evaluation_resumes_to_the_uninterrupted_runs(killed_and_resumed, tmp_path, script, capsys):
    out, _, _ = killed_and_resumed
    evaluate = script("training/evaluate_romannet.py").main
    common = ["--weights", str(out / "romannet.safetensors"), "--task", "clutter", "--num-objects", "2",
              "--object-set", "cubes", "--max-actions", "2", "--seed", "5"]
    whole = evaluate([*common, "--runs", "3", "--out", str(tmp_path / "whole.json")])
    part = tmp_path / "part.json"
    evaluate([*common, "--runs", "1", "--out", str(part)])  # what a run stopped after its first run has written
    capsys.readouterr()
    resumed = evaluate([*common, "--runs", "3", "--out", str(part), "--resume"])
    printed = capsys.readouterr().out
    assert "1 of 3 runs kept" in printed and "run 1/3" not in printed and "run 3/3" in printed
    assert resumed["complete"] and resumed["runs"] == whole["runs"] and resumed["results"] == whole["results"]
    with pytest.raises(SystemExit, match="seed 5 \\(now 6\\)"):
        evaluate([*common[:-1], "6", "--runs", "3", "--out", str(part), "--resume"])


def test_evaluation_refuses_aligned_picks_outside_stacking(script, capsys, tmp_path):
    with pytest.raises(SystemExit):
        script("training/evaluate_romannet.py").main(["--weights", str(tmp_path / "any.safetensors"), "--task", "clutter",
                                                      "--align-picks"])
    assert "--align-picks is for --task stacking, not clutter" in capsys.readouterr().err


def test_evaluation_files_record_whether_stacking_picks_were_aligned(script):
    aligned_picks = script("training/evaluate_romannet.py").aligned_picks
    assert aligned_picks("stacking", None) is True and aligned_picks("stacking", False) is False
    assert aligned_picks("clutter", None) is None  # as files written before the setting existed


def test_nonsense_counts_are_refused_naming_the_flag(script, capsys, tmp_path):
    train_cli, evaluate = script("training/train_romannet.py"), script("training/evaluate_romannet.py")
    weights = _romannet_weights(tmp_path)
    for main, flags, message in [
        (train_cli.main, ["--out", str(tmp_path / "run"), "--iterations", "-3"], "--iterations: expected an integer >= 1, got '-3'"),
        (train_cli.main, ["--out", str(tmp_path / "run"), "--iterations", "5", "--case", "12"],
         "--case: expected an integer from 1 to 11, got '12'"),
        (evaluate.main, ["--weights", str(weights), "--task", "clutter", "--runs", "-1"], "--runs: expected an integer >= 1, got '-1'"),
        (evaluate.main, ["--weights", str(weights), "--task", "clutter", "--num-objects", "0"],
         "--num-objects: expected an integer >= 1, got '0'"),  # was read as "not given": 30 objects
        (evaluate.main, ["--weights", str(weights), "--task", "clutter", "--perturb=-1e-6"],
         "--perturb: expected a finite number >= 0, got '-1e-6'"),
    ]:
        with pytest.raises(SystemExit):
            main(flags)
        assert message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def _romannet_weights(folder: Path, tensors_of_channels: int | None = None) -> Path:
    """A small RoManNet weights file; with `tensors_of_channels`, its tensors are of another width
    than its header says (a file that loads as safetensors but not as the model it names)."""
    from safetensors.torch import save_file

    from drake_manip.models.romannet import RoManNet, save_romannet

    path = folder / "romannet.safetensors"
    model = save_romannet(RoManNet(8, blocks=1), path)
    if tensors_of_channels is not None:
        from safetensors import safe_open

        with safe_open(str(model), framework="pt") as f:
            header = f.metadata()
        save_file({k: v.contiguous() for k, v in RoManNet(tensors_of_channels, blocks=1).state_dict().items()}, str(path),
                  metadata=header)
    return path


def test_evaluation_checks_its_weights_output_and_earlier_results_before_any_run(script, capsys, tmp_path):
    evaluate = script("training/evaluate_romannet.py")
    bad = _romannet_weights(tmp_path, tensors_of_channels=4)
    with pytest.raises(SystemExit):
        evaluate.main(["--weights", str(bad), "--task", "clutter"])
    assert f"{bad}: tensors do not match the architecture" in capsys.readouterr().err
    weights, earlier = _romannet_weights(tmp_path), tmp_path / "eval.json"
    earlier.write_text('{"complete": true}')
    common = ["--weights", str(weights), "--task", "clutter", "--runs", "1", "--out"]
    with pytest.raises(SystemExit, match="eval.json exists: pass --resume .* --overwrite"):
        evaluate.main([*common, str(earlier)])
    assert earlier.read_text() == '{"complete": true}'
    with pytest.raises(SystemExit, match="cannot create the output folder"):
        evaluate.main([*common, str(earlier / "sub" / "eval.json")])  # a file where a folder should be
    from drake_manip.live_results import exclusive

    with exclusive(tmp_path / "other.json"), pytest.raises(SystemExit, match="other.json is being written by process"):
        evaluate.main([*common, str(tmp_path / "other.json")])


def test_resume_with_its_replay_file_missing_or_truncated_names_the_file(killed_and_resumed, tmp_path, script):
    train_cli = script("training/train_romannet.py")
    out = tmp_path / "run"
    shutil.copytree(killed_and_resumed[0], out)
    replay = next(out.glob("replay-*.npz"))
    replay.write_bytes(replay.read_bytes()[:100])
    with pytest.raises(SystemExit, match=rf"{replay.name}: not a readable replay file .*named by .*checkpoint"):
        train_cli.main(["--out", str(out), "--iterations", "99", "--resume", "--no-progress"])
    replay.unlink()
    with pytest.raises(SystemExit, match=rf"{replay.name}: replay file not found"):
        train_cli.main(["--out", str(out), "--iterations", "99", "--resume", "--no-progress"])


def test_training_overlaps_acting_and_learning_unless_told_not_to(script, tmp_path):
    cli = script("training/train_romannet.py")
    for flags, overlap in (([], True), (["--no-overlap"], False)):
        trainer = cli.make_trainer(cli.parse_args(["--out", str(tmp_path / str(overlap)), "--iterations", "1", *flags, *TINY]))
        try:
            assert trainer.overlap is overlap
        finally:
            trainer.close()

"""Smoke tests of the tools/ commands: each shows its help, and runs on a small input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_manip.checkpoint import save_checkpoint
from drake_manip.rl.trainer import CHECKPOINT

ROOT = Path(__file__).resolve().parents[2]

TOOLS = ("eval_report", "run_stats", "stacking_oracle", "suction_oracle")


@pytest.mark.parametrize("tool", TOOLS)
def test_help(tool):
    out = subprocess.run([sys.executable, str(ROOT / "tools" / f"{tool}.py"), "--help"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    assert out.startswith("usage:") and f"tools/{tool}.py" in out


def _run(pick_successes, actions, ideal):
    return {"primitives": ["pick"] * actions, "successes": pick_successes, "ideal_actions": ideal,
            "done_reason": "task_done"}


def test_eval_report_counts_a_slice_and_the_runs_that_differ(script, tmp_path, capsys):
    runs = [_run([True, True], 2, 2), _run([False, True, True], 3, 2)]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"runs": runs}))
    b.write_text(json.dumps({"runs": [runs[0], _run([True, True], 2, 2)]}))
    script("tools/eval_report.py").main([str(a), str(b), "--runs", "2"])
    out = capsys.readouterr().out.splitlines()
    assert "2/2 completed, pick success 80.0% (5 picks)" in out[0] and "pooled 80.0% (4 / 5)" in out[0]
    assert "1 in the ideal number of actions" in out[0] and "failed: 1 pick" in out[0]
    assert out[-1] == "runs whose actions differ: [2]"
    script("tools/eval_report.py").main([str(a), "--first-run", "1", "--runs", "1"])
    assert "runs 2-2: 1/1 completed" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="fewer than"):
        script("tools/eval_report.py").main([str(a), "--runs", "3"])


def test_run_stats_reads_a_checkpoints_history(script, tmp_path, capsys):
    history = {"primitive": np.array([1, 1, 0, 2]), "success": np.array([1, 0, 1, 1]),
               "completed_ideal": np.array([0, 0, 0, 4])}
    save_checkpoint(tmp_path / CHECKPOINT, {"iteration": 4, "history": history, "sim_failures": []})
    script("tools/run_stats.py").main([str(tmp_path), "--window", "2"])
    out = capsys.readouterr().out.splitlines()
    assert "push 1 (100.0 %), pick 2 (50.0 %), place 1 (100.0 %); 1 episodes completed, 0 steps" in out[0]
    assert out[1:] == ["  iterations 1-2: push 0 (-), pick 2 (50.0 %), place 0 (-)",
                       "  iterations 3-4: push 1 (100.0 %), pick 0 (-), place 1 (100.0 %)"]


def test_stacking_oracle_stacks_two_cubes(script, capsys):
    script("tools/stacking_oracle.py").main(["--episodes", "1", "--goal-height", "2"])
    out = capsys.readouterr().out
    assert "1/1 episodes completed (goal height 2)" in out


def test_suction_oracle_moves_one_object_to_the_other_bin(script, capsys, tmp_path):
    written = tmp_path / "oracle.json"
    result = script("tools/suction_oracle.py").main(["--episodes", "1", "--num-objects", "1", "--out", str(written)])
    out = capsys.readouterr().out
    assert result["summary"]["pick"][0] >= 1 and result["summary"]["place"][0] >= 1, out
    assert "(bins swapped)" in out
    kept = json.loads(written.read_text())
    assert kept["summary"] == {k: list(v) for k, v in result["summary"].items()}
    assert any(step["bins_swapped"] for step in kept["steps"])
    with pytest.raises(SystemExit):
        script("tools/suction_oracle.py").main(["--episodes", "1", "--out", str(written)])  # never overwritten

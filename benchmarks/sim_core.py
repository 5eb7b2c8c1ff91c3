"""Simulation-core benchmark: this checkout against a baseline commit, side by side in one run.

    python benchmarks/sim_core.py [--baseline e6820e8] [--rounds 2] [--attempts 6] [--steps 6] [--iterations 16]
        [--late-iterations 25] [--fill 2475] [--measures pick rl late settled empty]

Each measure runs in a fresh subprocess whose `drake_manip` is the tree measured: this checkout, or
a git worktree of the baseline commit (made under out/bench_worktrees/ on first use). Every round
runs the baseline and then this checkout on each measure, so both meet the same machine load; the
table gives each tree's median over the rounds and the speed-up (baseline time / ours):
- pick attempt: GR-ConvNet pick and place in the 10-object grasping clutter (seed --seed), wall
  seconds per attempt, simulated seconds per attempt and the real-time factor of the attempts;
  also the process's CPU seconds per attempt (and per RL step), which other jobs on the machine
  disturb less than wall time;
- RL env step: greedy steps of an untrained RoManNet in ClutterRemoval (10 toy blocks), and
  training iterations per hour of `Trainer.run` over --iterations from a new trainer (its first
  episode's drop and final checkpoint included), as each tree trains by default: since 2026-12-24
  ours learns from a step while it acts the next (`Trainer(overlap=True)`), the baseline in turn;
- late training: training iterations per hour over --late-iterations and their checkpoint, with
  the replay holding --fill transitions (copies of a new trainer's first 20), as at the end of a
  2,500-iteration run, where each checkpoint meets a nearly full buffer;
- 30 settled toy blocks, arm still: real-time factor over --sim-seconds;
- the empty cell: real-time factor of the arm's pick-and-home motion with no objects, what an
  attempt would cost if nothing but the arm were simulated.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).resolve().parent / "_sim_core_probe.py"
#: The last commit before the simulation core got snapshots, sleeping and its faster planner state.
DEFAULT_BASELINE = "e6820e8"


def worktree(commit: str) -> Path:
    """A checkout of `commit` under out/bench_worktrees/ (made once, detached)."""
    sha = subprocess.run(["git", "rev-parse", "--short=12", commit], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    path = ROOT / "out" / "bench_worktrees" / sha
    if not path.exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(path), sha], cwd=ROOT, check=True,
                       capture_output=True)
    return path


def probe(tree: Path, measure: str, *args) -> dict:
    """Run one measure of _sim_core_probe.py with `tree`'s package; its JSON result."""
    env = {**os.environ, "PYTHONPATH": str(tree), "DRAKE_ALLOW_NETWORK": "none"}
    done = subprocess.run([sys.executable, str(PROBE), measure, *map(str, args)], env=env, cwd=tree,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{measure} in {tree} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


#: The measures by name, and what --measures calls them.
MEASURE_NAMES = {"pick attempt": "pick", "RL env step": "rl", "late training": "late",
                 "30 settled blocks": "settled", "empty cell, arm moving": "empty"}
#: Real training iterations that the late-training measure's replay is filled with copies of.
LATE_WARMUP = 20


def main(argv=None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"commit to compare with (default {DEFAULT_BASELINE})")
    p.add_argument("--rounds", type=int, default=2, help="baseline-then-ours rounds (default 2)")
    p.add_argument("--attempts", type=int, default=6, help="pick attempts per round (default 6)")
    p.add_argument("--steps", type=int, default=6, help="greedy RL env steps per round")
    p.add_argument("--iterations", type=int, default=16,
                   help="training iterations per round (Trainer.run from a new trainer, its first drop included)")
    p.add_argument("--late-iterations", type=int, default=25,
                   help="training iterations of the late-training measure (default 25, one checkpoint interval)")
    p.add_argument("--fill", type=int, default=2475,
                   help="replay transitions before the late-training measure (default 2475; its capacity is 2500)")
    p.add_argument("--sim-seconds", type=float, default=5.0, help="simulated seconds of the settled scene")
    p.add_argument("--seed", type=int, default=0, help="clutter scene of the pick attempts")
    p.add_argument("--measures", nargs="+", choices=list(MEASURE_NAMES.values()),
                   default=list(MEASURE_NAMES.values()),
                   help="which measures to run (default: all); a subset writes sim_core_<names>.json")
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    args = p.parse_args(argv)
    if min(args.rounds, args.attempts, args.steps, args.iterations, args.late_iterations) < 1 or not args.sim_seconds > 0:
        p.error("--rounds, --attempts, --steps, --iterations, --late-iterations and --sim-seconds must be positive")
    if not LATE_WARMUP <= args.fill <= 2500 - args.late_iterations:
        p.error(f"--fill must lie in [{LATE_WARMUP}, {2500 - args.late_iterations}] (the replay holds 2500), got {args.fill}")
    trees = {"baseline": worktree(args.baseline), "ours": ROOT}
    measures = {"pick attempt": ("pick_attempts", args.attempts, args.seed),
                "RL env step": ("rl_steps", args.steps, args.iterations),
                "late training": ("late_training", LATE_WARMUP, args.late_iterations, args.fill),
                "30 settled blocks": ("settled", 30, args.sim_seconds),
                "empty cell, arm moving": ("empty_cycle", 2)}
    measures = {name: call for name, call in measures.items() if MEASURE_NAMES[name] in args.measures}
    results = {(m, t): [] for m in measures for t in trees}
    for r in range(args.rounds):
        for m, call in measures.items():
            for t, tree in trees.items():
                results[m, t].append(probe(tree, *call))
                print(f"round {r + 1} {m} {t}: {results[m, t][-1]}", flush=True)

    def median(m, t, key):
        return statistics.median(x[key] for x in results[m, t])

    rows = []
    for m in measures:
        keys = [k for k in results[m, "ours"][0] if isinstance(results[m, "ours"][0][k], (int, float))]
        for t in trees:
            rows.append({"measure": m, "tree": t, **{k: median(m, t, k) for k in keys}})
        row = {"measure": m, "tree": "speed-up"}
        for k in ("wall_s", "cpu_s"):
            if k in keys:
                row[k] = median(m, "baseline", k) / median(m, "ours", k)
        for k in ("real_time_factor", "iterations_per_hour"):
            if k in keys:
                row[k] = median(m, "ours", k) / median(m, "baseline", k)
        rows.append(row)
    notes = {"baseline": args.baseline, "rounds": args.rounds, "load_average_1min": os.getloadavg()[0],
             "raw": {f"{m} | {t}": v for (m, t), v in results.items()}}
    name = "sim_core" if len(measures) == len(MEASURE_NAMES) else "_".join(["sim_core", *args.measures])
    return write_report(name, rows, args.out, notes)


if __name__ == "__main__":
    main()

"""The test metrics over the first N runs of a `training/evaluate_romannet.py` JSON (issue 6).

The runs of an evaluation are seeded in order, so the first N of a longer evaluation are the same
scenes as an N-run evaluation of other weights: this puts the two side by side.

    python results/diagnostics/eval_first_runs.py RESULTS.json [RESULTS.json ...] --runs 4

With two or more files it also lists the runs (1-based) whose actions or outcomes differ between them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from drake_manip.evaluation.rl_metrics import EpisodeLog, summarize


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, nargs="+")
    p.add_argument("--runs", type=int, required=True)
    args = p.parse_args()
    actions = []
    for path in args.results:
        runs = json.loads(path.read_text())["runs"]
        if len(runs) < args.runs:
            raise SystemExit(f"{path}: {len(runs)} runs, fewer than --runs {args.runs}")
        actions.append([(r["primitives"], r["successes"]) for r in runs[: args.runs]])
        s = summarize([EpisodeLog.from_dict(r) for r in runs[: args.runs]])
        print(f"{path}: first {args.runs} runs: {s['completed']}/{s['runs']} completed, pick success "
              f"{s['pick_success']:.1%} ({s['picks']} picks), action efficiency {s['action_efficiency']:.1%}, "
              f"{s['actions']} actions, {s['objects_ejected']} ejected, {s['simulation_failures']} failed simulations")

    if len(actions) > 1:
        differ = [i + 1 for i in range(args.runs) if any(a[i] != actions[0][i] for a in actions[1:])]
        print(f"runs whose actions differ: {differ or 'none'}")


if __name__ == "__main__":
    main()

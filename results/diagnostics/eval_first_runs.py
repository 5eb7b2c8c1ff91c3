"""The test metrics over the first N runs of a `training/evaluate_romannet.py` JSON (issue 6).

The runs of an evaluation are seeded in order, so the first N of a longer evaluation are the same
scenes as an N-run evaluation of other weights: this puts the two side by side.

    python results/diagnostics/eval_first_runs.py RESULTS.json [RESULTS.json ...] --runs 4

`--first-run K` starts at the run of 0-based index K instead (e.g. the runs a snapshot was not
chosen on). With two or more files it also lists the runs (1-based) whose actions or outcomes
differ between them.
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
    p.add_argument("--first-run", type=int, default=0, help="0-based index of the first run taken")
    args = p.parse_args()
    first, end = args.first_run, args.first_run + args.runs
    label = f"first {args.runs} runs" if first == 0 else f"runs {first + 1}-{end}"
    actions = []
    for path in args.results:
        runs = json.loads(path.read_text())["runs"]
        if len(runs) < end:
            raise SystemExit(f"{path}: {len(runs)} runs, fewer than --first-run {first} + --runs {args.runs}")
        actions.append([(r["primitives"], r["successes"]) for r in runs[first:end]])
        s = summarize([EpisodeLog.from_dict(r) for r in runs[first:end]])
        print(f"{path}: {label}: {s['completed']}/{s['runs']} completed, pick success "
              f"{s['pick_success']:.1%} ({s['picks']} picks), action efficiency {s['action_efficiency']:.1%}, "
              f"{s['actions']} actions, {s['objects_ejected']} ejected, {s['simulation_failures']} failed simulations")

    if len(actions) > 1:
        differ = [first + i + 1 for i in range(args.runs) if any(a[i] != actions[0][i] for a in actions[1:])]
        print(f"runs whose actions differ: {differ or 'none'}")


if __name__ == "__main__":
    main()

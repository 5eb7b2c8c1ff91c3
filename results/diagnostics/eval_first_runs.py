"""The test metrics over the first N runs of a `training/evaluate_romannet.py` JSON (issue 6).

The runs of an evaluation are seeded in order, so the first N of a longer evaluation are the same
scenes as an N-run evaluation of other weights: this puts the two side by side.

    python results/diagnostics/eval_first_runs.py RESULTS.json [RESULTS.json ...] --runs 4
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
    for path in args.results:
        runs = json.loads(path.read_text())["runs"]
        if len(runs) < args.runs:
            raise SystemExit(f"{path}: {len(runs)} runs, fewer than --runs {args.runs}")
        s = summarize([EpisodeLog.from_dict(r) for r in runs[: args.runs]])
        print(f"{path}: first {args.runs} runs: {s['completed']}/{s['runs']} completed, pick success "
              f"{s['pick_success']:.1%} ({s['picks']} picks), action efficiency {s['action_efficiency']:.1%}, "
              f"{s['actions']} actions, {s['objects_ejected']} ejected, {s['simulation_failures']} failed simulations")


if __name__ == "__main__":
    main()

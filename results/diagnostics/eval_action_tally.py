"""Where the actions of `training/evaluate_romannet.py` results went (issue 6): per file, the
completed runs, their pooled efficiency (total ideal over total actions), the runs done in the
ideal number of actions and the failed actions by primitive; with several files, the mean
efficiency over the completed runs of all of them.

    python results/diagnostics/eval_action_tally.py RESULTS.json [RESULTS.json ...]
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

from drake_manip.evaluation.rl_metrics import EpisodeLog, action_efficiency


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, nargs="+")
    args = p.parse_args()
    everything = []
    for path in args.results:
        runs = [EpisodeLog.from_dict(r) for r in json.loads(path.read_text())["runs"]]
        everything += runs
        done = [r for r in runs if r.completed]
        ideal, actions = sum(r.ideal_actions for r in done), sum(r.actions for r in done)
        failed = collections.Counter(p for r in runs for p, ok in zip(r.primitives, r.successes) if not ok)
        print(f"{path}: {len(done)}/{len(runs)} completed, efficiency {action_efficiency(runs):.1%} "
              f"(mean per completed run), pooled {ideal / actions:.1%} ({ideal} / {actions}), "
              f"{sum(r.actions == r.ideal_actions for r in done)} in the ideal number of actions, failed: "
              + ", ".join(f"{n} {primitive}" for primitive, n in sorted(failed.items())))
    if len(args.results) > 1:
        done = sum(r.completed for r in everything)
        print(f"all {len(args.results)} files: {done}/{len(everything)} completed, "
              f"efficiency {action_efficiency(everything):.1%} (mean per completed run)")


if __name__ == "__main__":
    main()

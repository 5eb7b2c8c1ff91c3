"""Summarise `training/evaluate_romannet.py` results files: the test metrics, where the actions went,
and which runs two evaluations played differently.

Per file: completed runs, pick success, action efficiency (the mean per completed run, as the
protocol reports it) and pooled (total ideal over total actions), the runs done in the ideal
number of actions, and the failed actions by primitive. `--runs N [--first-run K]` takes runs
K+1..K+N only: an evaluation's runs are seeded in order, so these are the same scenes as the
first N runs of another evaluation, or the runs a snapshot was not chosen on. With several
files it adds the mean efficiency over all of them and the runs (1-based) whose actions differ.

    python tools/eval_report.py RESULTS.json [RESULTS.json ...] [--runs N] [--first-run K]
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

from drake_manip.rl.metrics import EpisodeLog, action_efficiency, summarize


def report(path: Path, runs: list[EpisodeLog], label: str) -> str:
    """One line of metrics and action counts for `runs` of the results file `path`."""
    s = summarize(runs)
    done = [r for r in runs if r.completed]
    ideal, actions = sum(r.ideal_actions for r in done), sum(r.actions for r in done)
    failed = collections.Counter(p for r in runs for p, ok in zip(r.primitives, r.successes) if not ok)
    pooled = f"{ideal / actions:.1%} ({ideal} / {actions})" if actions else "-"
    return (f"{path}: {label}: {s['completed']}/{s['runs']} completed, pick success {s['pick_success']:.1%} "
            f"({s['picks']} picks), action efficiency {s['action_efficiency']:.1%}, pooled {pooled}, "
            f"{sum(r.actions == r.ideal_actions for r in done)} in the ideal number of actions, "
            f"{s['actions']} actions, {s['objects_ejected']} ejected, {s['simulation_failures']} failed simulations; "
            "failed: " + (", ".join(f"{n} {p}" for p, n in sorted(failed.items())) or "none"))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("results", type=Path, nargs="+", help="results JSON of training/evaluate_romannet.py")
    p.add_argument("--runs", type=int, help="take this many runs (default: all of each file)")
    p.add_argument("--first-run", type=int, default=0, help="0-based index of the first run taken")
    args = p.parse_args(argv)
    selected, everything = [], []
    for path in args.results:
        runs = json.loads(path.read_text())["runs"]
        end = len(runs) if args.runs is None else args.first_run + args.runs
        if len(runs) < end:
            raise SystemExit(f"{path}: {len(runs)} runs, fewer than --first-run {args.first_run} + --runs {args.runs}")
        chosen = runs[args.first_run:end]
        selected.append([(r["primitives"], r["successes"]) for r in chosen])
        logs = [EpisodeLog.from_dict(r) for r in chosen]
        everything += logs
        print(report(path, logs, f"runs {args.first_run + 1}-{end}"))
    if len(args.results) > 1:
        print(f"all {len(args.results)} files: {sum(r.completed for r in everything)}/{len(everything)} completed, "
              f"efficiency {action_efficiency(everything):.1%} (mean per completed run)")
        common = min(len(s) for s in selected)
        differ = [args.first_run + i + 1 for i in range(common) if any(s[i] != selected[0][i] for s in selected[1:])]
        print(f"runs whose actions differ: {differ or 'none'}")


if __name__ == "__main__":
    main()

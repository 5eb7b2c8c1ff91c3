"""Evaluate RoManNet weights on a task with the test protocol of REFERENCE §6.

    python training/evaluate_romannet.py --weights runs/romannet_clutter/romannet.safetensors \
        --task clutter --runs 30 [--num-objects 30] [--case N] [--out results.json] [--card]
Greedy policy (among the same action candidates as in training), the weights reloaded from the
file at the start of every run; per case: completion rate, pick success and action efficiency
(drake_manip.evaluation.rl_metrics). Arrangements run all 11 cases unless --case is given; clutter
tests on 30 objects by default (training used 10). Prints a table and writes JSON (--out, default
beside the weights); --card appends the table to the weights' model card.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import torch  # noqa: E402

from drake_manip.envs.arrangements import NUM_CASES  # noqa: E402
from drake_manip.evaluation.rl_metrics import summarize  # noqa: E402
from drake_manip.models.romannet import load_romannet  # noqa: E402
from drake_manip.rl.agent import Agent  # noqa: E402
from drake_manip.rl.training import (  # noqa: E402
    EVAL_STREAM, TASKS, append_card_section, card_path, command_line, episode_seed, make_env, metrics_table,
    run_greedy_episode,
)

#: Test sizes per task when --num-objects is not given (REFERENCE §6: clutter tests on 30 objects).
TEST_OBJECTS = {"clutter": 30, "stacking": 10, "suction": 10, "arrangements": 0}


def json_ready(obj):
    """`obj` with NaN (a metric over no completed run) as null, which JSON can hold."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    return None if isinstance(obj, float) and math.isnan(obj) else obj


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--weights", type=Path, required=True)
    p.add_argument("--task", choices=TASKS, required=True)
    p.add_argument("--runs", type=int, default=30, help="test runs per case")
    p.add_argument("--case", type=int, help="arrangements: only this case (default: all 11)")
    p.add_argument("--num-objects", type=int, help="default: 30 for clutter, 10 for stacking and suction")
    p.add_argument("--object-set", help="object set of clutter / suction (default: the env's)")
    p.add_argument("--goal-height", type=int, default=4)
    p.add_argument("--max-actions", type=int, help="action cap per run (default: the env's)")
    p.add_argument("--seed", type=int, default=0, help="seeds the objects and the test scenes")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default=None)
    p.add_argument("--out", type=Path, help="JSON results (default: <weights stem>_eval_<task>.json beside the weights)")
    p.add_argument("--card", action="store_true", help="append the results to the weights' model card")
    return p.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    cases = ([args.case] if args.case else list(range(1, NUM_CASES + 1))) if args.task == "arrangements" else [None]
    num_objects = args.num_objects or TEST_OBJECTS[args.task]
    results, all_runs = {}, []
    for case in cases:
        name = f"case {case}" if case else args.task
        env = make_env(args.task, num_objects=num_objects, object_set=args.object_set, case=case or 1,
                       goal_height=args.goal_height, max_actions=args.max_actions, object_seed=args.seed)
        runs = []
        try:
            for run in range(args.runs):
                agent = Agent(load_romannet(args.weights, args.device), args.device)  # weights reset at each run
                runs.append(run_greedy_episode(env, agent, args.task, episode_seed(args.seed, run, EVAL_STREAM)))
                print(f"{name} run {run + 1}/{args.runs}: {runs[-1].done_reason} after {runs[-1].actions} actions",
                      flush=True)
        finally:
            env.close()
        results[name] = summarize(runs)
        all_runs += runs
    overall = summarize(all_runs)
    if len(cases) > 1:
        overall["cases_fully_completed"] = sum(r["completion_rate"] == 1.0 for r in results.values())
        results["all cases"] = overall
    table = metrics_table(results)
    print(table)
    command = command_line()
    out = args.out or args.weights.with_name(f"{args.weights.stem}_eval_{args.task}.json")
    report = {"weights": str(args.weights), "task": args.task, "runs_per_case": args.runs,
              "num_objects": num_objects if args.task != "arrangements" else None, "seed": args.seed,
              "command": command, "results": results}
    out.write_text(json.dumps(json_ready(report), indent=2))
    print(f"wrote {out}")
    if args.card:
        print(f"appended to {append_card_section(card_path(args.weights), f'Evaluation: {args.task}', command, results)}")
    return report


if __name__ == "__main__":
    main()

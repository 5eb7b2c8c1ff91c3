"""Why greedy RoManNet picks fail in clutter removal (issue 6: pick success 86.4 % against 90 %).

Runs the evaluation's test episodes (same seeds as `training/evaluate_romannet.py --task clutter`)
and, for every pick, prints whether it succeeded, the planner's status, whether the fingers closed
on something and what was lifted, and the nearest object to the pick point (name and horizontal
distance to its centre), then counts the failures by kind.

    python results/diagnostics/romannet_pick_failures.py [--weights FILE] [--runs 10] [--first-run 0] [--num-objects 10]

`--first-run K` starts at test run K (0-based), to look at one run of a long evaluation alone;
`--save-last DIR` writes each run's last color heightmap there as a PNG.
"""

from __future__ import annotations

import argparse
import collections
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch

from drake_manip.datasets.base import write_rgb
from drake_manip.models.romannet import load_romannet
from drake_manip.rl.agent import Agent
from drake_manip.rl.training import EVAL_STREAM, act_and_step, episode_seed, make_env, next_prev_q

WEIGHTS = Path(__file__).resolve().parents[2] / "drake_manip" / "models" / "pretrained" / "romannet_clutter.safetensors"


def failure_kind(info: dict) -> str:
    """What went wrong with a failed pick, from the env's step info."""
    if info["planner_status"] != "done":
        return f"planner: {info['planner_status']}"
    if not info["grasped"]:
        return "fingers closed on nothing"
    if not info["lifted_object"]:
        return "grasped, nothing lifted"
    return "lifted, not counted (dropped?)"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", type=Path, default=WEIGHTS)
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--first-run", type=int, default=0, help="0-based index of the first test run")
    p.add_argument("--save-last", type=Path, help="folder for each run's last color heightmap (PNG)")
    p.add_argument("--num-objects", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    env = make_env("clutter", num_objects=args.num_objects, object_seed=args.seed)
    agent = Agent(load_romannet(args.weights, None), None)
    kinds, picks = collections.Counter(), 0
    for run in range(args.first_run, args.first_run + args.runs):
        obs, info = env.reset(seed=episode_seed(args.seed, run, EVAL_STREAM))
        prev_q, done = None, False
        while not done:
            positions = info["object_positions"]
            try:
                action, obs, terminated, truncated, info = act_and_step(env, agent, obs, info, prev_q)
            except RuntimeError as error:
                print(f"run {run}: simulation failed ({str(error)[:80]})")
                break
            prev_q, done = next_prev_q(agent, action), terminated or truncated
            if info["primitive"] != "pick":
                continue
            picks += 1
            xy = np.array(info["p_W"][:2])
            name, d = min(((n, float(np.linalg.norm(np.array(p_WO[:2]) - xy))) for n, p_WO in positions.items()),
                          key=lambda nd: nd[1], default=("none", float("nan")))
            status = "ok" if info["success"] else failure_kind(info)
            if not info["success"]:
                kinds[status] += 1
            print(f"run {run} action {info['actions']:2d}: pick at ({xy[0]:.3f}, {xy[1]:.3f}) theta "
                  f"{np.degrees(info['theta']):4.0f} deg -> {status}; nearest {name} at {100 * d:.1f} cm"
                  + (f"; lifted {info['lifted_object']}" if info["lifted_object"] else ""))
        print(f"run {run}: {info['done_reason']} after {info['actions']} actions")
        if args.save_last:
            args.save_last.mkdir(parents=True, exist_ok=True)
            write_rgb(args.save_last / f"run{run:02d}_last_color_heightmap.png", obs["color"])
    failed = sum(kinds.values())
    print(f"\npicks {picks}, failed {failed} ({100 * failed / max(picks, 1):.1f} %):")
    for kind, n in kinds.most_common():
        print(f"  {kind}: {n}")
    env.close()


if __name__ == "__main__":
    main()

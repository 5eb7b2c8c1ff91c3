"""How often the contact solve throws an object out, per plant setting, on the same test scenes.

    python results/diagnostics/ejection_rate.py --weights W --runs 6 \
        --setting lagged_8ms: --setting similar_8ms:contact_approximation=similar ...
Each setting is NAME:FIELD=VALUE,... over the rl_cell plant settings. The greedy policy of W plays
`--runs` clutter test runs (10 objects) per setting, with the env's ejection guard on; printed per
setting: actions, ejected objects (drake_manip.ejection), failed simulations, completed runs, pick
success and wall seconds per action. The scenes are the same, the actions need not be.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

from drake_manip.envs.clutter import ClutterRemoval  # noqa: E402
from drake_manip.evaluation.rl_metrics import summarize  # noqa: E402
from drake_manip.models.romannet import load_romannet  # noqa: E402
from drake_manip.rl.agent import Agent  # noqa: E402
from drake_manip.rl.evaluation import training_reward  # noqa: E402
from drake_manip.rl.training import EVAL_STREAM, episode_seed, reward_spread, run_greedy_episode  # noqa: E402
from drake_manip.scenario import load_scenario, with_plant_settings  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--weights", type=Path, required=True)
    p.add_argument("--runs", type=int, default=6)
    p.add_argument("--num-objects", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--setting", action="append", required=True, metavar="NAME:FIELD=VALUE,...")
    args = p.parse_args()
    agent = Agent(load_romannet(args.weights), None, spread=reward_spread(training_reward(args.weights)))
    print("| setting | runs | actions | ejected | failed simulations | completed | pick success | wall s / action |")
    print("|---|---|---|---|---|---|---|---|")
    for setting in args.setting:
        name, _, overrides = setting.partition(":")
        scenario = with_plant_settings(load_scenario("rl_cell"), [item for item in overrides.split(",") if item])
        env = ClutterRemoval(args.num_objects, object_seed=args.seed, scenario=scenario)
        wall, logs = time.perf_counter(), []
        for run in range(args.runs):
            logs.append(run_greedy_episode(env, agent, "clutter", episode_seed(args.seed, run, EVAL_STREAM)))
        wall = time.perf_counter() - wall
        s = summarize(logs)
        print(f"| {name} | {s['runs']} | {s['actions']} | {s['objects_ejected']} | {s['simulation_failures']} | "
              f"{s['completed']} | {s['pick_success']:.3f} | {wall / max(s['actions'], 1):.2f} |", flush=True)
        env.close()


if __name__ == "__main__":
    main()

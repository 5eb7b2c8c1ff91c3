"""Wall time of Ravens oracle episodes, split into building the env, reset and steps.

One process, one env per task, the oracle's actions; prints one JSON object per task (to stdout;
redirect it to keep it).

    python tools/ravens_episode_cost.py --task place-red-in-green --seeds 2000 2001 2002
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium
import numpy as np
from tqdm import tqdm

from drake_manip.cli import int_at_least
from drake_manip.ravens import TASKS, env_id


def episode_cost(env, seed: int) -> dict:
    """Reset and run the oracle to the end of one episode, timing each part."""
    t = time.perf_counter()
    env.reset(seed=seed)
    reset = time.perf_counter() - t
    steps, done = [], False
    while not done:
        t = time.perf_counter()
        _, _, terminated, truncated, info = env.step(env.unwrapped.oracle())
        steps.append(time.perf_counter() - t)
        done = terminated or truncated
    return {"seed": seed, "success": bool(info["success"]), "task_reward": round(info["task_reward"], 3),
            "steps": len(steps), "reset_s": round(reset, 2),
            "mean_step_s": round(float(np.mean(steps)), 2), "episode_s": round(reset + sum(steps), 2)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", required=True, choices=list(TASKS))
    parser.add_argument("--seeds", type=int_at_least(0), nargs="+", required=True, help="episode seeds")
    args = parser.parse_args(argv)
    t = time.perf_counter()
    env = gymnasium.make(env_id(args.task))
    build = time.perf_counter() - t
    episodes = [episode_cost(env, seed) for seed in tqdm(args.seeds, desc=args.task)]
    steps = sum(e["steps"] for e in episodes)
    print(json.dumps({"task": args.task, "build_s": round(build, 2), "episodes": episodes,
                      "mean_episode_s": round(float(np.mean([e["episode_s"] for e in episodes])), 2),
                      "mean_step_s": round(sum(e["mean_step_s"] * e["steps"] for e in episodes) / steps, 2)}))


if __name__ == "__main__":
    main()

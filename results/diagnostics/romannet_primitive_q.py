"""Why does a stacking learner push instead of picking? (issue 6, session 18: a greedy snapshot
pushed until 10 failures in a row, 3 picks in 354 actions.)

On the first observation of each test seed, prints per primitive how many candidate actions
(cells × angle bins) there are and their Q: mean, 99th percentile and max. A max far above the
99th percentile on one net, with few of its actions ever tried, points at an over-estimate that
the argmax picks.

    python results/diagnostics/romannet_primitive_q.py --weights FILE [--episodes 5] [--goal-height 4]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch

from drake_manip.envs import BlockStacking
from drake_manip.models.romannet import PRIMITIVES, heightmap_to_tensor, load_romannet
from drake_manip.rl.training import EVAL_STREAM, env_candidates, episode_seed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", type=Path, required=True)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--goal-height", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    model = load_romannet(args.weights)
    env = BlockStacking(args.goal_height, 10)
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
        candidates = env_candidates(env, obs, info)
        with torch.no_grad():
            outputs = model(heightmap_to_tensor(obs["color"], obs["depth"]))
        parts = []
        for i, primitive in enumerate(PRIMITIVES):
            q = outputs[primitive].q[0].numpy()  # K×H×W
            values = q[:, candidates[i]].ravel()
            if values.size:
                parts.append(f"{primitive} {values.size} mean {values.mean():.3f} p99 {np.percentile(values, 99):.3f} "
                             f"max {values.max():.3f}")
        print(f"seed {episode}: " + "; ".join(parts), flush=True)
    env.close()


if __name__ == "__main__":
    main()

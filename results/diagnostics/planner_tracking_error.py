"""How far does the arm end from each planner phase's end in ordinary greedy stacking episodes?
(sets `systems.planner.OFF_PATH`, the error above which a result says the arm left its path)

Plays the shipped stacking weights greedily and, at every planner phase change, takes the largest
joint error between the measured arm and the phase's end; prints max and median per phase.

    python results/diagnostics/planner_tracking_error.py [--episodes 2] [--seed 0]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch

from drake_manip.envs import BlockStacking
from drake_manip.models.romannet import load_romannet
from drake_manip.rl.agent import Agent
from drake_manip.rl.training import EVAL_STREAM, act_and_step, episode_seed, next_prev_q
from stacking_oracle import after_every_advance, planner_execution

WEIGHTS = "drake_manip/models/pretrained/romannet_stacking.safetensors"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    agent = Agent(load_romannet(WEIGHTS, None), None)
    env = BlockStacking(4, 10)
    last, errors = [None], {}

    def sample() -> None:
        planner, context, ex = planner_execution(env)
        key = (ex.result.id, len(ex.phases))
        if key != last[0]:  # a phase has just ended: q_hold is where it ended
            last[0] = key
            q = planner.get_input_port(1).Eval(context)[: planner._n]
            errors.setdefault(ex.phases[0].name if ex.phases else "(end)", []).append(np.abs(q - ex.q_hold).max())
    after_every_advance(env, sample)
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
        prev_q, done = None, False
        while not done:
            action, obs, terminated, truncated, info = act_and_step(env, agent, obs, info, prev_q)
            prev_q, done = next_prev_q(agent, action), terminated or truncated
    print("joint error (rad) when the phase before the named one ended:")
    for name, values in errors.items():
        print(f"  before {name:12s} n={len(values):3d}  max {max(values):.4f}  median {np.median(values):.4f}")


if __name__ == "__main__":
    main()

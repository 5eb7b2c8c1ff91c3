"""Why did an aligned pick fail where the net's angle picked? (issue 6, session 21: test run 12 of
`--seed 2` with aligned picks ended by 10 failed picks of one lone cube.)

Plays the shipped stacking weights greedily for `--steps` actions of one test scene, then tries one
pick at `--cell` at each `--angles` (degrees, the executed θ, alignment off) from that same state,
printing at every planner phase the fingers, the tool pose and the picked cube: whether the
tool got down to the cube.

    python results/diagnostics/stacking_pick_angle_probe.py [--seed 2] [--episode 11] [--steps 2] \
        [--cell 185 166] [--cube 1] [--angles 93 3.5 67.5]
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
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--episode", type=int, default=11, help="test scene index (test run number − 1)")
    p.add_argument("--steps", type=int, default=2, help="greedy actions before the probed pick")
    p.add_argument("--cell", type=int, nargs=2, default=(185, 166), metavar=("ROW", "COL"))
    p.add_argument("--cube", type=int, default=1, help="index of the cube at the cell (printed pose)")
    p.add_argument("--angles", type=float, nargs="+", default=(93.0, 3.5, 67.5))
    args = p.parse_args()
    torch.set_num_threads(1)
    agent = Agent(load_romannet(WEIGHTS, None), None)
    for theta_deg in args.angles:
        env = BlockStacking(4, 10, align_picks=True)
        obs, info = env.reset(seed=episode_seed(args.seed, args.episode, EVAL_STREAM))
        prev_q = None
        for _ in range(args.steps):
            action, obs, _, _, info = act_and_step(env, agent, obs, info, prev_q)
            prev_q = next_prev_q(agent, action)
        env._executed_angle = lambda *_, theta=np.radians(theta_deg): theta
        last = [None]

        def sample(env=env, last=last, theta_deg=theta_deg) -> None:
            root = env.simulator.get_context()
            _, _, ex = planner_execution(env)
            phase = ex.phases[0].name if ex.phases else "idle"
            if phase != last[0]:
                last[0] = phase
                q_l, q_r = env.station.finger_positions(root)
                X_WT = env.station.tool_frame.CalcPoseInWorld(env._plant_context())
                rpy = np.degrees(X_WT.rotation().ToRollPitchYaw().vector())
                print(f"  θ {theta_deg:5.1f}° t={root.get_time():5.2f} {phase:12s} fingers {1000 * q_l:4.1f}/{1000 * q_r:4.1f} mm, "
                      f"p_WT {X_WT.translation().round(3)}, rpy_WT {rpy.round(1)}, cube {env._positions()[args.cube].round(3)}")
        after_every_advance(env, sample)
        _, _, _, _, info = env.step([1, *args.cell, 0])
        print(f"θ {theta_deg}°: pick success {info['success']}, grasped {info['grasped']}, planner {info['planner_status']}"
              f"{': ' + info['planner_message'] if info['planner_message'] else ''}", flush=True)
        env.close()


if __name__ == "__main__":
    main()

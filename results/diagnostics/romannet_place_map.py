"""Where does a stacking learner's PlaceNet put its value? (issue 6: greedy places landed 200 mm
from the tallest column, at the same angle, place after place.)

Plays the greedy policy of --weights on the stacking test seeds (as `evaluate_romannet.py`) and at
every place writes one PNG: the depth heightmap with the chosen pixel (cross) and the tallest
column's top (circle, ground truth), and the place Q map (max over angle bins) over the place
candidates. Prints per place the Q at the chosen pixel, the best Q on the tallest column's top
face, and the success flag.

    python results/diagnostics/romannet_place_map.py --weights FILE --out DIR [--episodes 1] [--goal-height 4]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch

from drake_manip.envs import BlockStacking
from drake_manip.envs.stacking import BLOCK_SIZE
from drake_manip.evaluation.success import stack_columns
from drake_manip.models.romannet import load_romannet
from drake_manip.rl.agent import Agent
from drake_manip.rl.training import EVAL_STREAM, act_and_step, candidate_mask, episode_seed


def tallest_top_cell(env: BlockStacking) -> tuple[int, int, int]:
    """Heightmap cell of the tallest column's top cube (ground truth) and that column's height."""
    p_WO = env._positions()
    held = set(env._held())
    columns = [c for c in stack_columns(p_WO, BLOCK_SIZE, env.obs_workspace.z_table) if not set(c) & held]
    top = max(columns, key=len)
    row, col = env.obs_workspace.cell_of(p_WO[top[-1]])
    return int(row), int(col), len(top)


def save_panel(path: Path, depth: np.ndarray, q: np.ndarray, chosen: tuple[int, int], top: tuple[int, int],
               title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.4))
    panels = ((depth, "depth heightmap (m)", "viridis"), (q, "place Q (max over angles), candidates only", "magma"))
    for ax, (image, label, cmap) in zip(axes, panels):
        shown = ax.imshow(image, cmap=cmap)
        fig.colorbar(shown, ax=ax, fraction=0.046)
        ax.plot(chosen[1], chosen[0], "c+", markersize=14, markeredgewidth=2, label="chosen")
        ax.plot(top[1], top[0], "wo", markerfacecolor="none", markersize=14, markeredgewidth=2, label="tallest top")
        ax.set_title(label, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--goal-height", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    agent = Agent(load_romannet(args.weights, None), None)
    env = BlockStacking(args.goal_height, 10)
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
        done = False
        while not done:
            holding = bool(info["objects_held"])
            if holding:
                row, col, height = tallest_top_cell(env)
                mask = candidate_mask(obs["depth"], True, env.obs_workspace.resolution, env.place_on_objects)[2]
                depth = obs["depth"]
            action, next_obs, terminated, truncated, info = act_and_step(env, agent, obs, info)
            if holding:
                q = agent.model(*agent._inputs(obs["color"], obs["depth"], None))["place"].q[0].amax(dim=0)
                q = np.where(mask, q.detach().numpy(), np.nan)
                r0, c0 = max(0, row - 12), max(0, col - 12)
                top_q = np.nanmax(q[r0:row + 13, c0:col + 13])
                line = (f"episode {episode} action {info['actions']:2d} place X={int(info['success'])} "
                        f"Q chosen {action.q:.3f} at ({action.row},{action.col}); best Q on the top face "
                        f"{top_q:.3f} at ({row},{col}), column of {height}")
                print(line, flush=True)
                save_panel(args.out / f"episode{episode}_action{info['actions']:02d}.png", depth, q,
                           (action.row, action.col), (row, col), line)
            obs, done = next_obs, terminated or truncated
    env.close()


if __name__ == "__main__":
    main()

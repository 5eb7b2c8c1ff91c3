"""Where does a stacking learner's PlaceNet put its value? (issue 6: greedy places landed 200 mm
from the tallest column, at the same angle, place after place.)

Plays the greedy policy of --weights on the stacking test seeds (as `evaluate_romannet.py`) and at
every place writes one PNG: the depth heightmap with the chosen pixel (cross) and the tallest
column's top (circle, ground truth), and the place Q map (max over angle bins) over the place
candidates. Prints per place the success flag, whether the chosen pixel lies on the top face of a tallest
column (within ON_TOP cells of its centre; with no two cubes stacked, any cube's), the Q there
and the best Q on the nearest such face.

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
from drake_manip.models.romannet import PRIMITIVES, load_romannet
from drake_manip.rl.agent import Agent
from drake_manip.rl.training import EVAL_STREAM, act_and_step, env_candidates, episode_seed


#: Cells (half a cube at 2 mm a cell) from the tallest column's top centre that count as placing on it.
ON_TOP = 12
PLACE = PRIMITIVES.index("place")


def tallest_top_cells(env: BlockStacking) -> tuple[list[tuple[int, int]], int]:
    """Heightmap cells of the top cubes of the tallest columns (ground truth; every loose cube
    while no two are stacked) and their height."""
    p_WO = env._positions()
    held = set(env._held())
    columns = [c for c in stack_columns(p_WO, BLOCK_SIZE, env.obs_workspace.z_table) if not set(c) & held]
    height = max(map(len, columns))
    cells = [tuple(int(v) for v in env.obs_workspace.cell_of(p_WO[c[-1]])) for c in columns if len(c) == height]
    return cells, height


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
    places = on_tallest = successes = 0
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
        done = False
        while not done:
            holding = bool(info["objects_held"])
            if holding:
                tops, height = tallest_top_cells(env)
                mask = env_candidates(env, obs, info)[PLACE]
            action, next_obs, terminated, truncated, info = act_and_step(env, agent, obs, info)
            if holding:
                q = np.where(mask, action.q_map, np.nan)  # the place map the greedy choice came from
                near = [max(abs(action.row - r), abs(action.col - c)) for r, c in tops]
                row, col = tops[int(np.argmin(near))]
                r0, c0 = max(0, row - ON_TOP), max(0, col - ON_TOP)
                top_q = np.nanmax(q[r0:row + ON_TOP + 1, c0:col + ON_TOP + 1])
                line = (f"episode {episode} action {info['actions']:2d} place X={int(info['success'])} "
                        f"on tallest {'yes' if min(near) <= ON_TOP else 'no '} "
                        f"Q chosen {action.q:.3f} at ({action.row},{action.col}); best Q on the nearest tallest "
                        f"top {top_q:.3f} at ({row},{col}), {len(tops)} column(s) of {height}")
                print(line, flush=True)
                save_panel(args.out / f"episode{episode}_action{info['actions']:02d}.png", obs["depth"], q,
                           (action.row, action.col), (row, col), line)
                places, successes = places + 1, successes + int(info["success"])
                on_tallest += int(min(near) <= ON_TOP)
            obs, done = next_obs, terminated or truncated
    print(f"{places} places: {on_tallest} on a tallest column's top, {successes} successful")
    env.close()


if __name__ == "__main__":
    main()

"""Play SuctionBinPicking with a scripted policy that sees the ground truth: what a perfect choice of
pixel achieves in the suction cell (UR10, two bins), to tell the cell's own ceiling from a learner's.

The oracle picks the source-bin object whose centre is highest, at that centre, and places what it
holds at the next point of a 3 × 3 grid over the destination bin's floor, through the env's
ordinary actions (the evaluation's episode seeds). Every step prints the primitive, the object,
its success and the outcome; the end prints pick and place success, completed episodes and why
the others ended.

    python tools/suction_oracle.py [--episodes 3] [--num-objects 10] [--seed 0] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from drake_manip.rl.task_envs import EVAL_STREAM, episode_seed, make_task_env

PICK, PLACE = 1, 2
GRID = 3  # places go to the points of a GRID × GRID grid over the destination bin's floor


def pick_action(env) -> tuple[list[int], int]:
    """The pick at the centre of the highest object in the source bin, and that object."""
    in_source = np.flatnonzero(env._in_bin(env.source_bin))
    if not len(in_source):
        raise RuntimeError("no object in the source bin to pick")
    target = int(in_source[np.argmax(env._positions()[in_source, 2])])
    row, col = env.obs_workspace.cell_of(env._positions()[target])
    return [PICK, int(row), int(col), 0], target


def place_action(env, k: int) -> list[int]:
    """The place at grid point k (mod GRID²) over the destination bin's floor."""
    bin_cfg = env.destination_bin
    step = np.asarray(bin_cfg.inner_size[:2], dtype=float) / GRID
    i, j = divmod(k % GRID**2, GRID)
    p = np.asarray(bin_cfg.center_xy, dtype=float) + (np.array([i, j]) - (GRID - 1) / 2) * step
    row, col = env.bin_workspaces[1 - env._source].cell_of(np.array([*p, 0.0]))
    return [PLACE, int(row), int(col), 0]


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--episodes", type=int, default=3, help="episodes (default 3)")
    p.add_argument("--num-objects", type=int, default=10, help="household objects (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seeds the objects and the episodes (default 0)")
    p.add_argument("--out", type=Path, help="also write the summary and every step's outcome as JSON here")
    args = p.parse_args(argv)
    if args.out is not None and args.out.exists():
        p.error(f"{args.out} exists; give another --out")
    if args.episodes < 1 or args.num_objects < 1:
        p.error("--episodes and --num-objects must be positive")
    env = make_task_env("suction", num_objects=args.num_objects, object_seed=args.seed)
    tally = {"pick": [], "place": []}
    endings = Counter()
    steps = []
    try:
        for episode in range(args.episodes):
            env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
            places, target = 0, None
            while True:
                if env._held():
                    action, name = place_action(env, places), "place"
                    places += 1
                else:
                    (action, target), name = pick_action(env), "pick"
                _, _, terminated, truncated, info = env.step(action)
                tally[name].append(bool(info["success"]))
                steps.append({"episode": episode, "primitive": name, "object": env.station.objects[target].name,
                              "success": bool(info["success"]), "bins_swapped": bool(info.get("bins_swapped"))})
                print(f"episode {episode} {name} object {target} ({env.station.objects[target].name}): "
                      f"{'ok' if info['success'] else 'failed'}"
                      f"{' (bins swapped)' if info.get('bins_swapped') else ''}", flush=True)
                if terminated or truncated:
                    endings[info["done_reason"]] += 1
                    print(f"episode {episode} ended ({info['done_reason']}) after {info['actions']} actions", flush=True)
                    break
    finally:
        env.close()
    summary = {k: (sum(v), len(v)) for k, v in tally.items()}
    for k, (ok, n) in summary.items():
        print(f"{k}: {ok}/{n} ({100 * ok / max(n, 1):.1f} %)")
    print("endings:", dict(endings))
    result = {"summary": summary, "endings": dict(endings)}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"episodes": args.episodes, "num_objects": args.num_objects, "seed": args.seed,
                                        **result, "steps": steps}, indent=1))
    return result


if __name__ == "__main__":
    main()

"""How sure RoManNet's pick angle head is: the length of its (cos 2θ, sin 2θ) output on objects.

A regression head trained on successful angles learns their mean; a cube grasps at ψ and ψ + 90°,
whose labels (cos 2θ, sin 2θ) are opposite, so the mean is near zero and the decoded θ is set by
whatever is left. For the evaluation's first test scenes (same seeds as
`training/evaluate_romannet.py --task clutter`) this prints, over the heightmap cells holding an
object, quantiles of the vector's length and a histogram of the decoded θ (16 bins of 11.25°);
for weights with angle bins (no angle head), the histogram of each cell's best bin.

    python results/diagnostics/romannet_angle_map.py [--weights FILE] [--scenes 3] [--num-objects 30]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch

from drake_manip.envs.base import FREE_HEIGHT
from drake_manip.models.romannet import angle_period, decode_angle, heightmap_to_tensor, load_romannet
from drake_manip.rl.training import EVAL_STREAM, episode_seed, make_env

WEIGHTS = Path(__file__).resolve().parents[2] / "drake_manip" / "models" / "pretrained" / "romannet_clutter.safetensors"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", type=Path, default=WEIGHTS)
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--num-objects", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    model = load_romannet(args.weights)
    env = make_env("clutter", num_objects=args.num_objects, object_seed=args.seed)
    lengths, thetas = [], []
    for scene in range(args.scenes):
        obs, _ = env.reset(seed=episode_seed(args.seed, scene, EVAL_STREAM))
        with torch.no_grad():
            maps = model.forward_primitive("pick", heightmap_to_tensor(obs["color"], obs["depth"]))
        occupied = torch.from_numpy(obs["depth"] > FREE_HEIGHT)
        if maps.angle is None:
            theta = maps.q[0].argmax(dim=0)[occupied].numpy() * angle_period("pick") / maps.q.shape[1]
            print(f"scene {scene}: {occupied.sum().item()} object cells (angle bins: no angle head)")
        else:
            length = maps.angle[0].norm(dim=0)[occupied].numpy()
            theta = decode_angle(maps.angle[0], "pick")[occupied].numpy()
            lengths.append(length)
            print(f"scene {scene}: {occupied.sum().item()} object cells, |(cos 2θ, sin 2θ)| quantiles "
                  f"10/50/90 % = {np.quantile(length, [0.1, 0.5, 0.9]).round(3).tolist()}")
        thetas.append(theta)
    theta = np.concatenate(thetas)
    if lengths:
        print(f"all scenes: {theta.size} object cells, length quantiles 10/50/90 % = "
              f"{np.quantile(np.concatenate(lengths), [0.1, 0.5, 0.9]).round(3).tolist()}")
    bins = np.floor((np.degrees(theta) % 180) / 11.25 + 1e-6).astype(int) % 16
    counts = np.bincount(bins, minlength=16)
    print("decoded θ histogram over object cells (bin start in degrees: share):")
    for k, count in enumerate(counts):
        print(f"  {k * 11.25:6.2f}°: {count / theta.size:6.1%}")


if __name__ == "__main__":
    main()

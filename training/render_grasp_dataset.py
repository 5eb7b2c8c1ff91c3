"""Render a Drake grasp dataset in the Jacquard format (thin CLI over drake_manip.datasets.synthetic).

Example:
    python training/render_grasp_dataset.py --out data/synthetic --scenes 500 --split train \
        --seed 0 --workers 2 --check-fraction 0.1
"""

from __future__ import annotations

import argparse
import json
import sys

from drake_manip.datasets.synthetic import SPLITS, SyntheticConfig, generate_dataset
from drake_manip.objects import INSTALLED_MESH_SETS, OBJECT_SETS


def parse_args(argv=None) -> argparse.Namespace:
    defaults = SyntheticConfig()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", required=True, help="dataset root; written as <out>/<object id>/<n>_<object id>_*")
    p.add_argument("--scenes", type=int, required=True, help="number of scenes (one image each)")
    p.add_argument("--split", choices=SPLITS, default=defaults.split,
                   help="object seeds from [0, 1e6) for train, [1e6, 2e6) for the held-out test split, "
                        "[2e6, 3e6) for the validation split that picks the best epoch")
    p.add_argument("--seed", type=int, default=defaults.seed, help="seed of every random choice")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (results do not depend on it; default one, replaced every "
                        "10 scenes because pydrake grows by about 80 MB per station built)")
    p.add_argument("--check-fraction", type=float, default=defaults.check_fraction,
                   help="fraction of scenes whose labels are executed with the planner's pick")
    p.add_argument("--checks-per-scene", type=int, default=defaults.checks_per_scene,
                   help="labelled grasps executed in each checked scene")
    p.add_argument("--object-set", choices=(*OBJECT_SETS, *INSTALLED_MESH_SETS), default=defaults.object_set)
    p.add_argument("--min-objects", type=int, default=defaults.min_objects)
    p.add_argument("--max-objects", type=int, default=defaults.max_objects)
    p.add_argument("--difficulty", type=float, default=defaults.difficulty, help="adversarial shape difficulty")
    p.add_argument("--max-grasps", type=int, default=defaults.max_grasps_per_object,
                   help="most positive grasps kept per object")
    p.add_argument("--friction", type=float, default=defaults.friction,
                   help="friction coefficient of the labeller's friction cone")
    p.add_argument("--com-offset", type=float, default=defaults.com_offset,
                   help="largest distance (m) from the object's centre of mass to a labelled grasp axis")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    config = SyntheticConfig(
        object_set=args.object_set, split=args.split, seed=args.seed, min_objects=args.min_objects,
        max_objects=args.max_objects, difficulty=args.difficulty, max_grasps_per_object=args.max_grasps,
        friction=args.friction, com_offset=args.com_offset, check_fraction=args.check_fraction, checks_per_scene=args.checks_per_scene,
    )
    summary = generate_dataset(args.out, config, args.scenes, workers=args.workers, progress=not args.no_progress)
    report = {key: summary[key] for key in ("split", "scenes", "grasps", "grasps_per_object",
                                             "physical_check", "throughput")}
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

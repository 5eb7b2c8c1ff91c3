"""How often does the depth stack height agree with the truth, and under which rule? (issue 6: a
greedy learner stacked a true column of 4 while the depth rule read 1, because the column stood
by the heightmap's edge and a loose cube half filled the band beyond its other side.)

Reads the heightmaps that `stacking_oracle.py --save-heightmaps` wrote, with the true stack
height of each, and counts per rule variant (`clear_fraction`, `unseen_side_clear` of
`evaluation.success.stack_height_from_depth`) the steps it reads right, under and over.

    python results/diagnostics/depth_rule_agreement.py runs/depth_rule/*.npz
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from drake_manip.envs.stacking import BLOCK_SIZE
from drake_manip.evaluation.success import stack_height_from_depth

CLEAR_FRACTIONS = (0.8, 0.65, 0.5)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", type=Path, nargs="+", help="NPZ files of stacking_oracle.py --save-heightmaps")
    args = p.parse_args()
    data = [np.load(f) for f in args.files]
    depth = np.concatenate([d["depth"] for d in data])
    true = np.concatenate([d["true"] for d in data])
    cell = float(data[0]["cell_size"])
    print(f"{len(true)} heightmaps from {len(args.files)} files; true heights "
          + ", ".join(f"{h}: {n}" for h, n in zip(*np.unique(true, return_counts=True))))
    print(f"{'clear_fraction':>14} {'unseen clear':>12} {'agree':>7} {'under':>6} {'over':>5}  over by true height")
    for clear, unseen in itertools.product(CLEAR_FRACTIONS, (False, True)):
        read = np.array([stack_height_from_depth(d, BLOCK_SIZE, cell, clear_fraction=clear, unseen_side_clear=unseen)
                         for d in depth])
        over = read > true
        by_height = ", ".join(f"{h}: {int(over[true == h].sum())}" for h in np.unique(true))
        print(f"{clear:>14} {str(unseen):>12} {100 * np.mean(read == true):6.1f}% {int((read < true).sum()):>6} "
              f"{int(over.sum()):>5}  {by_height}")


if __name__ == "__main__":
    main()

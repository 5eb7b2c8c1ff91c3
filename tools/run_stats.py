"""Per-primitive success of a RoManNet training run, from the history in its checkpoint.

Prints, over the first --iterations iterations (default: all), the pushes, picks and places with
their success rates, the completed episodes and the steps dropped by failed simulations, then the
same rates per --window iterations.

    python tools/run_stats.py runs/romannet_clutter_bins [--iterations 1750] [--window 100]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from drake_manip.checkpoint import load_checkpoint
from drake_manip.models.romannet import PRIMITIVES
from drake_manip.rl.trainer import CHECKPOINT


def rates(primitive: np.ndarray, success: np.ndarray) -> str:
    """'push N (r %), pick N (r %), place N (r %)' over the given steps."""
    parts = []
    for i, name in enumerate(PRIMITIVES):
        chosen = primitive == i
        rate = f"{100 * success[chosen].mean():.1f} %" if chosen.any() else "-"
        parts.append(f"{name} {chosen.sum()} ({rate})")
    return ", ".join(parts)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("run", type=Path, help="a training run's --out folder")
    p.add_argument("--iterations", type=int, default=None)
    p.add_argument("--window", type=int, default=100)
    args = p.parse_args(argv)
    state = load_checkpoint(args.run / CHECKPOINT)
    history = {k: np.asarray(v) for k, v in state["history"].items()}
    n = state["iteration"] if args.iterations is None else min(args.iterations, state["iteration"])
    primitive, success = history["primitive"][:n], history["success"][:n].astype(bool)
    failures = sum(f["iteration"] < n for f in state["sim_failures"])
    print(f"{args.run}: checkpoint at iteration {state['iteration']}; over the first {n}: {rates(primitive, success)}; "
          f"{int((history['completed_ideal'][:n] > 0).sum())} episodes completed, "
          f"{failures} steps dropped by failed simulations")
    for lo in range(0, n, args.window):
        hi = min(lo + args.window, n)
        print(f"  iterations {lo + 1}-{hi}: {rates(primitive[lo:hi], success[lo:hi])}")


if __name__ == "__main__":
    main()

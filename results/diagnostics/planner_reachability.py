"""How many push and pick requests over the RL cell's workspace the planner finds infeasible, with
and without the reseeded second try of an IK line step (`planning._line_step`).

A greedy RoManNet test run on 30 blocks ended with one pick judged infeasible ten times in a row
(`romannet_pick_failures_clutter30_shipped_run19.txt`); this sweeps a grid of requests from the
arm's home configuration to see how common such requests are. `LINE_RESEED_NUDGE` = 0 makes the
second try the same as the first, which is the planner before the fix.

    python results/diagnostics/planner_reachability.py [--grid 5] [--angles 8]
"""

from __future__ import annotations

import argparse
import collections
import itertools
import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np

from drake_manip import planning
from drake_manip.planning import MotionPlanner, PlanningError, PrimitiveRequest
from drake_manip.scenario import load_scenario


def sweep(planner: MotionPlanner, requests: list[PrimitiveRequest]) -> collections.Counter:
    """Infeasible requests counted by primitive and the phase that failed ("ok" when planned)."""
    counts = collections.Counter()
    for request in requests:
        try:
            planner.plan(request, planner.home_q)
            counts[(request.primitive, "ok")] += 1
        except PlanningError as error:
            counts[(request.primitive, str(error).split(":")[0])] += 1
    return counts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=5, help="positions per side of the workspace square")
    p.add_argument("--angles", type=int, default=8, help="angles per primitive (pick over π, push over 2π)")
    args = p.parse_args()
    scenario = load_scenario("rl_cell")
    lo, hi = np.array(scenario.workspace.bounds_min), np.array(scenario.workspace.bounds_max)
    margin = 0.03  # the heightmap's border cells are not action candidates either
    xs, ys = (np.linspace(lo[i] + margin, hi[i] - margin, args.grid) for i in range(2))
    requests = [PrimitiveRequest("pick", (x, y, z), k * np.pi / args.angles)
                for x, y, z, k in itertools.product(xs, ys, (0.0, 0.025), range(args.angles))]
    requests += [PrimitiveRequest("push", (x, y, 0.0), k * 2 * np.pi / args.angles)
                 for x, y, k in itertools.product(xs, ys, range(args.angles))]
    planner = MotionPlanner(scenario)
    results = {}
    for label, nudge in (("one seed (before)", 0.0), ("reseeded second try", planning.LINE_RESEED_NUDGE)):
        planning.LINE_RESEED_NUDGE = nudge
        results[label] = sweep(planner, requests)
    print(f"{len(requests)} requests from the home configuration, grid {args.grid}×{args.grid}, "
          f"{args.angles} angles; pick surfaces at z = 0 and 2.5 cm")
    keys = sorted(set().union(*results.values()))
    print("| primitive | outcome | " + " | ".join(results) + " |")
    print("|---|---|" + "---|" * len(results))
    for primitive, outcome in keys:
        print(f"| {primitive} | {outcome} | " + " | ".join(str(c[(primitive, outcome)]) for c in results.values()) + " |")


if __name__ == "__main__":
    main()

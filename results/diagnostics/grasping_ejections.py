"""Does the grasping cell ("lagged" contact at 8 ms) throw objects out as the RL cell did?

    python results/diagnostics/grasping_ejections.py [--runs 5] [--seed 2000]
Runs the clutter protocol's GR-ConvNet runs (same settings as `python -m drake_manip.scenarios.clutter`
with its defaults, seeds seed..seed+runs-1) with a Simulator monitor that only watches: every
object that moves faster than `drake_manip.ejection`'s limits at some step is counted (nothing is
parked, so the runs are the protocol's own). Prints per run the attempts, successes and the
objects that went over the limits.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np  # noqa: E402
from pydrake.systems.framework import EventStatus  # noqa: E402

from drake_manip.ejection import EjectionGuard  # noqa: E402
from drake_manip.evaluation import grasping  # noqa: E402
from drake_manip.scenarios import _protocol_cli as protocol  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--seed", type=int, default=2000)
    args = p.parse_args()
    settings = protocol.RunSettings(arm="ur5e", object_set="household", objects=10, clutter=True,
                                    base_seed=args.seed, max_failures=10, weights=protocol.DEFAULT_WEIGHTS,
                                    X_WC=None, images=None)
    thrown: set[str] = set()
    run_primitive = grasping.run_primitive

    def watched(station, simulator, *a, **k):
        guard = EjectionGuard(station.plant, [station.object_body(i) for i in range(len(station.objects))])

        def monitor(root_context):
            for i in np.flatnonzero(guard.too_fast(station.plant.GetMyContextFromRoot(root_context))):
                thrown.add(station.objects[i].name)
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        try:
            return run_primitive(station, simulator, *a, **k)
        finally:
            simulator.clear_monitor()

    grasping.run_primitive = watched
    total = 0
    for run in range(args.runs):
        thrown.clear()
        attempts = protocol.run_one(settings, ("grconvnet", args.seed + run))
        total += len(thrown)
        print(f"seed {args.seed + run}: {len(attempts)} attempts, {sum(a.success for a in attempts)} in the basket, "
              f"over the ejection limits: {sorted(thrown) or 'none'}", flush=True)
    print(f"{total} objects over the limits in {args.runs} runs")


if __name__ == "__main__":
    main()

"""Pick-cycle benchmark: wall time per pick attempt (detect, plan + execute pick, place, return)
in the 10-object clutter scenario, median and spread, split by stage, with the simulated seconds
per attempt and the real-time factor of the attempts (simulated / wall seconds).

    python benchmarks/pick_cycle.py [--policy grconvnet|baseline] [--attempts 10]
Baseline in the same run: the simple depth-blob policy, so the ratio shows what GR-ConvNet
detection costs per attempt relative to it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.protocols.grasping import POLICIES, attempt_pick_and_place, objects_on_table  # noqa: E402
from drake_manip.protocols.settings import DEFAULT_AVERAGE_HALF_TURN, DEFAULT_WEIGHTS  # noqa: E402
from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def measure(policy: str, attempts: int, seed: int, weights: Path) -> dict:
    detector = None
    if policy == "grconvnet":
        from drake_manip.models.inference import GraspDetector
        from drake_manip.models.weights import load_grconvnet

        detector = GraspDetector(load_grconvnet(weights), average_half_turn=DEFAULT_AVERAGE_HALF_TURN)
    scenario = load_scenario("grasping_cell")
    scenario.objects.count, scenario.objects.seed = 10, seed
    station = build_station(scenario, with_planner=True, grasp_detector=detector)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(seed))
    records, sim_seconds = [], []
    context = simulator.get_context()
    while len(records) < attempts and objects_on_table(station, context):
        t0 = context.get_time()
        records.append(attempt_pick_and_place(station, simulator, POLICIES[policy], policy, 0, len(records)))
        sim_seconds.append(context.get_time() - t0)
    stages = ("detect", "pick", "place", "home")
    totals = np.array([sum(r.times.values()) for r in records])
    row = {"policy": policy, "attempts": len(records), "successes": sum(r.success for r in records),
           "wall_median_s": float(np.median(totals)), "wall_p10_s": float(np.percentile(totals, 10)),
           "wall_p90_s": float(np.percentile(totals, 90)), "sim_median_s": float(np.median(sim_seconds)),
           "real_time_factor": float(np.sum(sim_seconds) / np.sum(totals))}
    for stage in stages:
        values = [r.times.get(stage, 0.0) for r in records]
        row[f"{stage}_median_s"] = float(np.median(values))
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", choices=tuple(POLICIES), default="grconvnet")
    parser.add_argument("--attempts", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    rows = [measure("baseline", args.attempts, args.seed, args.weights)]
    if args.policy != "baseline":
        rows.append(measure(args.policy, args.attempts, args.seed, args.weights))
    for row in rows:
        row["wall_vs_baseline"] = row["wall_median_s"] / rows[0]["wall_median_s"]
    write_report("pick_cycle", rows, args.out, {"scene": "grasping_cell, 10 household objects"})


if __name__ == "__main__":
    main()

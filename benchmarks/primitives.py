"""Primitive benchmark: wall time per push / pick / place in a 10-object scene (median and
spread), split into IK planning and simulation, and IK time per solve.

    python benchmarks/primitives.py [--repeats 5] [--out benchmarks/results]
Baseline in the same run: the same primitives in an empty cell (no objects), so the ratio shows
what contact with the clutter costs. Target on 2 cores: median <= 1.0 s wall per primitive.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.primitives import run_primitive  # noqa: E402
from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def _targets(station, context, rng, n):
    """Primitive requests at object positions (or random workspace points when empty)."""
    ws = station.scenario.workspace
    poses = list(station.diagram.GetOutputPort("object_poses").Eval(context).values())
    for i in range(n):
        if poses:
            p = poses[i % len(poses)].translation()
            yield np.array([p[0], p[1], p[2] + 0.02])
        else:
            yield np.array([*rng.uniform(ws.bounds_min, ws.bounds_max), 0.02])


def measure(count: int, repeats: int, seed: int) -> list[dict]:
    scenario = load_scenario("rl_cell")
    scenario.objects.count = count
    station = build_station(scenario, with_planner=True)
    simulator = station.create_simulator()
    if count:
        station.spawn_objects(simulator, np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    stats = {p: [] for p in ("push", "pick", "place")}
    ik = []
    for p_W in _targets(station, simulator.get_context(), rng, repeats):
        for primitive in stats:
            theta = float(rng.uniform(0, np.pi))
            out = run_primitive(station, simulator, primitive, p_W, theta)
            stats[primitive].append((out.wall_time, out.result.plan_wall_time, out.sim_wall_time,
                                     out.result.sim_end - out.result.sim_start))
            if out.result.ik_solves:
                ik.append(out.result.ik_time / out.result.ik_solves)
        run_primitive(station, simulator, "home")
    rows = []
    for primitive, values in stats.items():
        v = np.array(values)
        rows.append({"scene": f"{count} objects", "primitive": primitive, "n": len(v),
                     "wall_median_s": float(np.median(v[:, 0])),
                     "wall_p10_s": float(np.percentile(v[:, 0], 10)),
                     "wall_p90_s": float(np.percentile(v[:, 0], 90)),
                     "plan_median_s": float(np.median(v[:, 1])),
                     "physics_median_s": float(np.median(v[:, 2])),
                     "sim_time_median_s": float(np.median(v[:, 3])),
                     "ik_ms_per_solve": 1e3 * float(np.median(ik)) if ik else None})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    base = measure(0, args.repeats, args.seed)
    clutter = measure(10, args.repeats, args.seed)
    for b, c in zip(base, clutter):
        c["wall_vs_empty"] = c["wall_median_s"] / b["wall_median_s"]
    write_report("primitives", base + clutter, args.out,
                 {"target": "median <= 1.0 s wall per primitive (10 objects)",
                  "rendering": "no camera frame is rendered during a primitive"})


if __name__ == "__main__":
    main()

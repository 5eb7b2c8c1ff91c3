"""Scale-out benchmark: isolated-object episodes (baseline policy) per minute with 1 and 2 workers,
in-process, in spawned local processes, and on a local Ray cluster.

    python benchmarks/scaleout.py [--episodes 12] [--out benchmarks/results]
Baseline in the same run: the in-process, one-worker run of the same seeds; every other row must
reproduce its attempts exactly (`identical`). `episodes_per_min` counts the whole run, worker
start-up included (each worker imports Drake and builds its own diagrams); `warm_episodes_per_min`
counts only the episodes finished after every worker delivered its first one.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import functools
import importlib.util
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.parallel import run_episodes  # noqa: E402
from drake_manip.scenarios._protocol_cli import DEFAULT_WEIGHTS, RunSettings, outcomes, run_one  # noqa: E402

BACKENDS = [("in-process", 1, None), ("processes", 2, None), ("ray local", 1, "local"), ("ray local", 2, "local")]


def measure(episodes: int, seed: int) -> list[dict]:
    settings = RunSettings(arm="ur5e", object_set="household", objects=1, clutter=False, base_seed=seed,
                           max_failures=10, weights=DEFAULT_WEIGHTS, X_WC=None, images=None)
    keys = [("baseline", seed + i) for i in range(episodes)]
    has_ray = importlib.util.find_spec("ray") is not None
    rows, reference = [], None
    for backend, workers, address in BACKENDS:
        if address is not None and not has_ray:
            continue
        done_at, t0 = [], time.perf_counter()
        runs = run_episodes(functools.partial(run_one, settings), keys, workers=workers, ray_address=address,
                            progress=lambda key, attempts: done_at.append(time.perf_counter() - t0))
        attempts = outcomes({"attempts": [dc.asdict(a) for run in runs for a in run]})
        reference = reference or attempts
        warm = done_at[-1] - done_at[workers - 1]
        rows.append({"backend": backend, "workers": workers, "episodes": episodes, "wall_s": done_at[-1],
                     "first_result_s": done_at[0], "episodes_per_min": 60 * episodes / done_at[-1],
                     "warm_episodes_per_min": 60 * (episodes - workers) / warm if warm > 0 else None,
                     "speedup": rows[0]["wall_s"] / done_at[-1] if rows else 1.0,
                     "identical": attempts == reference})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    rows = measure(args.episodes, args.seed)
    write_report("scaleout", rows, args.out,
                 {"protocol": "isolated, household objects, baseline policy, UR5e",
                  "cpus": os.cpu_count(), "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
                  "ray": "installed" if importlib.util.find_spec("ray") else "not installed: Ray rows skipped"})


if __name__ == "__main__":
    main()

"""Memory kept per station build: resident-set growth over repeated build_station calls, against
the first build as baseline (pydrake keeps part of each dropped Diagram alive). With --recycled the
builds go through `parallel.run_episodes(workers=1)`, as the protocols' --workers 1 runs do: no
process builds more than TASKS_PER_WORKER stations, so the growth stops there.

    python benchmarks/station_memory.py [--builds 5] [--recycled]
"""

from __future__ import annotations

import argparse
import functools
import gc
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.parallel import TASKS_PER_WORKER, run_episodes  # noqa: E402
from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def build(scenario, index: int) -> dict:
    """Build and drop one station; the peak resident memory of this process after it."""
    station = build_station(scenario)
    del station
    gc.collect()
    return {"build": index + 1, "process": os.getpid(), "peak_rss_mb": _rss_mb()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builds", type=int, default=5)
    parser.add_argument("--recycled", action="store_true",
                        help=f"build through run_episodes(workers=1): a new process every {TASKS_PER_WORKER} builds")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    scenario = load_scenario("grasping_cell")
    scenario.objects.count = 0
    if args.recycled:
        rows = run_episodes(functools.partial(build, scenario), range(args.builds), workers=1)
    else:
        rows = [build(scenario, i) for i in range(args.builds)]
    for row in rows:
        row["growth_vs_first_mb"] = row["peak_rss_mb"] - rows[0]["peak_rss_mb"]
    per_build = (rows[-1]["growth_vs_first_mb"] / max(len(rows) - 1, 1)) if not args.recycled else None
    write_report("station_memory_recycled" if args.recycled else "station_memory", rows, args.out,
                 {"mb_kept_per_build": per_build, "max_rss_mb": max(r["peak_rss_mb"] for r in rows),
                  "processes": len({r["process"] for r in rows})})


if __name__ == "__main__":
    main()

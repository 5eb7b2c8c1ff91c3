"""Memory kept per station build: resident-set growth over repeated build_station calls, against
the first build as baseline (pydrake keeps part of each dropped Diagram alive).

    python benchmarks/station_memory.py [--builds 5]
"""

from __future__ import annotations

import argparse
import gc
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    scenario = load_scenario("grasping_cell")
    scenario.objects.count = 0
    rows = []
    for i in range(args.builds):
        station = build_station(scenario)
        del station
        gc.collect()
        rows.append({"build": i + 1, "peak_rss_mb": _rss_mb()})
    for row in rows:
        row["growth_vs_first_mb"] = row["peak_rss_mb"] - rows[0]["peak_rss_mb"]
    per_build = rows[-1]["growth_vs_first_mb"] / max(len(rows) - 1, 1)
    write_report("station_memory", rows, args.out, {"mb_kept_per_build": per_build})


if __name__ == "__main__":
    main()

"""Which contacts a settled 10-block rl_cell scene computes each step: hydroelastic surfaces (with
their triangle counts) and point-contact fallback pairs (issue 2's real-time factor).

    python results/diagnostics/settled_contact_pairs.py
"""

from __future__ import annotations

import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

from pydrake.geometry import HydroelasticContactRepresentation

from drake_manip.scenario import load_scenario
from drake_manip.station import build_station


def main() -> None:
    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count = "toy_blocks", 10
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator)
    query = station.diagram.GetOutputPort("query_object").Eval(simulator.get_context())
    name = query.inspector().GetName
    surfaces, points = query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kTriangle)
    print(f"hydroelastic surfaces: {len(surfaces)}, {sum(s.num_faces() for s in surfaces)} triangles in all")
    for s in surfaces:
        print(f"  {name(s.id_M())} | {name(s.id_N())}: {s.num_faces()} triangles")
    print(f"point-contact fallback pairs: {len(points)}")
    for p in points:
        print(f"  {name(p.id_A)} | {name(p.id_B)}: depth {1e3 * p.depth:.2f} mm")


if __name__ == "__main__":
    main()

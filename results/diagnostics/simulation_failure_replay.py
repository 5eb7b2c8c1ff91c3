"""Replay one clutter run of the grasp protocol until its simulation fails, and show how it got there
(issue 5: clutter seeds 2001 and 2012 ended by "SceneGraph encountered a non-finite value").

Every simulator step records the fastest object (speed, position) and the largest generalized
velocity and the objects' hydroelastic contacts; on failure it prints the steps of the last half
second and the objects' contacts off the table every 0.05 s over it.

    python results/diagnostics/simulation_failure_replay.py [--seed 2012] [--weights FILE]
"""

from __future__ import annotations

import argparse
import collections
import os
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
from pydrake.systems.framework import EventStatus

from drake_manip.evaluation.grasping import POLICIES, attempt_pick_and_place
from drake_manip.scenarios._protocol_cli import DEFAULT_WEIGHTS, RunSettings, _detector, _scenario
from drake_manip.station import build_station


def contacts_of(station, context, names: set[str]) -> list[str]:
    """Hydroelastic contacts touching the named objects, except with the table (objects at rest
    there): the pair, face count, force on M, area."""
    plant = station.plant
    results = plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(context))
    inspector = station.scene_graph.model_inspector()
    lines = []
    for k in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(k)
        surface = info.contact_surface()
        pair = [inspector.GetName(g) for g in (surface.id_M(), surface.id_N())]
        if any(n.split("::")[0] in names for n in pair) and not any(n.startswith("table::") for n in pair):
            force = np.round(info.F_Ac_W().translational(), 2)
            lines.append(f"    {pair[0]} | {pair[1]}: {surface.num_faces()} faces, force {force} N, "
                         f"area {1e4 * surface.total_area():.2f} cm²")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=2012, help="the run's seed (the protocol's --seed 2000 plus the run)")
    p.add_argument("--weights", type=Path, default=Path(DEFAULT_WEIGHTS))
    p.add_argument("--attempts", type=int, default=10)
    args = p.parse_args()
    settings = RunSettings(arm="ur5e", object_set="household", objects=10, clutter=True, base_seed=2000,
                           max_failures=10, weights=args.weights, X_WC=None, images=None)
    station = build_station(_scenario(settings, args.seed), with_planner=True, grasp_detector=_detector(args.weights))
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(args.seed))
    plant, names = station.plant, [spec.name for spec in station.objects]
    steps, snapshots = [], collections.deque(maxlen=80)  # 80 steps: more than 0.5 s at 8 ms

    def monitor(root):
        plant_context = plant.GetMyContextFromRoot(root)
        speeds = [np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(plant_context, station.object_body(i))
                                 .translational()) for i in range(len(names))]
        i = int(np.argmax(speeds))
        p_WO = plant.EvalBodyPoseInWorld(plant_context, station.object_body(i)).translation()
        v_max = float(np.abs(plant.GetVelocities(plant_context)).max())
        steps.append((root.get_time(), names[i], speeds[i], np.round(p_WO, 3), v_max))
        snapshots.append((root.get_time(), names[i], contacts_of(station, root, set(names))))
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    for index in range(args.attempts):
        try:
            attempt = attempt_pick_and_place(station, simulator, POLICIES["grconvnet"], "grconvnet", 0, index)
        except RuntimeError as error:
            print(f"attempt {index}: simulation failed at t = {steps[-1][0]:.3f} s: {str(error)[:120]}")
            print("steps of the last 0.5 s (time, fastest object, its speed and position, largest |v|):")
            for t, name, speed, p_WO, v_max in steps:
                if t > steps[-1][0] - 0.5:
                    print(f"  t={t:.3f} {name} {speed:.3g} m/s at {p_WO}, max |v| {v_max:.3g}")
            shown = -1.0
            for t, name, lines in snapshots:
                if t > steps[-1][0] - 0.5 and t - shown >= 0.05:
                    shown = t
                    print(f"object contacts at t={t:.3f} (fastest object {name}):")
                    print("\n".join(lines) or "    none")
            return
        print(f"attempt {index}: {attempt.outcome} ({attempt.object}) at t = {simulator.get_context().get_time():.2f} s")
    print("no simulation failure")


if __name__ == "__main__":
    main()

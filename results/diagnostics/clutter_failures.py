"""Where cluttered pick-and-place attempts fail: runs the clutter protocol of one seed with the
primitive runner traced every 50 ms, and prints per attempt the object nearest the grasp (kind,
size, centre height), the fingertip height, the grasp width the policy chose, the
highest rise of that object during the pick, and, when it was lifted and lost, the moment it left
the fingers (time into the place move and the tool speed then).

    python results/diagnostics/clutter_failures.py --seeds 2000 2001 --policy grconvnet
"""
import argparse
from pathlib import Path

import numpy as np

import drake_manip.evaluation.grasping as grasping
from drake_manip import primitives
from drake_manip.planning import FINGERTIP_BELOW_TCP, pick_tcp_height
from drake_manip.scenarios._protocol_cli import RunSettings, run_one

trace = []  # (primitive, t, p_WT, {name: p_WO}, {name: R_TO}) per check period of the current attempt
run_primitive = primitives.run_primitive


class TracingSimulator:
    """The simulator, recording tool and object poses after every AdvanceTo (run_primitive's
    CHECK_PERIOD steps) of one primitive."""

    def __init__(self, simulator, station, primitive):
        self._simulator, self._station, self._primitive = simulator, station, primitive

    def __getattr__(self, name):
        return getattr(self._simulator, name)

    def AdvanceTo(self, t):
        self._simulator.AdvanceTo(t)
        station, context = self._station, self._simulator.get_context()
        poses = station.diagram.GetOutputPort("object_poses").Eval(context)
        X_WT = station.tool_frame.CalcPoseInWorld(station.plant.GetMyContextFromRoot(context))
        trace.append((self._primitive, context.get_time(), X_WT.translation().copy(),
                      {n: X.translation().copy() for n, X in poses.items()},
                      {n: X_WT.rotation().inverse().multiply(X.rotation()) for n, X in poses.items()}))


def traced_run_primitive(station, simulator, primitive, *args, **kwargs):
    """primitives.run_primitive on a TracingSimulator."""
    return run_primitive(station, TracingSimulator(simulator, station, primitive), primitive, *args, **kwargs)


def describe(station, attempt, z_table):
    specs = {s.name: s for s in station.objects}
    picks = [e for e in trace if e[0] == "pick"]
    if not picks or not attempt.grasp:
        return f"{attempt.index:2d} {attempt.pick_status}"
    p_G = np.array(attempt.grasp["p_W"])
    start = picks[0][3]
    near = min(start, key=lambda n: np.linalg.norm(start[n][:2] - p_G[:2]))
    s = specs[near]
    rise = max(e[3][near][2] for e in picks) - start[near][2]
    tip = float(pick_tcp_height(p_G[2], z_table, station.scenario.end_effector)) - FINGERTIP_BELOW_TCP
    line = (f"{attempt.index:2d} {attempt.outcome:16s} {s.kind:8s} {near:12s} r={s.radius:.3f} h/2={s.half_height:.3f}"
            f" centre_z={start[near][2] - z_table:.3f} tip_z={tip - z_table:.3f} grasp_dxy={np.linalg.norm(start[near][:2] - p_G[:2]):.3f}"
            f" rise_max={rise:.3f} w={attempt.grasp['width']:.3f}")
    places = [e for e in trace if e[0] == "place"]
    if places and attempt.outcome != "in basket":
        off0, R_TO0 = places[0][3][near] - places[0][2], places[0][4][near]
        for i, (_, t, p_WT, pos, R_TO) in enumerate(places):
            if np.linalg.norm(pos[near] - p_WT - off0) > 0.02:
                v = np.linalg.norm(p_WT - places[max(i - 1, 0)][2]) / primitives.CHECK_PERIOD
                turn = np.degrees(R_TO0.inverse().multiply(R_TO[near]).ToAngleAxis().angle())
                line += (f" | lost at {t - places[0][1]:.2f}/{places[-1][1] - places[0][1]:.2f} s tool z {p_WT[2] - z_table:.2f}"
                         f" speed {v:.2f} m/s, turned {turn:.0f} deg in the fingers")
                break
        basket = station.scenario.workspace.basket
        end = trace[-1][3][near]
        line += (f" | ends {np.round(end[:2] - basket.center_xy, 3).tolist()} from the basket centre,"
                 f" {end[2] - z_table - basket.wall:.3f} above its floor")
    return line


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[2000])
    ap.add_argument("--policy", default="grconvnet")
    ap.add_argument("--weights", type=Path, default=Path("drake_manip/models/pretrained/grconvnet_v2_rgbd_drake.safetensors"))
    args = ap.parse_args()
    grasping.run_primitive = traced_run_primitive
    original = grasping.attempt_pick_and_place

    def attempt_and_print(station, simulator, *a, **k):
        trace.clear()
        try:
            attempt = original(station, simulator, *a, **k)
        except RuntimeError as error:
            print(f"simulation failed: {error}\n  fastest objects in the last traced periods before it:")
            for (primitive, t, _, pos, _), (_, _, _, before, _) in zip(trace[-6:][1:], trace[-6:]):
                speeds = {n: np.linalg.norm(pos[n] - before[n]) / primitives.CHECK_PERIOD for n in pos}
                fast = sorted(speeds, key=speeds.get, reverse=True)[:2]
                print(f"  {primitive} t={t:.2f} " + ", ".join(f"{n} {speeds[n]:.2f} m/s at z {pos[n][2]:.3f}" for n in fast))
            raise
        print(describe(station, attempt, station.scenario.workspace.table_height), flush=True)
        return attempt

    import drake_manip.scenarios._protocol_cli as cli
    cli.attempt_pick_and_place = attempt_and_print
    for seed in args.seeds:
        settings = RunSettings("ur5e", "household", 10, True, args.seeds[0], 10, args.weights, None, None)
        print(f"# seed {seed}", flush=True)
        run_one(settings, (args.policy, seed))


if __name__ == "__main__":
    main()

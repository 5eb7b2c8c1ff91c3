"""Where GR-ConvNet grasps one long box alone on the grasping cell's table (issue 5's box check).

For a household box at a known pose (objects seed 214: 13.1 x 4.8 x 4.5 cm, B's x along its
length) and several yaws and positions, prints the best grasp's distance from the box centre and
the angle between its grasp axis and the box's long axis (90 degrees = across the short side).

    python results/diagnostics/box_grasp.py [--weights FILE] [--seed 214] [--average-half-turn]
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.grasp import angle_difference
from drake_manip.models.inference import GraspDetector
from drake_manip.models.weights import load_grconvnet
from drake_manip.scenario import load_scenario
from drake_manip.scenarios._protocol_cli import DEFAULT_WEIGHTS
from drake_manip.station import build_station


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    p.add_argument("--seed", type=int, default=214, help="household objects seed that draws one box")
    p.add_argument("--average-half-turn", action="store_true", help="GraspDetector's option of that name")
    args = p.parse_args()
    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, args.seed
    scenario.objects.drop_box = False
    station = build_station(scenario, with_planner=True, grasp_detector=GraspDetector(load_grconvnet(args.weights), average_half_turn=args.average_half_turn))
    (spec,) = station.objects
    if spec.kind != "box":
        raise SystemExit(f"seed {args.seed} draws a {spec.kind}, not a box")
    context = station.diagram.CreateDefaultContext()
    station.set_default_commands(context)  # the arm at home, out of view
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    print(f"weights {args.weights}{' averaged over a half turn' if args.average_half_turn else ''}; "
          f"box seed {args.seed}, half height {spec.half_height - 0.001:.4f} m")
    print("| yaw (deg) | p_WB xy (m) | centre error (cm; along and across the length) | axis to long side (deg) | width (cm) | Q |")
    print("|---|---|---|---|---|---|")
    for yaw_deg in (0, 30, 60, 90, 135):
        for xy in ((0.45, 0.025), (0.55, -0.025)):
            p_WB = [*xy, scenario.workspace.table_height + spec.half_height - 0.001]
            station.plant.SetFreeBodyPose(plant_context, station.object_body(0),
                                          RigidTransform(RotationMatrix.MakeZRotation(math.radians(yaw_deg)), p_WB))
            g = station.diagram.GetOutputPort("grasp").Eval(context)
            error = 100 * np.linalg.norm(g.p_RG[:2] - np.array(xy))
            axis = math.degrees(angle_difference(g.yaw, math.radians(yaw_deg)))
            d = 100 * (g.p_RG[:2] - np.array(xy))
            c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
            print(f"| {yaw_deg} | {xy} | {error:.2f} ({c * d[0] + s * d[1]:+.1f} along, {-s * d[0] + c * d[1]:+.1f} across) | {axis:.0f} | {100 * g.width:.1f} | {g.quality:.2f} |")


if __name__ == "__main__":
    main()

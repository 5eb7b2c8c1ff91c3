"""The best grasp's distance from the box centre at the two poses of
tests/systems/test_grasp_detector.py, for any weights (issue 5's 1 cm check).

    python results/diagnostics/box_test_poses.py [--weights FILE] [--average-half-turn]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "systems"))
import test_grasp_detector as box_test  # noqa: E402  (its poses, box seed and best_grasp)

from drake_manip.grasp import angle_difference  # noqa: E402
from drake_manip.models.inference import GraspDetector  # noqa: E402
from drake_manip.models.weights import load_grconvnet  # noqa: E402
from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.scenarios._protocol_cli import DEFAULT_WEIGHTS  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    p.add_argument("--average-half-turn", action="store_true")
    args = p.parse_args()
    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, box_test.BOX_SEED
    scenario.objects.drop_box = False
    detector = GraspDetector(load_grconvnet(args.weights), device="cpu", average_half_turn=args.average_half_turn)
    station = build_station(scenario, with_planner=True, grasp_detector=detector)
    print(f"weights {args.weights}{' averaged over a half turn' if args.average_half_turn else ''}")
    for p_WB_xy, yaw_deg in box_test.POSES:
        grasp, p_WB, yaw = box_test.best_grasp(station, p_WB_xy, yaw_deg)
        error = 100 * np.linalg.norm(grasp.p_RG[:2] - p_WB[:2])
        print(f"  box at {p_WB_xy}, yaw {yaw_deg:.0f} deg: grasp centre {error:.2f} cm from the box centre, "
              f"axis {math.degrees(angle_difference(grasp.yaw, yaw)):.0f} deg from the length")


if __name__ == "__main__":
    main()

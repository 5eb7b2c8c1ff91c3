"""GR-ConvNet's quality map along and across the long box of issue 5's test, and where its maximum
lands on the input as rendered and on the input turned 180 degrees (mapped back).

For the box alone (objects seed 214, 13.1 x 4.8 x 4.5 cm) at yaw 0 and 90 degrees, prints Q on the
network's 224 grid every 3 cells through the box centre, along its length and across it, and the
argmax of Q for both inputs. A grasp and its 180-degree turn are the same grasp, so a detector free of
direction bias would put both maxima in one place.

    python results/diagnostics/box_q_profile.py [--weights FILE]
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np
import torch
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.models.inference import GraspDetector, decode_maps
from drake_manip.models.weights import load_grconvnet
from drake_manip.scenario import load_scenario
from drake_manip.scenarios._protocol_cli import DEFAULT_WEIGHTS
from drake_manip.station import build_station


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    args = p.parse_args()
    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, 214
    scenario.objects.drop_box = False
    detector = GraspDetector(load_grconvnet(args.weights), device="cpu", optimize=False)
    station = build_station(scenario, with_planner=True)
    (spec,) = station.objects
    context = station.diagram.CreateDefaultContext()
    station.set_default_commands(context)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    top, left, size = crop = station.image_crop()
    scale = 224 / size
    np.set_printoptions(precision=2, linewidth=200, suppress=True)
    print(f"weights {args.weights}; crop {crop}; one grid cell = {1e3 * size / 224 * 0.75 / 618.6:.2f} mm at the table")
    for yaw_deg in (0, 90):
        station.plant.SetFreeBodyPose(plant_context, station.object_body(0), RigidTransform(
            RotationMatrix.MakeZRotation(math.radians(yaw_deg)),
            [0.45, 0.025, scenario.workspace.table_height + spec.half_height - 0.001]))
        rgb = station.diagram.GetOutputPort("color_image").Eval(context).data[:, :, :3].copy()
        depth = station.diagram.GetOutputPort("depth_image").Eval(context).data[:, :, 0].copy()
        labels = station.diagram.GetOutputPort("label_image").Eval(context).data[:, :, 0]
        rows, cols = np.nonzero(labels == int(station.object_body(0).index()))
        r0, c0 = int(round((rows.mean() - top) * scale)), int(round((cols.mean() - left) * scale))
        x = detector.preprocess(rgb, depth, crop)
        with torch.no_grad():
            plain = decode_maps(torch.cat(detector.model(x), 1)[0].numpy())[0]
            turned = decode_maps(torch.cat(detector.model(torch.flip(x, (2, 3))), 1)[0].numpy()[:, ::-1, ::-1].copy())[0]
        along_rows = yaw_deg == 0  # the camera's image rows run along world x
        print(f"\nyaw {yaw_deg} deg: box centre at grid cell ({r0}, {c0}); its length runs along the image "
              f"{'rows' if along_rows else 'columns'}")
        for name, q in (("as rendered", plain), ("turned 180 deg", turned)):
            r, c = np.unravel_index(np.argmax(q), q.shape)
            along = q[r0 - 30:r0 + 31:3, c0] if along_rows else q[r0, c0 - 30:c0 + 31:3]
            across = q[r0, c0 - 30:c0 + 31:3] if along_rows else q[r0 - 30:r0 + 31:3, c0]
            print(f"  {name}: argmax at ({r}, {c}), {r - r0:+d} rows and {c - c0:+d} columns from the centre, Q {q[r, c]:.2f}")
            print(f"    Q along the length, -30..+30 cells: {along}")
            print(f"    Q across it,        -30..+30 cells: {across}")


if __name__ == "__main__":
    main()

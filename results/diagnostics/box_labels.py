"""What the labeller marks positive on issue 5's long box (objects seed 214) alone at yaw 0 on the
grasping cell's table: for three labelling seeds, the grasps' offsets along the box from its
centre, and the Q label map along the length through the centre (every 4 original pixels).

    python results/diagnostics/box_labels.py
"""
import os, math, sys
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from drake_manip.datasets.synthetic import AntipodalLabeller, SyntheticConfig
from drake_manip.grasp import label_maps
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
scenario = load_scenario("grasping_cell")
scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, 214
scenario.objects.drop_box = False
station = build_station(scenario, with_planner=True)
(spec,) = station.objects
context = station.diagram.CreateDefaultContext(); station.set_default_commands(context)
pc = station.plant.GetMyMutableContextFromRoot(context)
xy = (0.45, 0.025)
station.plant.SetFreeBodyPose(pc, station.object_body(0), RigidTransform(RotationMatrix.MakeZRotation(0.0), [*xy, spec.half_height - 0.001 + scenario.workspace.table_height]))
lab = station.diagram.GetOutputPort("label_image").Eval(context).data[:, :, 0].copy()
depth = station.diagram.GetOutputPort("depth_image").Eval(context).data[:, :, 0].copy()
L = AntipodalLabeller(station, context, SyntheticConfig())
for seed in range(3):
    labels = L.label(lab, depth, np.random.default_rng(seed))
    along = np.array([g.p_WG[0] - xy[0] for g in labels]) * 100
    yaw = np.degrees([g.yaw for g in labels])
    print("seed", seed, len(labels), "grasps; along-length offsets (cm):", np.round(np.sort(along), 1))
    q, a, w = label_maps([g.rectangle for g in labels], lab.shape)
    rows, cols = np.nonzero(lab == int(station.object_body(0).index()))
    r0, c0 = int(rows.mean()), int(cols.mean())
    print("  label Q along the length (rows, every 4 px):", q[r0 - 60:r0 + 61:4, c0].astype(int))

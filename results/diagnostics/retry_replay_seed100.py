"""Replay clutter seed 100 run 0 to the stuck sphere and inspect the failing pick."""
import sys, numpy as np
from drake_manip.scenarios._protocol_cli import RunSettings, _scenario, _detector
from drake_manip.evaluation.grasping import POLICIES, attempt_pick_and_place, objects_on_table
from drake_manip.primitives import run_primitive, tool_position
from drake_manip.station import build_station
from pathlib import Path
w = Path(sys.argv[1]).resolve()
s = RunSettings("ur5e","household",10,True,100,10,w,None,None)
st = build_station(_scenario(s,100), with_planner=True, grasp_detector=_detector(w))
sim = st.create_simulator(); st.spawn_objects(sim, np.random.default_rng(100))
failed=[]
for i in range(int(sys.argv[2])):
    ctx=sim.get_context()
    if not objects_on_table(st, ctx): break
    a = attempt_pick_and_place(st, sim, POLICIES["grconvnet"], "grconvnet", 0, i, failed)
    failed = [] if a.success else failed + a.tried()
    poses = st.diagram.GetOutputPort("object_poses").Eval(sim.get_context())
    near = min(poses.items(), key=lambda kv: np.linalg.norm(kv[1].translation()[:2]-np.array(a.grasp["p_W"][:2])) if a.grasp else 0)
    print(i, a.pick_status, a.grasped, a.success, a.outcome, a.grasp, "nearest", near[0], np.round(near[1].translation(),3), flush=True)

# Replays tests/test_primitives.py::test_place_on_another_cube_raises_the_stack_by_one and prints the
# held cube relative to the tool every 0.1 s of the place: with compliant pads (or rigid pads of
# mu 1.5) the cube jumps about 3 cm along the jaw axis at release; with the rigid mu 1.0 pads 4 mm.
# Run from the repository root: python results/diagnostics/release_kick_replay.py [PAD_MODULUS_PA]
# (default 0: the RL cell's rigid pads; 2e6 gives the grasping cells' compliant pads).
import sys
sys.path.insert(0,"tests")
import numpy as np
import test_primitives as T
from drake_manip import primitives
from drake_manip.primitives import run_primitive, tool_position
from drake_manip.systems.planner import PrimitiveRequest
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
scenario = load_scenario("rl_cell")
scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = "cubes", 2, False
scenario.end_effector.pad_modulus = float(sys.argv[1]) if len(sys.argv) > 1 else 0.0
st = build_station(scenario, with_planner=True); sim = st.create_simulator()
T._place(st, sim, 0, [0.5, 0.05], yaw=0.3); T._place(st, sim, 1, [0.45, -0.12])
o = run_primitive(st, sim, "pick", [0.5, 0.05, T.CUBE], 0.3)
ctx = sim.get_mutable_context()
req = PrimitiveRequest("place", (0.45, -0.12, T.CUBE), 0.0, 9999)
st.diagram.GetInputPort("primitive_request").FixValue(ctx, req)
t0 = ctx.get_time()
while True:
    sim.AdvanceTo(ctx.get_time() + 0.1)
    r = st.diagram.GetOutputPort("primitive_result").Eval(ctx)
    p = T._p(st, sim, 0); tp = tool_position(st, ctx)
    w = st.diagram.GetOutputPort("end_effector_state").Eval(ctx)
    print(f"{ctx.get_time()-t0:.1f} cube-tool {np.round(p-tp,3)} tool {np.round(tp,3)} ee {np.round(w,3)}")
    if r.id == 9999 and r.status != "running": break

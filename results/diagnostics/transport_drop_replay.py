import sys, numpy as np
from pathlib import Path
from drake_manip.scenarios._protocol_cli import RunSettings, _scenario
from drake_manip.evaluation.grasping import POLICIES, BASKET_DROP_HEIGHT, _positions
from drake_manip.primitives import run_primitive
from drake_manip.station import build_station
seed=int(sys.argv[1])
s = RunSettings("ur5e","household",10,True,2000,10,Path("x"),None,None)
st = build_station(_scenario(s,seed), with_planner=True)
sim = st.create_simulator(); st.spawn_objects(sim, np.random.default_rng(seed))
ctx=sim.get_mutable_context()
g = POLICIES["baseline"](st, ctx)[0]
p0=_positions(st,ctx)
pick=run_primitive(st,sim,"pick",g.p_RG,g.yaw).result
p1=_positions(st,ctx)
print({sp.name:(round(sp.radius,3),round(sp.half_height,3)) for sp in st.objects})
held=[n for n in p1 if p1[n][2]-p0[n][2]>0.05]; n=held[0]; print("held",n,"z",p0[n][2],"->",p1[n][2], "gripper width", pick.gripper_width)
basket=st.scenario.workspace.basket; floor=st.scenario.workspace.table_height+basket.wall
# sample the object during place
diagram=st.diagram
from drake_manip.systems.planner import PrimitiveRequest
import drake_manip.primitives as P
req=PrimitiveRequest("place",(*basket.center_xy, floor+BASKET_DROP_HEIGHT),0.0,999)
diagram.GetInputPort("primitive_request").FixValue(ctx, req)
t0=ctx.get_time()
while True:
    sim.AdvanceTo(ctx.get_time()+0.05)
    p=_positions(st,ctx)[n]; r=diagram.GetOutputPort("primitive_result").Eval(ctx)
    ee=diagram.GetOutputPort("end_effector_state").Eval(ctx); q=diagram.GetOutputPort("arm_state").Eval(ctx)
    print(f"t={ctx.get_time()-t0:.1f} p={np.round(p,3)} ee={np.round(ee,3)} status={r.status if r.id==999 else 'running'}")
    if r.id==999 and r.status!="running": break
print("basket", basket.center_xy, basket.inner_size, "floor", floor)

import time, numpy as np
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
s = load_scenario("rl_cell"); s.objects.set="toy_blocks"; s.objects.count=10
st = build_station(s); sim = st.create_simulator(); st.spawn_objects(sim)
ctx=sim.get_context(); t=time.time(); sim.AdvanceTo(ctx.get_time()+3.0); w=time.time()-t; print("RTF", 3.0/w)

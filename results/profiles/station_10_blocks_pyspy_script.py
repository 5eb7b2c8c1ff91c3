import sys, time
sys.path.insert(0, "benchmarks")
from station import _scenario
from drake_manip.station import build_station
st = build_station(_scenario(10, "toy_blocks")); sim = st.create_simulator(); st.spawn_objects(sim)
ctx = sim.get_context(); t0 = time.perf_counter(); sim.AdvanceTo(ctx.get_time() + 8.0); print("rtf", 8.0 / (time.perf_counter() - t0))

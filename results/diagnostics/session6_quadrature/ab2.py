import os, sys, time
sys.path.insert(0, "benchmarks")
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import numpy as np
from station import _scenario, _max_object_speed
from drake_manip.station import build_station
def make(rep, count, oset):
    s = _scenario(count, oset); s.plant.contact_surface_representation = rep
    station = build_station(s); sim = station.create_simulator(); settle = station.spawn_objects(sim)
    return station, sim, settle
count = int(sys.argv[1]); secs = float(sys.argv[2]); oset = sys.argv[4] if len(sys.argv) > 4 else "toy_blocks"
cases = {r: make(r, count, oset) for r in ("triangle", "polygon")}
res = {k: [] for k in cases}
for rnd in range(int(sys.argv[3])):
    for k, (station, sim, settle) in cases.items():
        ctx = sim.get_context(); t0 = time.perf_counter()
        sim.AdvanceTo(ctx.get_time() + secs)
        res[k].append(secs / (time.perf_counter() - t0))
        print(k, "settle %.2f" % settle, "rtf %.2f" % res[k][-1], "end speed %.3g mm/s" % (1e3 * _max_object_speed(station, ctx)), flush=True)
a, b = np.median(res["triangle"]), np.median(res["polygon"])
print("median", a, b, "ratio", b / a)

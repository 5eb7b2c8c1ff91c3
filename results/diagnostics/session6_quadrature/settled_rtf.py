import os, sys, time
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import numpy as np, drake_manip
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
s = load_scenario("rl_cell"); s.objects.count = int(sys.argv[1])
if len(sys.argv) > 3: s.plant.contact_surface_representation = sys.argv[3]
station = build_station(s); sim = station.create_simulator(); station.spawn_objects(sim)
ctx = sim.get_context(); secs = float(sys.argv[2]); t0 = time.perf_counter()
sim.AdvanceTo(ctx.get_time() + secs)
pc = station.plant.GetMyContextFromRoot(ctx)
v = max(np.linalg.norm(station.plant.EvalBodySpatialVelocityInWorld(pc, station.object_body(i)).translational()) for i in range(len(station.objects)))
print(os.path.dirname(drake_manip.__file__), s.plant.contact_surface_representation, "rtf %.2f end %.3g mm/s" % (secs / (time.perf_counter() - t0), 1e3 * v))

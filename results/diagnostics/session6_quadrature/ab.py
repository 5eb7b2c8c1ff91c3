import os, sys, time
sys.path.insert(0, "/tmp/probe"); sys.path.insert(0, "benchmarks")
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import numpy as np
import vtkpatch, drake_manip.objects as objects
from station import _scenario, _max_object_speed
from drake_manip.station import build_station
orig = vtkpatch._orig
def make(use_vtk, rep, count):
    objects._geometry_xml = vtkpatch._geometry_xml if use_vtk else orig
    s = _scenario(count, "toy_blocks"); s.plant.contact_surface_representation = rep
    station = build_station(s); sim = station.create_simulator(); settle = station.spawn_objects(sim)
    return station, sim, settle
count = int(sys.argv[1]); secs = float(sys.argv[2])
cases = {"hull/triangle": make(False, "triangle", count), "vtk/polygon": make(True, "polygon", count)}
res = {k: [] for k in cases}
import vtkpatch as vp
vp.PRISM = int(os.environ.get("PRISM", "24"))
for rnd in range(int(sys.argv[3]) if len(sys.argv) > 3 else 3):
    for k, (station, sim, settle) in cases.items():
        ctx = sim.get_context(); t0 = time.perf_counter()
        sim.AdvanceTo(ctx.get_time() + secs)
        res[k].append(secs / (time.perf_counter() - t0))
        print(k, "settle %.2f" % settle, "rtf %.2f" % res[k][-1], "end speed %.3g mm/s" % (1e3 * _max_object_speed(station, ctx)), flush=True)
a, b = np.median(res["hull/triangle"]), np.median(res["vtk/polygon"])
print("median", a, b, "ratio", b / a)

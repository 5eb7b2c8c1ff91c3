import os, sys, time
sys.path.insert(0, "/tmp/probe"); sys.path.insert(0, "benchmarks")
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import numpy as np
import vtkpatch
from station import _scenario
from drake_manip.station import build_station
s = _scenario(30, "toy_blocks"); s.plant.contact_surface_representation = "polygon"
station = build_station(s); sim = station.create_simulator(); station.spawn_objects(sim)
ctx = sim.get_context(); plant = station.plant
for t in range(3):
    sim.AdvanceTo(ctx.get_time() + 2)
    pc = plant.GetMyContextFromRoot(ctx)
    v = [np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(pc, station.object_body(i)).translational()) for i in range(30)]
    i = int(np.argmax(v)); b = station.object_body(i)
    print(t, station.objects[i].name, "%.2f mm/s" % (1e3 * v[i]), plant.EvalBodyPoseInWorld(pc, b).translation())
    cr = plant.get_contact_results_output_port().Eval(pc); insp = station.scene_graph.model_inspector()
    for k in range(cr.num_hydroelastic_contacts()):
        srf = cr.hydroelastic_contact_info(k).contact_surface()
        names = [insp.GetName(g) for g in (srf.id_M(), srf.id_N())]
        fr = [plant.GetBodyFromFrameId(insp.GetFrameId(g)) for g in (srf.id_M(), srf.id_N())]
        if any(f.index() == b.index() for f in fr):
            print("   ", names, srf.num_faces(), "faces")

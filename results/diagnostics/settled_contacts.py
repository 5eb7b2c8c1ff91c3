"""The contacts of a settled 10-toy-block scene (benchmarks/station.py's scene): point pairs,
hydroelastic surfaces with their triangle counts, and point-contact fallbacks.

    python results/diagnostics/settled_contacts.py
"""
import sys, time
sys.path.insert(0, "benchmarks")
from station import _scenario
from drake_manip.station import build_station
st = build_station(_scenario(10, "toy_blocks")); sim = st.create_simulator(); st.spawn_objects(sim)
ctx = sim.get_context()
plant = st.plant; pc = plant.GetMyContextFromRoot(ctx)
qo = plant.get_geometry_query_input_port().Eval(pc)
insp = qo.inspector()
def name(g):
    return insp.GetName(g)
pairs = qo.ComputePointPairPenetration()
print("point pairs", len(pairs))
for p in pairs: print("  ", name(p.id_A), "|", name(p.id_B), round(p.depth,5))
from pydrake.geometry import HydroelasticContactRepresentation
surfs, pts = qo.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kTriangle)
print("surfaces", len(surfs), "fallback points", len(pts))
for s in surfs: print("  ", name(s.id_M()), "|", name(s.id_N()), s.num_faces())
for p in pts: print("  pt", name(p.id_A), "|", name(p.id_B))

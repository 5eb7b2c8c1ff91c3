import os
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
from pydrake.geometry import HydroelasticContactRepresentation as R
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
s = load_scenario("rl_cell"); s.objects.count = 10
st = build_station(s); sim = st.create_simulator(); st.spawn_objects(sim)
q = st.diagram.GetOutputPort("query_object").Eval(sim.get_context()); name = q.inspector().GetName
for rep in (R.kPolygon, R.kTriangle):
    surfaces, points = q.ComputeContactSurfacesWithFallback(rep)
    print(rep, sum(x.num_faces() for x in surfaces), [(name(x.id_N()).split("::")[0], x.num_faces()) for x in surfaces])

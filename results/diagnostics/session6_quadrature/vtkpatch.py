"""Prototype: compliant hulls as our own tet meshes (face-centre fans to the centroid)."""
import numpy as np
from pathlib import Path
from scipy.spatial import ConvexHull
import drake_manip.objects as objects
_orig = objects._geometry_xml

def write_vtk(obj_path: str) -> str:
    v = []
    for line in open(obj_path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
    v = np.array(v)
    hull = ConvexHull(v)
    # merge coplanar facets into polygons by their plane equation
    planes = {}
    for simplex, eq in zip(hull.simplices, hull.equations):
        key = tuple(np.round(eq, 6))
        planes.setdefault(key, set()).update(simplex.tolist())
    pts = [p for p in v]
    centroid = v[hull.vertices].mean(axis=0)
    # use the volume centroid roughly: mean of vertices is fine for a prototype
    pts.append(centroid); ci = len(pts) - 1
    tets = []
    for key, idx in planes.items():
        idx = list(idx); n = np.array(key[:3])
        c = v[idx].mean(axis=0)
        pts.append(c); fi = len(pts) - 1
        # order polygon vertices around c
        u = v[idx[0]] - c; u /= np.linalg.norm(u); w = np.cross(n, u)
        ang = [np.arctan2(np.dot(v[i] - c, w), np.dot(v[i] - c, u)) for i in idx]
        idx = [i for _, i in sorted(zip(ang, idx))]
        for k in range(len(idx)):
            a, b = idx[k], idx[(k + 1) % len(idx)]
            t = [ci, fi, a, b]
            P = np.array([pts[j] for j in t])
            if np.dot(np.cross(P[1] - P[0], P[2] - P[0]), P[3] - P[0]) < 0:
                t = [ci, fi, b, a]
            tets.append(t)
    out = str(obj_path)[:-4] + ".vtk"
    with open(out, "w") as f:
        f.write("# vtk DataFile Version 3.0\nhull\nASCII\nDATASET UNSTRUCTURED_GRID\n")
        f.write(f"POINTS {len(pts)} double\n" + "".join(f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n" for p in pts))
        f.write(f"CELLS {len(tets)} {5 * len(tets)}\n" + "".join("4 %d %d %d %d\n" % tuple(t) for t in tets))
        f.write(f"CELL_TYPES {len(tets)}\n" + "10\n" * len(tets))
    return out

def _geometry_xml(shape, collision):
    if collision and isinstance(shape, objects.Convex):
        return f"<mesh><uri>{Path(write_vtk(shape.source().path())).as_uri()}</uri></mesh>"
    return _orig(shape, collision)
objects._geometry_xml = _geometry_xml

_orig_toy = objects._toy_block_pieces
def _toy(kind):
    if kind == "cylinder" and PRISM:
        a = np.linspace(0, 2 * np.pi, PRISM, endpoint=False)
        ring = 0.0225 * np.column_stack([np.cos(a), np.sin(a)])
        return [objects._Piece(p_SV=np.vstack([np.column_stack([ring, np.full(PRISM, z)]) for z in (-0.025, 0.025)]))]
    return _orig_toy(kind)
PRISM = 24
objects._toy_block_pieces = _toy

"""Object sets for Drake scenes: toy blocks, cubes, household primitives, procedural adversarial
shapes, and the user's meshes (built by `drake_manip.mesh_objects`).

Every object is one SDFormat model holding one free body named ``BODY_NAME`` ("body"), whose
collision geometry is a set of convex pieces (Drake cylinders and spheres, or OBJ hulls with
``<drake:declare_convex/>``, boxes included) and whose visual geometry is the same pieces in one
colour. The body frame B sits at the centre of the object's axis-aligned bounding box; the centre
of mass and the inertia come from the geometry at a uniform density. Collision pieces are
compliant-hydroelastic so that resting, stacking and rolling settle; against geometry without
hydroelastic properties Drake falls back to point contact. Mesh files are written once, named by
content hash, under ``cache_dir()`` (``$DRAKE_MANIP_CACHE/objects``, default
``~/.cache/drake_manip/objects``).

Spawning helpers sample non-overlapping drop poses, advance a simulator until objects rest, and
provide an open "drop box" (walls on a prismatic z joint) that the clutter protocol drops objects
into and then lifts away.
"""

from __future__ import annotations

import colorsys
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Box, Convex, Cylinder, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import CalcSpatialInertia, RotationalInertia, SpatialInertia
from scipy.spatial import ConvexHull

from drake_manip.cache import cache_dir as project_cache_dir
from drake_manip.robots import offline_parser

OBJECT_SETS = ("toy_blocks", "cubes", "household", "adversarial")  # generated here
MESH_SET = "meshes"  # the user's meshes of a folder (drake_manip.mesh_objects)
INSTALLED_MESH_SETS = ("pybullet_objects",)  # meshes read from an installed package (drake_manip.pybullet_objects)
MESH_SETS = (MESH_SET, *INSTALLED_MESH_SETS)  # the sets drake_manip.mesh_objects builds
SET_NAMES = (*OBJECT_SETS, *MESH_SETS)
TOY_BLOCK_KINDS = (
    "triangle", "arch", "polygon_slab", "flat_slab", "cube", "pillar", "half_cylinder", "cylinder",
)
BODY_NAME = "body"
DENSITY_KG_M3 = {"toy_blocks": 650.0, "cubes": 650.0, "household": 500.0, "adversarial": 700.0, "meshes": 500.0,
                 "pybullet_objects": 500.0}

# Contact material shared by every object (and the drop box). SAP models dissipation with the
# relaxation time (for point and hydroelastic contact alike); the lagged/similar approximations
# use Hunt-Crossley dissipation. A 0.1 s relaxation time gives hydroelastic patches enough rolling
# resistance that spheres and cylinders come to rest.
MU_STATIC = 0.9
MU_DYNAMIC = 0.8
RELAXATION_TIME_S = 0.1
HUNT_CROSSLEY_DISSIPATION_S_M = 10.0
# "lagged" does not soften contact that is too stiff for the step, so the modulus is bounded by
# the lightest block (the 18 g triangle): at 5e6 Pa and an 8 ms step a falling pile of 30 blocks
# pumped energy into it until blocks flew off; at 2e6 Pa a 40 N grasp sinks under 1 mm per finger.
HYDROELASTIC_MODULUS_PA = 2e6
# A hydroelastic margin lets SAP see a contact just before it opens; without it light, flat-lying
# convex pieces (a triangle on its face) chatter at a few mm/s instead of coming to rest. It is
# not used on the random adversarial hulls: Drake 1.51 fails on some of them with any margin
# ("Cannot instantiate plane from normal ..." in contact, or "mesh field element was degenerate").
HYDROELASTIC_MARGIN_M = 1e-3

_MESH_DECIMALS = 6                # OBJ vertices are rounded to 1 µm so files are exact and hashable
_ANGULAR_LENGTH_M = 0.05          # settle(): angular speed times this length is compared to speed_tol
_DROP_BOX_LIFT_M = 2.0


@dataclass(frozen=True)
class ObjectSpec:
    """One object ready to parse: its SDFormat model text and the sizes a spawner needs."""

    name: str           # unique model name in the plant, e.g. "cube_3"
    sdf: str            # SDFormat text of one model with one free body named BODY_NAME
    mass: float         # kg
    half_height: float  # half of the vertical extent in B (B at the bounding-box centre), plus 1 mm
    radius: float       # largest horizontal distance of the geometry from B's z axis, plus 1 mm
    kind: str           # "cube", "arch", "cylinder", "box", "sphere", "adversarial", ...


@dataclass(frozen=True)
class _Piece:
    """One convex element of a body: a Drake primitive posed at X_SP, or the hull of points p_SV."""

    shape: Box | Cylinder | Sphere | None = None
    X_SP: RigidTransform = RigidTransform()
    p_SV: np.ndarray | None = None


def cache_dir() -> Path:
    """Directory for generated mesh files (the project cache's "objects" folder)."""
    return project_cache_dir("objects")


# ---------------------------------------------------------------------------------------------
# Geometry of each set, as convex pieces in an object frame S.


def _extruded(profile_xz: np.ndarray, depth: float) -> _Piece:
    """Hull piece: a convex polygon in the xz plane extruded symmetrically along y."""
    n = len(profile_xz)
    p_SV = np.zeros((2 * n, 3))
    p_SV[:n, [0, 2]] = profile_xz
    p_SV[n:, [0, 2]] = profile_xz
    p_SV[:n, 1] = -depth / 2
    p_SV[n:, 1] = depth / 2
    return _Piece(p_SV=p_SV)


def _arch_pieces(width=0.075, height=0.05, depth=0.025, hole_radius=0.0175, segments=6):
    """Arch with a polygonal semicircular opening, split into convex pieces: each leg merged with
    the first arc segment beside it, plus one trapezoid over every other arc segment."""
    angles = np.linspace(np.pi, 0.0, segments + 1)
    arc = hole_radius * np.column_stack([np.cos(angles), np.sin(angles)])  # left to right
    x0, x1 = -width / 2, width / 2
    left = np.array([[x0, 0.0], arc[0], arc[1], [arc[1, 0], height], [x0, height]])
    right = np.array([arc[-2], arc[-1], [x1, 0.0], [x1, height], [arc[-2, 0], height]])
    middle = [
        np.array([arc[k], arc[k + 1], [arc[k + 1, 0], height], [arc[k, 0], height]])
        for k in range(1, segments - 1)
    ]
    return [_extruded(p, depth) for p in [left, *middle, right]]


def _toy_block_pieces(kind: str) -> list[_Piece]:
    """Convex pieces of one toy block (about 5 cm scale, as in the dissertation)."""
    if kind == "triangle":
        side = 0.05  # equilateral, 2.5 cm thick
        profile = np.array([[-side / 2, 0.0], [side / 2, 0.0], [0.0, side * np.sqrt(3) / 2]])
        return [_extruded(profile, 0.025)]
    if kind == "arch":
        return _arch_pieces()
    if kind == "polygon_slab":  # regular hexagon, 5.2 cm across flats, 1.25 cm thick, lying flat
        a = np.linspace(0, 2 * np.pi, 6, endpoint=False)
        ring = 0.03 * np.column_stack([np.cos(a), np.sin(a)])
        return [_Piece(p_SV=np.vstack([np.column_stack([ring, np.full(6, z)]) for z in (0.0, 0.0125)]))]
    if kind == "flat_slab":
        return [_Piece(shape=Box(0.10, 0.05, 0.025))]
    if kind == "cube":
        return [_Piece(shape=Box(0.05, 0.05, 0.05))]
    if kind == "pillar":
        return [_Piece(shape=Box(0.05, 0.05, 0.10))]
    if kind == "half_cylinder":  # radius 2.5 cm, 5 cm long, flat face down
        a = np.linspace(0, np.pi, 17)
        return [_extruded(0.025 * np.column_stack([np.cos(a), np.sin(a)]), 0.05)]
    if kind == "cylinder":
        return [_Piece(shape=Cylinder(0.0225, 0.05))]
    raise ValueError(f"unknown toy block kind {kind!r}; valid kinds: {', '.join(TOY_BLOCK_KINDS)}")


def _household_pieces(rng: np.random.Generator) -> tuple[str, list[_Piece]]:
    """A random box, upright cylinder or sphere whose smallest graspable width is 2-8 cm."""
    kind = str(rng.choice(["box", "cylinder", "sphere"]))
    if kind == "box":  # lying on its largest face; widths across the top 2-10 cm
        a = rng.uniform(0.02, 0.08)
        b = rng.uniform(max(a, 0.04), 0.10)
        c = rng.uniform(b, 0.14)
        return kind, [_Piece(shape=Box(c, b, a))]
    if kind == "cylinder":
        return kind, [_Piece(shape=Cylinder(rng.uniform(0.015, 0.04), rng.uniform(0.05, 0.15)))]
    return kind, [_Piece(shape=Sphere(rng.uniform(0.02, 0.04)))]


def _adversarial_pieces(seed: int, difficulty: float) -> list[_Piece]:
    """A union of convex hulls of point clusters along a random tree skeleton, 5-9 cm across.

    Difficulty 0 gives one hull (a convex blob); towards 1 there are up to 8 hulls, more bending
    and branching, and thinner clusters, so the union grows less convex.
    """
    rng = np.random.default_rng(seed)
    d = float(np.clip(difficulty, 0.0, 1.0))
    n_hulls = 1 + int(round(7 * d))
    size = rng.uniform(0.05, 0.09)
    cluster_radius = rng.uniform(0.85, 1.15) * (0.02 - 0.012 * d)
    # Skeleton in unit steps: each hull spans one edge from a parent node to a new node.
    nodes, headings, edges = [np.zeros(3)], [rng.normal(size=3)], []
    for _ in range(n_hulls):
        parent = len(nodes) - 1 if rng.random() > 0.6 * d else int(rng.integers(len(nodes)))
        bend = (0.4 + 1.6 * d) * rng.normal(size=3)
        heading = headings[parent] / np.linalg.norm(headings[parent]) + bend
        heading /= np.linalg.norm(heading)
        nodes.append(nodes[parent] + rng.uniform(0.6, 1.2) * heading)
        headings.append(heading)
        edges.append((parent, len(nodes) - 1))
    p_SN = np.array(nodes) - np.mean(nodes, axis=0)
    p_SN *= max(size - 2 * cluster_radius, 0.2 * size) / np.ptp(p_SN, axis=0).max()
    # One cluster of points per node, shared by the hulls meeting there so they overlap.
    clusters = [
        p_SNi + cluster_radius * rng.uniform(0.75, 1.0, size=(12, 1)) * _unit_rows(rng.normal(size=(12, 3)))
        for p_SNi in p_SN
    ]
    p_SV = np.array([np.vstack([clusters[i], clusters[j]]) for i, j in edges])
    p_SV *= size / np.ptp(p_SV.reshape(-1, 3), axis=0).max()  # exact bounding size
    return [_Piece(p_SV=p) for p in p_SV]


def _unit_rows(v: np.ndarray) -> np.ndarray:
    """Rows of v scaled to unit length."""
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------------
# From pieces to an ObjectSpec: centring, mesh files, mass properties, SDFormat.


def _hull_mesh(p_V: np.ndarray) -> trimesh.Trimesh:
    """Closed, outward-oriented convex hull of points rounded to the OBJ precision."""
    return trimesh.convex.convex_hull(np.round(p_V, _MESH_DECIMALS))


def _piece_points(piece: _Piece) -> np.ndarray:
    """Points on a piece's surface, in S, dense enough to bound it to well under 1 mm."""
    if piece.p_SV is not None:
        return piece.p_SV
    if isinstance(piece.shape, Box):
        p_PV = trimesh.creation.box(extents=piece.shape.size()).vertices
    elif isinstance(piece.shape, Cylinder):
        p_PV = trimesh.creation.cylinder(
            piece.shape.radius(), piece.shape.length(), sections=128).vertices
    else:
        p_PV = piece.shape.radius() * trimesh.creation.icosphere(subdivisions=4).vertices
    return piece.X_SP.multiply(p_PV.T).T


def _write_obj(mesh: trimesh.Trimesh) -> Path:
    """Write a mesh to the cache as OBJ with flat face normals (RenderEngineVtk needs normals),
    named by its content hash and written atomically, so processes can share the cache."""
    digits = _MESH_DECIMALS
    lines = [f"v {x:.{digits}f} {y:.{digits}f} {z:.{digits}f}\n" for x, y, z in mesh.vertices]
    lines += [f"vn {x:.{digits}f} {y:.{digits}f} {z:.{digits}f}\n" for x, y, z in mesh.face_normals]
    lines += [f"f {a + 1}//{n} {b + 1}//{n} {c + 1}//{n}\n"
              for n, (a, b, c) in enumerate(mesh.faces, start=1)]
    text = "".join(lines)
    path = cache_dir() / f"{hashlib.sha256(text.encode()).hexdigest()[:24]}.obj"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def _union_inertia(hulls: list[trimesh.Trimesh], density: float, cells: int = 64) -> SpatialInertia:
    """Mass properties about Bo of a union of overlapping convex hulls, by integrating a uniform
    density over a regular grid of cell centres (no exact union without a mesh-boolean engine)."""
    lo = np.min([hull.bounds[0] for hull in hulls], axis=0)
    hi = np.max([hull.bounds[1] for hull in hulls], axis=0)
    h = (hi - lo).max() / cells
    axes = [lo[i] + h * (0.5 + np.arange(int(np.ceil((hi[i] - lo[i]) / h)))) for i in range(3)]
    inside = np.zeros([len(axis) for axis in axes], dtype=bool)
    for hull in hulls:  # test only the cells within each hull's bounding box
        box = tuple(slice(*np.searchsorted(axis, hull.bounds[:, i])) for i, axis in enumerate(axes))
        p_BQ = np.stack(np.meshgrid(*[axis[s] for axis, s in zip(axes, box)], indexing="ij"), axis=-1)
        equations = ConvexHull(hull.vertices).equations  # n·p + offset <= 0 inside
        inside[box] |= np.all(p_BQ @ equations[:, :3].T + equations[:, 3] <= 0.0, axis=-1)
    p_BQ = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)[inside]
    cell_mass = density * h**3
    mass = cell_mass * len(p_BQ)
    p_BScm = p_BQ.mean(axis=0)
    r = p_BQ - p_BScm
    I = cell_mass * (np.sum(r * r) * np.eye(3) - r.T @ r) + mass * h**2 / 6 * np.eye(3)
    I_SScm = RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return SpatialInertia.MakeFromCentralInertia(mass, p_BScm, I_SScm)


def _partition_inertia(shapes_B: list[tuple], density: float) -> SpatialInertia:
    """Mass properties about Bo of pieces that do not overlap: the sum of each piece's exact ones."""
    M_BBo_B = SpatialInertia.Zero()
    for shape, X_BP in shapes_B:
        M_PPo_P = CalcSpatialInertia(shape, density)
        M_BBo_B += M_PPo_P.ReExpress(X_BP.rotation()).Shift(-X_BP.translation())
    return M_BBo_B


def _fmt(*values) -> str:
    """Numbers as SDFormat text, 9 significant digits (adding 0.0 turns -0 into 0)."""
    return " ".join(f"{float(v) + 0.0:.9g}" for v in values)


def _pose_xml(X: RigidTransform) -> str:
    """An SDFormat <pose> (xyz, roll-pitch-yaw) for the transform X."""
    return f"<pose>{_fmt(*X.translation())} {_fmt(*RollPitchYaw(X.rotation()).vector())}</pose>"


def _geometry_xml(shape, collision: bool) -> str:
    """SDFormat <geometry> content of a primitive, or of a convex OBJ (declared convex for collision)."""
    if isinstance(shape, Box):
        return f"<box><size>{_fmt(*shape.size())}</size></box>"
    if isinstance(shape, Cylinder):
        return (f"<cylinder><radius>{_fmt(shape.radius())}</radius>"
                f"<length>{_fmt(shape.length())}</length></cylinder>")
    if isinstance(shape, Sphere):
        return f"<sphere><radius>{_fmt(shape.radius())}</radius></sphere>"
    convex = "<drake:declare_convex/>" if collision else ""
    return f"<mesh><uri>{Path(shape.source().path()).as_uri()}</uri>{convex}</mesh>"


def _proximity_xml(shape, margin: float, rigid: bool = False) -> str:
    """Friction, dissipation and compliant-hydroelastic (or, `rigid`, rigid-hydroelastic)
    properties of one collision piece."""
    if rigid:
        return ("<drake:proximity_properties><drake:rigid_hydroelastic/>"
                f"<drake:mu_dynamic>{MU_DYNAMIC}</drake:mu_dynamic><drake:mu_static>{MU_STATIC}</drake:mu_static>"
                f"<drake:hunt_crossley_dissipation>{HUNT_CROSSLEY_DISSIPATION_S_M}</drake:hunt_crossley_dissipation>"
                "</drake:proximity_properties>")
    extra = ""
    if isinstance(shape, (Cylinder, Sphere)):  # need a hydroelastic mesh size; coarse keeps SAP fast
        extra += f"<drake:mesh_resolution_hint>{_fmt(shape.radius())}</drake:mesh_resolution_hint>"
    if margin > 0:
        extra += f"<drake:hydroelastic_margin>{_fmt(margin)}</drake:hydroelastic_margin>"
    return (
        "<drake:proximity_properties>"
        "<drake:compliant_hydroelastic/>"
        f"<drake:hydroelastic_modulus>{_fmt(HYDROELASTIC_MODULUS_PA)}</drake:hydroelastic_modulus>{extra}"
        f"<drake:mu_dynamic>{MU_DYNAMIC}</drake:mu_dynamic><drake:mu_static>{MU_STATIC}</drake:mu_static>"
        f"<drake:relaxation_time>{RELAXATION_TIME_S}</drake:relaxation_time>"
        f"<drake:hunt_crossley_dissipation>{HUNT_CROSSLEY_DISSIPATION_S_M}</drake:hunt_crossley_dissipation>"
        "</drake:proximity_properties>"
    )


def _model_sdf(name: str, link: str, shapes_B: list[tuple], M_BBo_B: SpatialInertia, rgba, *,
               margin: float = HYDROELASTIC_MARGIN_M, X_MB: RigidTransform = RigidTransform(),
               extra_xml: str = "", rigid: bool = False, collision: bool = True) -> str:
    """SDFormat text of one model with one link whose pieces serve as both collision and visual
    (visual only without `collision`: a marker nothing touches)."""
    mass = M_BBo_B.get_mass()
    p_BScm = M_BBo_B.get_com()
    I = M_BBo_B.Shift(p_BScm).CalcRotationalInertia().CopyToFullMatrix3()
    elements = []
    for k, (shape, X_BP) in enumerate(shapes_B):
        pose = _pose_xml(X_BP)
        elements.append(
            (f"<collision name='collision_{k}'>{pose}<geometry>{_geometry_xml(shape, True)}</geometry>"
             f"{_proximity_xml(shape, margin, rigid)}</collision>" if collision else "")
            + f"<visual name='visual_{k}'>{pose}<geometry>{_geometry_xml(shape, False)}</geometry>"
            f"<material><diffuse>{_fmt(*rgba)}</diffuse></material></visual>"
        )
    body = "\n      ".join(elements)
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name}">
    <link name="{link}">
      {_pose_xml(X_MB)}
      <inertial>
        <pose>{_fmt(*p_BScm)} 0 0 0</pose>
        <mass>{mass:.9g}</mass>
        <inertia><ixx>{I[0, 0]:.9g}</ixx><iyy>{I[1, 1]:.9g}</iyy><izz>{I[2, 2]:.9g}</izz>
          <ixy>{I[0, 1]:.9g}</ixy><ixz>{I[0, 2]:.9g}</ixz><iyz>{I[1, 2]:.9g}</iyz></inertia>
      </inertial>
      {body}
    </link>{extra_xml}
  </model>
</sdf>
"""


def _spec(name: str, kind: str, pieces: list[_Piece], density: float, rgba, *,
          overlapping: bool = False, margin: float | None = None, rigid: bool = False,
          collision: bool = True) -> ObjectSpec:
    """Centre the pieces on their bounding box (frame B), write hull meshes, compute the mass
    properties (exact for disjoint pieces, grid-integrated for overlapping hulls), emit SDFormat.
    Boxes become 8-vertex hulls: the same solid, but Drake meshes a compliant Box finely along
    its medial axis and a hull as one tetrahedron per face triangle, so a resting box gives 40-70 %
    of the contact quadrature points (see scenario.PlantSettings) and still rests.
    `margin` None gives HYDROELASTIC_MARGIN_M, or none for overlapping (adversarial) hulls (see
    HYDROELASTIC_MARGIN_M). `rigid`: rigid-hydroelastic pieces (for fixtures that never move);
    without `collision`, visual pieces only."""
    points = np.vstack([_piece_points(p) for p in pieces])
    p_SB = (points.min(axis=0) + points.max(axis=0)) / 2
    X_BS = RigidTransform(-p_SB)
    shapes_B, hulls_B = [], []
    for piece in pieces:
        if piece.p_SV is None and not isinstance(piece.shape, Box):
            shapes_B.append((piece.shape, X_BS @ piece.X_SP))
        else:
            hull = _hull_mesh(_piece_points(piece) - p_SB)
            hulls_B.append(hull)
            shapes_B.append((Convex(str(_write_obj(hull))), RigidTransform()))
    M_BBo_B = _union_inertia(hulls_B, density) if overlapping else _partition_inertia(shapes_B, density)
    p_BV = points - p_SB
    if margin is None:
        margin = 0.0 if overlapping else HYDROELASTIC_MARGIN_M
    pad = 0.001  # makes half_height and radius conservative
    return ObjectSpec(
        name=name,
        sdf=_model_sdf(name, BODY_NAME, shapes_B, M_BBo_B, rgba, margin=margin, rigid=rigid, collision=collision),
        mass=M_BBo_B.get_mass(),
        half_height=float(np.abs(p_BV[:, 2]).max()) + pad,
        radius=float(np.linalg.norm(p_BV[:, :2], axis=1).max()) + pad,
        kind=kind,
    )


def object_color(index: int) -> tuple[float, float, float, float]:
    """Distinct, saturated colour for the index-th object (golden-ratio steps around the hue circle)."""
    r, g, b = colorsys.hsv_to_rgb((0.07 + 0.618034 * index) % 1.0, 0.75, 0.9)
    return (round(r, 4), round(g, 4), round(b, 4), 1.0)


def hull_object(name: str, kind: str, hulls: list[np.ndarray], density: float, rgba, *,
                margin: float, rigid: bool = False) -> ObjectSpec:
    """One object whose collision and visual geometry is the union of the convex hulls of the
    point sets `hulls` (overlap allowed, mass properties grid-integrated), with that hydroelastic
    margin: the pieces of a user's mesh (`drake_manip.mesh_objects`), a Ravens kit's shapes.
    `rigid`: rigid-hydroelastic, for a fixture that is locked in place."""
    return _spec(name, kind, [_Piece(p_SV=p) for p in hulls], density, rgba, overlapping=True, margin=margin,
                 rigid=rigid)


def toy_block(kind: str, name: str, rgba=None) -> ObjectSpec:
    """One toy block of the given kind (one of TOY_BLOCK_KINDS), e.g. for hand-made arrangements."""
    pieces = _toy_block_pieces(kind)
    return _spec(name, kind, pieces, DENSITY_KG_M3["toy_blocks"], rgba or object_color(TOY_BLOCK_KINDS.index(kind)))


def box_object(name: str, kind: str, boxes, rgba, density: float = DENSITY_KG_M3["cubes"], *,
               rigid: bool = False, collision: bool = True) -> ObjectSpec:
    """One object made of boxes, each (size xyz, centre p_SP) in the object's frame S (boxes
    side by side, not overlapping): a block, an L-shaped block, a kit's fixture walls, a zone.
    `rigid`: rigid-hydroelastic, for a fixture that is locked in place (cheaper contact); without
    `collision`, seen but never touched (a goal zone drawn on the table)."""
    pieces = [_Piece(shape=Box(*size), X_SP=RigidTransform(np.asarray(p_SP, float))) for size, p_SP in boxes]
    return _spec(name, kind, pieces, density, rgba, rigid=rigid, collision=collision)


def make_objects(object_set: str, count: int, rng: np.random.Generator, *,
                 difficulty: float = 0.5, meshes=None) -> list[ObjectSpec]:
    """Build `count` objects of one set, named "<kind>_<i>", with distinct colours.

    toy_blocks cycles through a random permutation of TOY_BLOCK_KINDS (so every kind appears once
    per 8 objects); adversarial draws one shape seed per object from `rng` and uses `difficulty`;
    the MESH_SETS need `meshes`, a `mesh_objects.MeshFolder`, and cycle through its usable meshes.
    """
    if object_set not in SET_NAMES:
        raise ValueError(f"unknown object set {object_set!r}; valid sets: {', '.join(SET_NAMES)}")
    if count <= 0:
        raise ValueError(f"count must be positive, got {count}")
    if object_set in MESH_SETS:
        if meshes is None:
            raise ValueError(f"the {object_set} object set needs meshes=MeshFolder(folder, ...)")
        return meshes.objects(count, rng)
    density = DENSITY_KG_M3[object_set]
    order = rng.permutation(len(TOY_BLOCK_KINDS)) if object_set == "toy_blocks" else None
    specs = []
    for i in range(count):
        overlapping = False
        if object_set == "toy_blocks":
            kind = TOY_BLOCK_KINDS[order[i % len(order)]]
            pieces = _toy_block_pieces(kind)
        elif object_set == "cubes":
            kind, pieces = "cube", _toy_block_pieces("cube")
        elif object_set == "household":
            kind, pieces = _household_pieces(rng)
        else:
            kind, overlapping = "adversarial", True
            pieces = _adversarial_pieces(int(rng.integers(2**32)), difficulty)
        specs.append(_spec(f"{kind}_{i}", kind, pieces, density, object_color(i), overlapping=overlapping))
    return specs


# ---------------------------------------------------------------------------------------------
# Plant helpers: parsing, spawning, settling, the drop box.


def add_objects(plant, specs: list[ObjectSpec]) -> list:
    """Parse each spec into `plant` (before Finalize); returns their ModelInstanceIndex values."""
    parser = offline_parser(plant)
    return [parser.AddModelsFromString(spec.sdf, "sdf")[0] for spec in specs]


def object_body(plant, instance):
    """The free body of an object model instance."""
    return plant.GetBodyByName(BODY_NAME, instance)


def sample_drop_poses(specs: list[ObjectSpec], region_min_xy, region_max_xy, z_surface: float,
                      rng: np.random.Generator, *, layers: bool = True, random_tilt: bool = False,
                      gap: float = 0.005, candidates: int = 30) -> list[RigidTransform]:
    """Random drop poses X_WO (one per spec) above a rectangle of a surface, never overlapping.

    Each object gets a random yaw (a uniformly random rotation when `random_tilt`) and, of
    `candidates` random xy that keep its footprint (bounding circle) inside the rectangle, the
    one where it can sit lowest: `gap` above the surface or above the highest earlier object
    whose footprint it overlaps. So the surface fills first, then layers form. Without `layers`,
    a ValueError says when no candidate is free on the surface itself.
    """
    lo, hi = np.asarray(region_min_xy, float), np.asarray(region_max_xy, float)
    placed = []  # (p_WO_xy, footprint radius, top z) of every earlier object
    poses = []
    for spec in specs:
        if random_tilt:
            q = rng.normal(size=4)
            R_WO = RotationMatrix(Quaternion(q / np.linalg.norm(q)))
            half_z = radius = float(np.hypot(spec.half_height, spec.radius))
        else:
            R_WO = RotationMatrix.MakeZRotation(rng.uniform(-np.pi, np.pi))
            half_z, radius = spec.half_height, spec.radius
        xy_lo = np.minimum(lo + radius, (lo + hi) / 2)
        xy_hi = np.maximum(hi - radius, (lo + hi) / 2)
        p_xy = rng.uniform(xy_lo, xy_hi, size=(candidates, 2))
        z_bottom = np.full(candidates, z_surface + gap)
        for q_xy, r, top in placed:
            overlaps = np.linalg.norm(p_xy - q_xy, axis=1) < r + radius
            z_bottom[overlaps] = np.maximum(z_bottom[overlaps], top + gap)
        best = int(np.argmin(z_bottom))
        if not layers and z_bottom[best] > z_surface + gap:
            raise ValueError(f"cannot fit {len(specs)} objects side by side in the region; use layers=True")
        poses.append(RigidTransform(R_WO, [*p_xy[best], z_bottom[best] + half_z]))
        placed.append((p_xy[best], radius, z_bottom[best] + 2 * half_z))
    return poses


PERTURB_STREAM = 7919  # second word of a perturbation's seed [scene seed, PERTURB_STREAM]: apart from the scene's draws


def perturbation_rng(seed: int) -> np.random.Generator:
    """The generator of the perturbation of the scene drawn with `seed`."""
    return np.random.default_rng([seed, PERTURB_STREAM])


def perturbed(poses: list[RigidTransform], size: float, rng: np.random.Generator) -> list[RigidTransform]:
    """Each pose moved by uniform draws in [-size, size]: per coordinate (m), and per roll, pitch and
    yaw angle (rad) of a rotation applied in the object's frame."""
    out = []
    for X in poses:
        dp, drpy = rng.uniform(-size, size, 3), rng.uniform(-size, size, 3)
        out.append(RigidTransform(X.rotation().multiply(RotationMatrix(RollPitchYaw(drpy))), X.translation() + dp))
    return out


# Objects taken out of the scene go to a row of parking spots far outside the cell and the camera
# view, locked there (zero velocity, no gravity integration, no contacts): spot i for object i.
p_WPark0 = np.array([0.0, 5.0, 0.0])
PARK_SPACING = 0.3


def park(plant, plant_context, body, slot: int) -> None:
    """Take a free body out of the scene: to parking spot `slot`, at rest, locked."""
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(p_WPark0 + [0.0, slot * PARK_SPACING, 0.0]))
    plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
    body.Lock(plant_context)


def settle(simulator, plant, instances, *, max_time: float = 3.0, speed_tol: float = 0.01,
           z_floor: float = -0.05, check_period: float = 0.05, table_xy=None, between=None) -> float:
    """Advance `simulator` until every listed object rests, or for `max_time` of sim time.

    An object rests when its origin's speed and its angular speed times 5 cm are both below
    `speed_tol` (m/s), checked every `check_period`. Returns the sim time advanced (equal to
    `max_time` when the objects did not come to rest). An object whose origin fell below
    `z_floor` outside `table_xy` (the table top's (min xy, max xy)) rolled off the table: it is
    parked (`park`, spot = its index) and out of play. Raises RuntimeError if a pose or velocity is
    not finite or an object fell below `z_floor` anywhere else (through the surface).
    `between(context)` is called after every advance (the station's sleeping).
    """
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    bodies = [object_body(plant, instance) for instance in instances]
    t_start = context.get_time()
    t_end = t_start + max_time
    while True:
        t = min(context.get_time() + check_period, t_end)
        simulator.AdvanceTo(t)
        if between is not None:
            between(context)
        resting = True
        for i, body in enumerate(bodies):
            if body.is_locked(plant_context):
                continue
            p_WB = plant.EvalBodyPoseInWorld(plant_context, body).translation()
            V_WB = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            if not (np.all(np.isfinite(p_WB)) and np.all(np.isfinite(V_WB.get_coeffs()))):
                raise RuntimeError(f"object {body.scoped_name()} has a non-finite state at t={t:.3f} s")
            if p_WB[2] < z_floor:
                if table_xy is not None and not np.all((p_WB[:2] >= table_xy[0]) & (p_WB[:2] <= table_xy[1])):
                    park(plant, plant_context, body, i)
                    continue
                raise RuntimeError(f"object {body.scoped_name()} fell below z_floor={z_floor} m: "
                                   f"p_WB={np.round(p_WB, 3)} at t={t:.3f} s")
            speed = max(np.linalg.norm(V_WB.translational()),
                        _ANGULAR_LENGTH_M * np.linalg.norm(V_WB.rotational()))
            resting = resting and speed < speed_tol
        if resting or t >= t_end:
            return t - t_start


def drop_box_sdf(inner_size_xy, height: float, wall: float = 0.01, *, p_WB=(0.0, 0.0, 0.0),
                 name: str = "drop_box") -> str:
    """An open box (four walls, no floor) whose body "box" rides a prismatic joint "lift" along
    world z, with its bottom centre at p_WB when the joint is at 0 (its lower limit).

    Call hold_drop_box() on a new context so the box stays put while objects fall in, and
    remove_drop_box() between simulator advances to lift it out of the way.
    """
    sx, sy = inner_size_xy
    walls = [  # (size, centre in B)
        (Box(sx + 2 * wall, wall, height), (0.0, (sy + wall) / 2, height / 2)),
        (Box(sx + 2 * wall, wall, height), (0.0, -(sy + wall) / 2, height / 2)),
        (Box(wall, sy, height), ((sx + wall) / 2, 0.0, height / 2)),
        (Box(wall, sy, height), (-(sx + wall) / 2, 0.0, height / 2)),
    ]
    shapes_B = [(shape, RigidTransform(p_BP)) for shape, p_BP in walls]
    joint = f"""
    <joint name="lift" type="prismatic">
      <parent>world</parent><child>box</child>
      <axis><xyz>0 0 1</xyz><limit><lower>0</lower></limit></axis>
    </joint>"""
    M_BBo_B = _partition_inertia(shapes_B, DENSITY_KG_M3["toy_blocks"])
    return _model_sdf(name, "box", shapes_B, M_BBo_B, (0.6, 0.6, 0.65, 1.0),
                      X_MB=RigidTransform(np.asarray(p_WB, float)), extra_xml=joint)


def _lock_drop_box(plant, plant_context, instance, z: float) -> None:
    """Set the drop box's lift joint to z at rest and lock it (locked joints have zero velocity)."""
    joint = plant.GetJointByName("lift", instance)
    joint.set_translation(plant_context, z)
    joint.set_translation_rate(plant_context, 0.0)
    joint.Lock(plant_context)


def hold_drop_box(plant, plant_context, instance) -> None:
    """Put the drop box at its drop position and lock it, so falling objects cannot move it."""
    _lock_drop_box(plant, plant_context, instance, 0.0)


def remove_drop_box(plant, plant_context, instance, lift: float = _DROP_BOX_LIFT_M) -> None:
    """Lift the drop box `lift` metres up (out of the scene) and lock it there; call between
    simulator advances, after the dropped objects have settled."""
    _lock_drop_box(plant, plant_context, instance, lift)

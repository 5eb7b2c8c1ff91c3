"""Object sets read from a folder of the user's meshes (OBJ, STL, PLY, DAE, GLB/glTF via trimesh).

Each mesh is checked up front: it must load, be watertight (or be made so by trimesh's repairs),
lie between MIN_SIZE_M and MAX_SIZE_M across, and be narrower horizontally than the gripper's
stroke; a mesh that fails raises MeshObjectError naming the file. A convex mesh is one piece; any
other is decomposed into convex pieces by CoACD. Every piece is simplified (vertices merged on a
grid until at most MAX_HULL_VERTICES remain), since Drake's hydroelastic contact fails on fine
hulls (a 4098-vertex capsule hull with the 1 mm margin: "A mesh field element was degenerate").
Two copies of the object are then dropped on a table for CHECK_TIME_S, with the 1 mm margin and,
if that fails, without it; a mesh that fails both ways is skipped with a MeshSkippedWarning
naming the file. Decompositions and check verdicts are cached under the project cache's
"meshes" folder by content hash, so every run after the first reads them back.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import json
import os
import re
import warnings
from pathlib import Path

import numpy as np
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial import ConvexHull

from drake_manip import assets, pybullet_objects
from drake_manip.cache import cache_dir
from drake_manip.cell import plant_config
from drake_manip.objects import (
    DENSITY_KG_M3, HYDROELASTIC_MARGIN_M, MESH_SET, ObjectSpec, object_color, add_objects, hull_object, object_body,
)
from drake_manip.mesh_errors import MeshObjectError
from drake_manip.robots import offline_parser
from drake_manip.scenario import PlantSettings, Scenario

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".dae", ".glb", ".gltf")
MIN_SIZE_M = 0.005        # smallest extent: thinner pieces make degenerate hydroelastic meshes
MAX_SIZE_M = 0.3          # largest extent: the workspace is a 0.45 m square
MAX_HULL_VERTICES = 32    # per convex piece, after simplification
HULL_GRID_M = 0.001       # first grid step of the simplification (vertices closer than it merge)
COACD_THRESHOLD = 0.08    # CoACD's concavity threshold: coarse, graspable pieces
COACD_MAX_HULLS = 16
CHECK_TIME_S = 0.4        # simulated time of the contact check (a copy falls onto the other by 0.15 s)
_CACHE_VERSION = f"1-{MAX_HULL_VERTICES}-{HULL_GRID_M}-{COACD_THRESHOLD}-{COACD_MAX_HULLS}"


class MeshSkippedWarning(UserWarning):
    """A mesh that still fails in Drake's contact after simplification: left out of the set."""


@dc.dataclass(frozen=True)
class MeshFolder:
    """Where the meshes are and how to turn them into objects.

    `scale` multiplies the file's coordinates (0.001 for millimetres); `stroke` (m) is the gripper
    opening a mesh's narrowest horizontal width must stay under (None: no parallel gripper);
    `plant` the plant settings the contact check uses (the cell's)."""

    folder: Path
    scale: float = 1.0
    density: float = DENSITY_KG_M3["meshes"]
    stroke: float | None = None
    plant: PlantSettings = dc.field(default_factory=PlantSettings)

    @classmethod
    def of_scenario(cls, scenario: Scenario) -> MeshFolder:
        """The mesh folder of a scenario whose objects.set is one of MESH_SETS ("meshes": its
        meshes_dir; an installed set: the folder its module writes), checked against its gripper."""
        cfg, ee = scenario.objects, scenario.end_effector
        if cfg.set == MESH_SET:
            folder = Path(cfg.meshes_dir)
        else:
            folder = pybullet_objects.folder()
        density = cfg.density if cfg.density is not None else DENSITY_KG_M3[cfg.set]
        return cls(folder, cfg.scale, density, ee.stroke if ee.type == "parallel_gripper" else None, scenario.plant)

    def objects(self, count: int, rng: np.random.Generator) -> list[ObjectSpec]:
        """:func:`mesh_objects` of this folder: what `objects.make_objects` returns for the meshes set
        (it calls this method rather than importing this module, which imports it)."""
        return mesh_objects(self, count, rng)


@dc.dataclass(frozen=True)
class MeshObject:
    """One usable mesh: its convex pieces (points in the file's frame, scaled to metres) and the
    hydroelastic margin it passed the contact check with."""

    path: Path
    hulls: list[np.ndarray]
    margin: float


def mesh_files(folder: Path) -> list[Path]:
    """The mesh files directly in `folder`, sorted by name; MeshObjectError when there are none."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MeshObjectError(f"{folder}: mesh folder not found")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise MeshObjectError(f"{folder}: no mesh files ({', '.join(MESH_SUFFIXES)}) in the folder")
    return files


def load_mesh(path: Path, scale: float = 1.0) -> trimesh.Trimesh:
    """The mesh of a file, scaled, merged into one body and made watertight with outward faces
    (trimesh's repairs); MeshObjectError naming the file when that is not possible."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises anything from ValueError to KeyError on a broken file
        raise MeshObjectError(f"{path}: cannot read it as a mesh ({type(e).__name__}: {e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshObjectError(f"{path}: holds no triangles")
    mesh.apply_scale(scale)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces() & mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise MeshObjectError(f"{path}: not watertight ({open_edges} open edges after filling the small "
                              "holes); close the surface so that the mesh bounds a solid")
    trimesh.repair.fix_normals(mesh)
    if not mesh.volume > 0:
        raise MeshObjectError(f"{path}: encloses no volume ({mesh.volume:.3g} m^3)")
    return mesh


def check_size(mesh: trimesh.Trimesh, path: Path, stroke: float | None) -> None:
    """MeshObjectError unless the mesh is MIN_SIZE_M to MAX_SIZE_M across and, with a gripper
    `stroke`, narrower than it in some horizontal direction (as it lies: objects drop upright)."""
    extents = mesh.extents
    hint = " (if the file is in millimetres, set objects.scale: 0.001 or --objects-scale 0.001)"
    if extents.max() > MAX_SIZE_M:
        raise MeshObjectError(f"{path}: {extents.max():.3g} m across; objects must be at most {MAX_SIZE_M} m"
                              + (hint if extents.max() > 10 else ""))
    if extents.min() < MIN_SIZE_M:
        raise MeshObjectError(f"{path}: {extents.min():.3g} m thin; objects must be at least {MIN_SIZE_M} m "
                              "thick in every direction")
    if stroke is not None and (width := horizontal_width(mesh.vertices)) >= stroke:
        raise MeshObjectError(f"{path}: {width:.3g} m wide at its narrowest horizontally, not under the "
                              f"gripper's {stroke:.3g} m stroke: the fingers could not close on it")


def horizontal_width(points: np.ndarray) -> float:
    """The smallest width of the points' xy projection over all directions (rotating calipers)."""
    hull = ConvexHull(points[:, :2])
    xy = points[hull.vertices, :2]
    return float(min((-(xy @ eq[:2] + eq[2])).max() for eq in hull.equations))


def simplified_hull(points: np.ndarray, max_vertices: int = MAX_HULL_VERTICES) -> np.ndarray:
    """Vertices of the convex hull of `points` after merging vertices that share a grid cell
    (HULL_GRID_M, growing by half until at most `max_vertices` remain): no sliver faces, few
    vertices. A merge that would flatten the hull is not taken."""
    vertices = trimesh.convex.convex_hull(points).vertices
    step = HULL_GRID_M
    while True:
        _, cell = np.unique(np.floor(vertices / step), axis=0, return_inverse=True)
        merged = np.zeros((cell.max() + 1, 3))
        np.add.at(merged, cell.ravel(), vertices)
        merged /= np.bincount(cell.ravel())[:, None]
        if len(merged) < 4 or np.linalg.matrix_rank(merged - merged.mean(axis=0), tol=1e-4) < 3:
            return vertices
        vertices = trimesh.convex.convex_hull(merged).vertices
        if len(vertices) <= max_vertices:
            return vertices
        step *= 1.5


def convex_pieces(mesh: trimesh.Trimesh, path: Path) -> list[np.ndarray]:
    """Simplified convex pieces of a watertight mesh: its hull if it is convex, else CoACD's."""
    if mesh.is_convex:
        return [simplified_hull(mesh.vertices)]
    try:
        import coacd
    except ImportError:
        raise MeshObjectError(f"{path}: is not convex, and decomposing it needs CoACD: "
                              "pip install 'drake-manip[meshes]'") from None

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=COACD_THRESHOLD,
                            max_convex_hull=COACD_MAX_HULLS, max_ch_vertex=4 * MAX_HULL_VERTICES, seed=0)
    return [simplified_hull(np.asarray(v)) for v, _ in parts if len(v) >= 4]


def contact_failure(hulls: list[np.ndarray], density: float, margin: float, plant: PlantSettings) -> str | None:
    """Drop two copies of the object on a table for CHECK_TIME_S (one onto the other, tilted):
    Drake's error message if parsing or simulating them fails, else None."""
    specs = [hull_object(f"check_{i}", "check", hulls, density, object_color(i), margin=margin) for i in range(2)]
    try:
        builder = DiagramBuilder()
        mbp, _ = AddMultibodyPlant(plant_config(plant), builder)
        (table,) = offline_parser(mbp).AddModelsFromString(assets.render("table.sdf", size_x=1.0, size_y=1.0), "sdf")
        mbp.WeldFrames(mbp.world_frame(), mbp.GetFrameByName("top", table))
        instances = add_objects(mbp, specs)
        mbp.Finalize()
        simulator = Simulator(builder.Build())
        context = mbp.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        bound = float(np.hypot(specs[0].half_height, specs[0].radius))  # bounding sphere about B
        poses = [RigidTransform(RollPitchYaw(0.2, 0.1, 0.0), [0.0, 0.0, bound + 0.002]),
                 RigidTransform(RollPitchYaw(1.0, 0.5, 0.3), [0.3 * specs[0].radius, 0.0, 3 * bound + 0.004])]
        for instance, X_WB in zip(instances, poses):
            mbp.SetFreeBodyPose(context, object_body(mbp, instance), X_WB)
        simulator.AdvanceTo(CHECK_TIME_S)
        if not np.all(np.isfinite(mbp.GetPositionsAndVelocities(context))):
            return f"non-finite state after {CHECK_TIME_S} s"
    except RuntimeError as e:
        return str(e)
    return None


def _cached(kind: str, key: str, compute, save, load):
    """`load(path)` of the cache file for `key`, or `compute()` saved there atomically first."""
    path = cache_dir("meshes") / f"{hashlib.sha256(key.encode()).hexdigest()[:24]}.{kind}"
    if path.exists():
        return load(path)
    value = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.{kind}")
    save(tmp, value)
    os.replace(tmp, path)
    return value


def prepare(path: Path, meshes: MeshFolder) -> MeshObject | None:
    """A mesh file checked, decomposed and contact-checked (cached by content); None with a
    MeshSkippedWarning when it fails in contact with and without the margin."""
    path = Path(path)
    content = hashlib.sha256(path.read_bytes()).hexdigest()
    mesh = load_mesh(path, meshes.scale)
    check_size(mesh, path, meshes.stroke)
    hulls = _cached(
        "npz", f"{_CACHE_VERSION} {content} {meshes.scale!r}", lambda: convex_pieces(mesh, path),
        lambda p, h: np.savez(p, points=np.vstack(h), sizes=[len(v) for v in h]),
        lambda p: np.split((d := np.load(p))["points"], np.cumsum(d["sizes"])[:-1]))
    if not hulls:
        raise MeshObjectError(f"{path}: the convex decomposition gave no solid piece")

    def check() -> dict:
        errors = []
        for margin in (HYDROELASTIC_MARGIN_M, 0.0):
            error = contact_failure(hulls, meshes.density, margin, meshes.plant)
            if error is None:
                return {"margin": margin, "errors": errors}
            errors.append(f"margin {margin} m: {error}")
        return {"margin": None, "errors": errors}

    key = f"{_CACHE_VERSION} {hashlib.sha256(np.vstack(hulls).tobytes()).hexdigest()} {meshes.density!r} " \
          f"{dc.asdict(meshes.plant)} {CHECK_TIME_S}"
    verdict = _cached("json", key, check, lambda p, v: p.write_text(json.dumps(v)),
                      lambda p: json.loads(p.read_text()))
    if verdict["margin"] is None:
        warnings.warn(f"{path}: skipped, it fails in Drake's contact even after simplification "
                      f"({'; '.join(verdict['errors'])})", MeshSkippedWarning, stacklevel=2)
        return None
    return MeshObject(path, hulls, verdict["margin"])


def prepare_folder(meshes: MeshFolder) -> list[MeshObject]:
    """Every usable mesh of the folder (see `prepare`); MeshObjectError when none is left."""
    files = mesh_files(meshes.folder)
    usable = [m for m in (prepare(p, meshes) for p in files) if m is not None]
    if not usable:
        raise MeshObjectError(f"{meshes.folder}: none of its {len(files)} meshes simulates in Drake's contact")
    return usable


def mesh_objects(meshes: MeshFolder, count: int, rng: np.random.Generator) -> list[ObjectSpec]:
    """`count` objects cycling through a random permutation of the folder's usable meshes, named
    "<file stem>_<i>", with the folder's density and distinct colours."""
    usable = prepare_folder(meshes)
    order = rng.permutation(len(usable))
    specs = []
    for i in range(count):
        m = usable[order[i % len(order)]]
        stem = re.sub(r"\W", "_", m.path.stem)
        specs.append(hull_object(f"{stem}_{i}", stem, m.hulls, meshes.density, object_color(i), margin=m.margin))
    return specs

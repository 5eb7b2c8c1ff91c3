"""Object sets from a folder of meshes: checks that name the bad file, CoACD pieces of a concave
mesh, a finely meshed convex capsule that must not crash, a mesh failing in contact skipped with
a warning, the scenario fields, and the objects spawned in a real station and by the isolated
protocol's --objects-dir, and a RoManNet task env on them."""

import json

import numpy as np
import pytest
import trimesh

from drake_manip import mesh_objects
from drake_manip.mesh_objects import (
    MAX_HULL_VERTICES, MeshFolder, MeshObjectError, MeshSkippedWarning, contact_failure, prepare_folder,
    simplified_hull,
)
from drake_manip.objects import HYDROELASTIC_MARGIN_M, make_objects
from drake_manip.scenario import PlantSettings, ScenarioError, load_scenario, parse_scenario


def fine_capsule() -> trimesh.Trimesh:
    """A convex capsule of 4098 vertices: its raw hull fails in Drake with the 1 mm margin."""
    return trimesh.creation.capsule(height=0.06, radius=0.02, count=[64, 64])


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A fresh project cache for the module (decompositions and contact checks are cached)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("DRAKE_MANIP_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def folder(tmp_path_factory, cache):
    """A box (OBJ), a ring (PLY, concave) and the fine capsule (STL)."""
    root = tmp_path_factory.mktemp("meshes")
    trimesh.creation.box([0.04, 0.03, 0.05]).export(root / "box.obj")
    trimesh.creation.annulus(0.015, 0.03, 0.03).export(root / "ring.ply")
    fine_capsule().export(root / "capsule.stl")
    (root / "notes.txt").write_text("not a mesh, ignored")
    return root


def test_pieces_convex_meshes_are_one_concave_ones_several_all_simplified(folder):
    usable = {m.path.name: m for m in prepare_folder(MeshFolder(folder, stroke=0.11))}
    assert sorted(usable) == ["box.obj", "capsule.stl", "ring.ply"]
    assert len(usable["box.obj"].hulls) == len(usable["capsule.stl"].hulls) == 1
    assert len(usable["ring.ply"].hulls) >= 4  # a ring needs pieces around its hole
    assert all(len(h) <= MAX_HULL_VERTICES for m in usable.values() for h in m.hulls)
    assert all(m.margin == HYDROELASTIC_MARGIN_M for m in usable.values())
    assert len(usable["box.obj"].hulls[0]) == 8
    specs = make_objects("meshes", 4, np.random.default_rng(0), meshes=MeshFolder(folder, density=1000.0))
    assert sorted(s.kind for s in specs[:3]) == ["box", "capsule", "ring"] and len({s.name for s in specs}) == 4
    box = next(s for s in specs if s.kind == "box")
    assert box.mass == pytest.approx(0.04 * 0.03 * 0.05 * 1000.0, rel=0.02)


def test_a_hull_failing_with_the_margin_is_caught_and_passes_without_it(cache):
    # The simplified hull of the fine capsule's float64 vertices (those of the STL, float32, pass
    # with the margin) fails with the issue's error; the raw 4098-vertex hull fails too ("A mesh
    # field element was degenerate"), after 45 s of meshing, so it is not tried here.
    simplified = simplified_hull(fine_capsule().vertices)
    assert len(simplified) <= MAX_HULL_VERTICES
    error = contact_failure([simplified], 500.0, HYDROELASTIC_MARGIN_M, PlantSettings())
    assert error is not None and "Cannot instantiate plane from normal" in error
    assert contact_failure([simplified], 500.0, 0.0, PlantSettings()) is None


def test_bad_meshes_raise_errors_naming_the_file(tmp_path, cache):
    cylinder = trimesh.creation.cylinder(0.02, 0.05, sections=16)
    sides = np.abs(cylinder.face_normals[:, 2]) < 0.5
    trimesh.Trimesh(cylinder.vertices, cylinder.faces[sides]).export(tmp_path / "open_tube.stl")
    with pytest.raises(MeshObjectError, match=r"open_tube\.stl: not watertight \(32 open edges"):
        prepare_folder(MeshFolder(tmp_path))
    (tmp_path / "open_tube.stl").unlink()
    trimesh.creation.box([0.2, 0.15, 0.05]).export(tmp_path / "tray.obj")
    with pytest.raises(MeshObjectError, match=r"tray\.obj: 0\.15 m wide .* gripper's 0\.11 m stroke"):
        prepare_folder(MeshFolder(tmp_path, stroke=0.11))
    with pytest.raises(MeshObjectError, match=r"tray\.obj: 200 m across.*objects\.scale: 0\.001"):
        prepare_folder(MeshFolder(tmp_path, scale=1000.0))
    (tmp_path / "tray.obj").unlink()
    (tmp_path / "broken.stl").write_bytes(b"solid x\nfacet normal nonsense\n")
    with pytest.raises(MeshObjectError, match=r"broken\.stl: (cannot read|holds no triangles)"):
        prepare_folder(MeshFolder(tmp_path))
    (tmp_path / "broken.stl").unlink()
    with pytest.raises(MeshObjectError, match="no mesh files"):
        prepare_folder(MeshFolder(tmp_path))
    with pytest.raises(MeshObjectError, match="nowhere: mesh folder not found"):
        prepare_folder(MeshFolder(tmp_path / "nowhere"))


def test_a_mesh_failing_in_contact_is_skipped_with_a_warning(folder, tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_MANIP_CACHE", str(tmp_path))  # no cached verdicts
    failing = {8}  # the box (its one hull has 8 vertices) fails with any margin, the others only with 1 mm
    monkeypatch.setattr(mesh_objects, "contact_failure", lambda hulls, density, margin, plant: (
        "Cannot instantiate plane from normal (test)" if margin > 0 or len(hulls[0]) in failing else None))
    with pytest.warns(MeshSkippedWarning, match=r"box\.obj: skipped.*margin 0\.001 m: Cannot instantiate.*margin 0"):
        usable = prepare_folder(MeshFolder(folder))
    assert sorted(m.path.name for m in usable) == ["capsule.stl", "ring.ply"]
    assert [m.margin for m in usable] == [0.0, 0.0]  # the fallback
    monkeypatch.setenv("DRAKE_MANIP_CACHE", str(tmp_path / "again"))
    failing.update(range(100))
    with pytest.warns(MeshSkippedWarning), pytest.raises(MeshObjectError, match="none of its 3 meshes simulates"):
        prepare_folder(MeshFolder(folder))


def test_scenario_fields_of_the_mesh_set_are_checked(folder):
    ok = parse_scenario(f"objects: {{set: meshes, meshes_dir: {folder}, scale: 0.5, density: 800}}")
    assert ok.objects.meshes_dir == str(folder) and ok.objects.scale == 0.5 and ok.objects.density == 800
    for text, field in [("objects: {set: meshes}", "objects.meshes_dir"),
                        (f"objects: {{set: cubes, meshes_dir: {folder}}}", "objects.meshes_dir"),
                        ("objects: {set: meshes, meshes_dir: /no/such/folder}", "objects.meshes_dir"),
                        (f"objects: {{set: meshes, meshes_dir: {folder}, scale: 0}}", "objects.scale"),
                        (f"objects: {{set: meshes, meshes_dir: {folder}, density: -1}}", "objects.density")]:
        with pytest.raises(ScenarioError, match=f"field '{field}'"):
            parse_scenario(text, "user.yaml")


def test_mesh_objects_spawn_and_rest_in_the_grasping_cell(folder):
    from drake_manip.station import build_station

    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.meshes_dir, scenario.objects.count = "meshes", str(folder), 3
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(1))
    context = station.plant.GetMyContextFromRoot(simulator.get_context())
    z = [station.plant.EvalBodyPoseInWorld(context, station.object_body(i)).translation()[2] for i in range(3)]
    assert sorted(s.kind for s in station.objects) == ["box", "capsule", "ring"]
    assert all(0.0 < zi < 0.08 for zi in z)  # on the table, not below it or still falling


def test_isolated_protocol_takes_an_objects_folder(folder, tmp_path):
    from drake_manip.scenarios import isolated

    bad = tmp_path / "bad"
    bad.mkdir()
    trimesh.creation.box([0.2, 0.15, 0.05]).export(bad / "tray.obj")
    with pytest.raises(SystemExit, match=r"tray\.obj: 0\.15 m wide"):
        isolated.main(["--policy", "baseline", "--runs", "1", "--objects-dir", str(bad), "--out", str(tmp_path / "o")])
    results = isolated.main(["--policy", "baseline", "--runs", "1", "--objects-dir", str(folder),
                             "--out", str(tmp_path / "run")])
    assert results["object_set"] == "meshes" and results["objects_dir"] == str(folder.resolve())
    assert len(results["attempts"]) == 1
    assert json.loads((tmp_path / "run" / "results.json").read_text())["objects_scale"] == 1.0


def test_romannet_clutter_env_takes_an_objects_folder(folder):
    from drake_manip.rl.config import TrainConfig
    from drake_manip.rl.task_envs import make_task_env

    env = make_task_env("clutter", num_objects=2, objects_dir=str(folder))
    assert env.station.scenario.objects.set == "meshes"
    assert {s.kind for s in env.station.objects} <= {"box", "capsule", "ring"}
    with pytest.raises(ValueError, match="objects_dir is a clutter or suction setting"):
        TrainConfig(task="stacking", objects_dir=str(folder))

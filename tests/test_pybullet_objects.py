"""The pybullet_objects set: every object of the table passes the mesh checks at its real size
under every preset's gripper stroke, the set name works in a scenario file, a station, the
isolated protocol and a RoManNet task env, the whole set settles in the grasping cell, and a
missing pybullet names the extra to install."""

import importlib.util
import sys

import numpy as np
import pytest

from drake_manip import pybullet_objects
from drake_manip.mesh_objects import MeshObjectError, check_size, load_mesh
from drake_manip.scenario import ScenarioError, load_scenario, parse_scenario, preset_names

needs_pybullet = pytest.mark.skipif(importlib.util.find_spec("pybullet_data") is None,
                                    reason="pip install 'drake-manip[pybullet]'")


@pytest.fixture
def domino_only(tmp_path_factory, monkeypatch):
    """The set cut to its one convex object, in a fresh cache: the wiring, without minutes of CoACD."""
    monkeypatch.setenv("DRAKE_MANIP_CACHE", str(tmp_path_factory.mktemp("cache")))
    monkeypatch.setattr(pybullet_objects, "OBJECTS", {"domino": pybullet_objects.OBJECTS["domino"]})


def smallest_stroke() -> float:
    """The narrowest parallel-gripper stroke of the presets."""
    scenarios = [load_scenario(name) for name in preset_names()]
    return min(s.end_effector.stroke for s in scenarios if s.end_effector.type == "parallel_gripper")


@needs_pybullet
def test_every_object_passes_the_mesh_checks_at_its_real_size(tmp_path):
    stroke = smallest_stroke()
    root = pybullet_objects.data_dir()
    for name, source in pybullet_objects.OBJECTS.items():
        path = tmp_path / f"{name}.obj"
        path.write_text(pybullet_objects.object_mesh(source, root).export(file_type="obj"))
        mesh = load_mesh(path)  # watertight, outward, with volume: or MeshObjectError
        check_size(mesh, path, stroke)
        assert 0.005 < mesh.extents.min() and mesh.extents.max() < 0.13, (name, mesh.extents)


@needs_pybullet
def test_the_folder_is_written_once_and_named_by_the_table(domino_only):
    folder = pybullet_objects.folder()
    assert sorted(p.name for p in folder.iterdir()) == ["domino.obj"]
    mtime = (folder / "domino.obj").stat().st_mtime_ns
    assert pybullet_objects.folder() == folder and (folder / "domino.obj").stat().st_mtime_ns == mtime
    extents = load_mesh(folder / "domino.obj").extents
    assert sorted(extents) == pytest.approx([0.009, 0.027, 0.052], abs=0.001)  # as the table says, lying flat
    assert extents[2] == min(extents)


def test_the_set_name_is_accepted_and_needs_no_folder():
    assert parse_scenario("objects: {set: pybullet_objects, count: 3}").objects.set == "pybullet_objects"
    with pytest.raises(ScenarioError, match="field 'objects.meshes_dir'"):
        parse_scenario("objects: {set: pybullet_objects, meshes_dir: /tmp}", "user.yaml")


@needs_pybullet
def test_a_scene_of_the_set_spawns_and_rests_in_the_grasping_cell(domino_only):
    from drake_manip.station import build_station

    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count = "pybullet_objects", 2
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(1))
    context = station.plant.GetMyContextFromRoot(simulator.get_context())
    z = [station.plant.EvalBodyPoseInWorld(context, station.object_body(i)).translation()[2] for i in range(2)]
    assert [s.kind for s in station.objects] == ["domino", "domino"]
    assert all(0.0 < zi < 0.03 for zi in z)  # lying on the table (or on the other domino)


@needs_pybullet
def test_the_isolated_protocol_and_a_romannet_env_take_the_set(domino_only, tmp_path):
    from drake_manip.rl.task_envs import make_task_env
    from drake_manip.scenarios import isolated

    results = isolated.main(["--policy", "baseline", "--runs", "1", "--object-set", "pybullet_objects",
                             "--out", str(tmp_path / "run")])
    assert results["object_set"] == "pybullet_objects" and len(results["attempts"]) == 1
    env = make_task_env("clutter", num_objects=2, object_set="pybullet_objects")
    assert [s.kind for s in env.station.objects] == ["domino", "domino"]


@needs_pybullet
def test_the_depth_baseline_lifts_a_lying_domino(domino_only, tmp_path):
    """9 mm thin: found at all only since the baseline looks 5 mm up, and held only with the
    fingertips 2 mm over the table (0 of 10 at 5 mm, 8 of 10 at 2 mm on seeds 1000-1009)."""
    from drake_manip.scenarios import isolated

    results = isolated.main(["--policy", "baseline", "--runs", "4", "--seed", "1000", "--object-set",
                             "pybullet_objects", "--out", str(tmp_path / "run")])
    outcomes = [a["outcome"] for a in results["attempts"]]
    assert "no grasp" not in outcomes and outcomes.count("in basket") >= 2, outcomes


def test_without_pybullet_the_error_names_the_extra(monkeypatch):
    from drake_manip.protocols.settings import check_mesh_folder

    monkeypatch.setitem(sys.modules, "pybullet_data", None)  # import pybullet_data raises ImportError
    with pytest.raises(MeshObjectError, match=r"pip install 'drake-manip\[pybullet\]'"):
        pybullet_objects.folder()
    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count = "pybullet_objects", 1
    with pytest.raises(SystemExit, match=r"pybullet package, which is not installed"):
        check_mesh_folder(scenario)


@needs_pybullet
@pytest.mark.slow
def test_the_whole_set_settles_in_the_grasping_cell():
    """Cold, CoACD decomposes the six objects in about 2 min 20 s on the 2 busy cores; cached, seconds."""
    from drake_manip.station import build_station

    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count = "pybullet_objects", len(pybullet_objects.OBJECTS)
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(0))
    context = station.plant.GetMyContextFromRoot(simulator.get_context())
    assert sorted(s.kind for s in station.objects) == sorted(pybullet_objects.OBJECTS)
    for i in range(len(station.objects)):
        body = station.object_body(i)
        assert 0.0 < station.plant.EvalBodyPoseInWorld(context, body).translation()[2] < 0.15
        assert np.linalg.norm(station.plant.EvalBodySpatialVelocityInWorld(context, body).translational()) < 0.01

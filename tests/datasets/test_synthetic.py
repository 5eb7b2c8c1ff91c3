"""Drake-rendered grasp dataset: files JacquardDataset reads, labels on the objects, widths within
the stroke, determinism, disjoint held-out object seeds, and one physical check through the CLI."""

import json

import numpy as np
import pytest

from drake_manip.datasets.jacquard import JacquardDataset
from drake_manip.datasets.synthetic import (
    OBJECT_SEED_BASE,
    OBJECT_SEED_SPAN,
    SPLITS,
    ConvexPiece,
    SyntheticConfig,
    plan_scene,
    render_scene,
    write_scene,
)
from drake_manip.grasp import RobotGrasp, robot_to_image

CONFIG = SyntheticConfig(object_set="household", min_objects=1, max_objects=2, seed=7)


@pytest.fixture(scope="module")
def scenes():
    return [render_scene(CONFIG, i) for i in range(2)]


def test_written_scenes_load_back_with_their_rectangles(scenes, tmp_path):
    for scene in scenes:
        write_scene(tmp_path, scene)
    dataset = JacquardDataset(tmp_path)
    assert len(dataset) == 2
    for scene, sample in zip(scenes, dataset):
        assert sample.image_id == scene.plan.image_id
        assert sample.object_id == scene.plan.object_id
        assert sample.rgb.shape == (480, 640, 3)
        np.testing.assert_array_equal(sample.rgb, scene.rgb)
        np.testing.assert_allclose(sample.rectangles, scene.rectangles, atol=1e-9)


def test_every_object_gets_labels_and_each_rectangle_centre_shows_its_object(scenes):
    for scene in scenes:
        counts = np.bincount([g.object_index for g in scene.grasps], minlength=len(scene.object_names))
        assert np.all(counts >= 5), (scene.object_kinds, counts)
        assert np.all(counts <= CONFIG.max_grasps_per_object)
        for g in scene.grasps:
            u, v = np.rint(g.rectangle.center).astype(int)
            assert scene.label_image[v, u] == scene.object_bodies[g.object_index]


def test_rectangle_widths_fit_the_stroke_and_jaws_are_the_finger_width(scenes):
    from drake_manip.scenario import load_scenario
    from drake_manip.station import camera_info, look_at

    scenario = load_scenario(CONFIG.scenario)
    ee, cam = scenario.end_effector, scenario.camera
    K = camera_info(scenario).intrinsic_matrix()
    X_WC = look_at(cam.position, cam.target, cam.up)
    for scene in scenes:
        for g in scene.grasps:
            stroke_px = robot_to_image(RobotGrasp(g.p_WG, g.yaw, ee.stroke), K, X_WC).width
            finger_px = robot_to_image(RobotGrasp(g.p_WG, g.yaw + np.pi / 2, ee.finger_width), K, X_WC).width
            assert g.rectangle.width <= stroke_px + 1e-9
            assert g.contact_width < g.opening <= ee.stroke
            assert g.rectangle.length == pytest.approx(finger_px)


def test_same_seed_gives_identical_rectangles(scenes):
    again = render_scene(CONFIG, 1)
    np.testing.assert_array_equal(again.rectangles, scenes[1].rectangles)
    np.testing.assert_array_equal(again.depth, scenes[1].depth)


def test_train_test_and_validation_object_seeds_are_disjoint():
    seeds = {split: {plan_scene(SyntheticConfig(split=split, seed=s), i).object_seed for s in range(3) for i in range(300)}
             for split in SPLITS}
    assert not seeds["train"] & seeds["test"] and not seeds["train"] & seeds["val"] and not seeds["test"] & seeds["val"]
    for split, drawn in seeds.items():
        assert all(OBJECT_SEED_BASE[split] <= s < OBJECT_SEED_BASE[split] + OBJECT_SEED_SPAN for s in drawn)


def test_line_clipping_gives_entry_exit_and_outward_normals():
    # A 0.1 m cube at (1, 0, 0) and a ball of radius 0.05 at the origin, lines along +x.
    box = ConvexPiece(0, np.vstack([np.eye(3), -np.eye(3)]), np.array([1.05, 0.05, 0.05, -0.95, 0.05, 0.05]),
                      np.eye(3), np.array([1.0, 0, 0]), np.array([1.0, 0, 0]), 0.09)
    ball = ConvexPiece(1, np.zeros((0, 3)), np.zeros(0), np.eye(3), np.zeros(3), np.zeros(3), 0.05,
                       np.ones(3), 0.05)
    p_WO = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.03, 0.0], [-1.0, 0.2, 0.0]])
    d_W = np.tile([1.0, 0.0, 0.0], (3, 1))
    hit, s_in, s_out, n_in, n_out = box.clip(p_WO, d_W)
    np.testing.assert_array_equal(hit, [True, True, False])
    np.testing.assert_allclose(s_in[:2], 1.95)
    np.testing.assert_allclose(s_out[:2], 2.05)
    np.testing.assert_allclose(n_in[:2], [[-1, 0, 0]] * 2)
    hit, s_in, s_out, n_in, n_out = ball.clip(p_WO, d_W)
    np.testing.assert_array_equal(hit, [True, True, False])
    np.testing.assert_allclose(s_in[1], 1.0 - 0.04)
    np.testing.assert_allclose(n_out[1], [0.8, 0.6, 0.0])


def test_cli_checks_a_label_physically_and_reports_it(tmp_path, script):
    assert script("training/render_grasp_dataset.py").main(["--out", str(tmp_path), "--scenes", "1", "--seed", "7", "--max-objects", "2",
                 "--check-fraction", "1", "--no-progress"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["split"] == "train" and summary["object_seeds"] == [plan_scene(CONFIG, 0).object_seed]
    (record,) = summary["scene_records"][0]["checks"]
    assert isinstance(record["lifted"], bool)
    assert summary["physical_check"]["grasps_executed"] == 1
    assert len(JacquardDataset(tmp_path)) == 1


def test_an_object_without_visible_candidates_gets_no_labels():
    """In dense clutter an object can be hidden under others: no candidate centre, no label, no crash."""
    from drake_manip.datasets.synthetic import AntipodalLabeller, scene_scenario
    from drake_manip.station import build_station

    plan = plan_scene(CONFIG, 0)
    station = build_station(scene_scenario(CONFIG, plan))
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(plan.spawn_seed))
    context = simulator.get_context()
    label_image = np.array(station.diagram.GetOutputPort("label_image").Eval(context).data[..., 0])
    labeller = AntipodalLabeller(station, context, CONFIG)
    assert labeller._label_object(0, np.empty((0, 2)), label_image, np.random.default_rng(0)) == []


def test_every_grasp_axis_passes_near_the_centre_of_mass_of_a_long_box():
    """A 13.1 cm box (household seed 214) alone: labels across its middle only, none near its ends."""
    import dataclasses

    from drake_manip.datasets.synthetic import AntipodalLabeller
    from drake_manip.scenario import load_scenario
    from drake_manip.station import build_station

    scenario = load_scenario("grasping_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.seed = "household", 1, 214
    scenario.objects.drop_box = False
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(0))
    context = simulator.get_context()
    label_image = np.array(station.diagram.GetOutputPort("label_image").Eval(context).data[..., 0])
    depth = np.array(station.diagram.GetOutputPort("depth_image").Eval(context).data[..., 0], dtype=np.float32)
    p_WScm = station.plant.CalcCenterOfMassPositionInWorld(station.plant.GetMyContextFromRoot(context),
                                                           station.object_instances)

    def axis_distances(com_offset: float) -> np.ndarray:
        config = dataclasses.replace(CONFIG, object_set="household", com_offset=com_offset)
        labels = AntipodalLabeller(station, context, config).label(label_image, depth, np.random.default_rng(0))
        assert labels
        d = np.array([p_WScm[:2] - g.p_WG[:2] for g in labels])
        yaw = np.array([g.yaw for g in labels])
        return np.abs(np.cos(yaw) * d[:, 1] - np.sin(yaw) * d[:, 0])

    assert axis_distances(0.015).max() <= 0.015
    assert axis_distances(1.0).max() > 0.04  # without the rule, grasps near the ends are labelled too

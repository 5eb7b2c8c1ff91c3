"""System-level tests of the station: real Diagrams, real physics, real VTK rendering."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

import drake_manip.systems.heightmap as heightmap_system
from drake_manip.camera import Workspace, heightmap
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station, heightmap_port_names

PRESETS = ("grasping_cell", "rl_cell", "suction_cell", "baxter_bench")
CUBE = 0.05


def _one_cube(preset: str):
    """The preset with one cube and no depth noise: these tests check the rendered geometry to the
    millimetre, and the Baxter bench's D415-like noise is 4 mm at 1.2 m (tests/systems/test_depth_noise.py)."""
    scenario = load_scenario(preset)
    scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = "cubes", 1, False
    scenario.camera.depth_noise = "none"
    return scenario


def _cube_site(station) -> np.ndarray:
    """A spot in the middle of the workspace (the source bin for the suction cell) on its floor."""
    ws = station.scenario.workspace
    xy = (np.array(ws.bounds_min) + np.array(ws.bounds_max)) / 2
    z = ws.table_height
    for b in station.bins.values():
        if np.all(np.abs(xy - b.center_xy) < np.array(b.inner_size[:2]) / 2):
            z += b.wall
    return np.array([*xy, z])


def _put_cube(station, context, p_floor) -> None:
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    station.plant.SetFreeBodyPose(plant_context, station.object_body(0),
                                  RigidTransform(p_floor + [0, 0, CUBE / 2 + 1e-4]))


def _depth_on_plane(station, u: int, v: int, z_plane: float) -> float:
    """Depth (camera z) of where pixel (u, v)'s ray meets the horizontal plane z = z_plane."""
    info = station.camera_info
    d_C = np.array([(u - info.center_x()) / info.focal_x(), (v - info.center_y()) / info.focal_y(), 1.0])
    d_W = station.X_WC.rotation().matrix() @ d_C
    return (z_plane - station.X_WC.translation()[2]) / d_W[2]


@pytest.fixture(scope="module", params=PRESETS)
def cube_station(request):
    station = build_station(_one_cube(request.param))
    simulator = station.create_simulator()
    _put_cube(station, simulator.get_mutable_context(), _cube_site(station))
    return station, simulator


def test_one_second_of_simulation_is_stable(cube_station):
    station, simulator = cube_station
    simulator.AdvanceTo(simulator.get_context().get_time() + 1.0)
    context = simulator.get_context()
    x = station.diagram.GetOutputPort("plant_state").Eval(context)
    assert np.all(np.isfinite(x))
    for name, X_WO in station.diagram.GetOutputPort("object_poses").Eval(context).items():
        assert X_WO.translation()[2] > station.scenario.workspace.table_height, name


def test_depth_image_shows_the_cube_top_at_the_right_depth(cube_station):
    station, simulator = cube_station
    context = simulator.get_context()
    p_WO = station.object_body(0).EvalPoseInWorld(
        station.plant.GetMyContextFromRoot(context)).translation()
    top = p_WO[2] + CUBE / 2
    p_C = station.X_WC.inverse().multiply(np.array([p_WO[0], p_WO[1], top]))
    info = station.camera_info
    u = int(round(info.focal_x() * p_C[0] / p_C[2] + info.center_x()))
    v = int(round(info.focal_y() * p_C[1] / p_C[2] + info.center_y()))
    depth = station.diagram.GetOutputPort("depth_image").Eval(context).data[:, :, 0]
    assert abs(depth[v, u] - _depth_on_plane(station, u, v, top)) < 0.002
    label = station.diagram.GetOutputPort("label_image").Eval(context).data[:, :, 0]
    assert label[v, u] == int(station.object_body(0).index())
    color = station.diagram.GetOutputPort("color_image").Eval(context).data
    assert color.shape == (info.height(), info.width(), 4)


def _numpy_heightmaps(station, context, workspace: Workspace):
    """The heightmaps as envs and protocols computed them in Python before the station had ports."""
    color = station.diagram.GetOutputPort("color_image").Eval(context).data[..., :3]
    depth = station.diagram.GetOutputPort("depth_image").Eval(context).data[..., 0]
    return heightmap(np.ascontiguousarray(color), depth, station.camera_info.intrinsic_matrix(),
                     station.X_WC.GetAsMatrix4(), workspace)


def test_heightmap_ports_equal_the_numpy_heightmaps_bit_for_bit(cube_station):
    station, simulator = cube_station
    context = simulator.get_context()
    main = station.heightmap_workspace()
    workspaces = {None: main}
    for b in station.scenario.workspace.bins:  # each bin's: the main square recentred, heights from its floor
        half = main.size / 2
        workspaces[b.name] = Workspace(b.center_xy[0] - half, b.center_xy[1] - half, size=main.size,
                                       resolution=main.resolution,
                                       z_table=station.scenario.workspace.table_height + b.wall)
    for bin, workspace in workspaces.items():
        expected = _numpy_heightmaps(station, context, workspace)
        color_port, depth_port = heightmap_port_names(bin)
        for port, want in zip((color_port, depth_port), expected):
            got = station.diagram.GetOutputPort(port).Eval(context)
            assert got.dtype == want.dtype and not got.flags.writeable, port
            np.testing.assert_array_equal(got, want, err_msg=port)
        for got, want in zip(station.heightmaps(context, workspace), expected):
            np.testing.assert_array_equal(got, want)
    assert station.heightmaps(context)[1].max() > CUBE - 0.005  # the cube is in the main heightmap
    with pytest.raises(ValueError, match="no heightmap port of"):
        station.heightmaps(context, Workspace(0.0, 0.0))
    with pytest.raises(ValueError, match="no heightmap of bin 'nowhere'"):
        station.heightmap_workspace("nowhere")


def test_heightmaps_are_built_only_when_a_port_is_evaluated(monkeypatch):
    built = []
    monkeypatch.setattr(heightmap_system, "heightmap", lambda *args: built.append(1) or heightmap(*args))
    station = build_station(_one_cube("rl_cell"))
    simulator = station.create_simulator()
    simulator.AdvanceTo(0.1)
    assert not built
    port = station.diagram.GetOutputPort("depth_heightmap")
    first = port.Eval(simulator.get_context())
    assert port.Eval(simulator.get_context()) is first and len(built) == 1


def test_arm_reaches_a_commanded_configuration(cube_station):
    station, simulator = cube_station
    context = simulator.get_mutable_context()
    q_goal = station.initial_q() + 0.1
    station.diagram.GetInputPort("arm_command").FixValue(
        context, np.concatenate([q_goal, np.zeros_like(q_goal)]))
    simulator.AdvanceTo(context.get_time() + 1.5)
    n = len(q_goal)
    q = station.diagram.GetOutputPort("arm_state").Eval(context)[:n]
    np.testing.assert_allclose(q, q_goal, atol=2e-3)
    station.set_default_commands(context)


def test_spawned_toy_blocks_come_to_rest():
    """Every kind of toy block, dropped on the table with the preset's plant settings, stops:
    none may rock or creep (a triangle block standing on its base once walked at 37 mm/s)."""
    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count = "toy_blocks", 10
    station = build_station(scenario)
    simulator = station.create_simulator()
    station.spawn_objects(simulator)
    context = simulator.get_context()
    simulator.AdvanceTo(context.get_time() + 1.5)
    plant_context = station.plant.GetMyContextFromRoot(context)
    for i, spec in enumerate(station.objects):
        V_WB = station.plant.EvalBodySpatialVelocityInWorld(plant_context, station.object_body(i))
        assert np.linalg.norm(V_WB.translational()) < 1e-3, spec.name


@pytest.mark.parametrize("preset", ["rl_cell", "grasping_cell"])
def test_gripper_opens_and_closes_to_commanded_width(preset):
    station = build_station(_one_cube(preset))
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    port = station.diagram.GetInputPort("end_effector_command")
    stroke = station.scenario.end_effector.stroke
    for width in (0.03, stroke * 0.8, 0.0, stroke):
        port.FixValue(context, [width])
        simulator.AdvanceTo(context.get_time() + 0.5)
        measured = station.diagram.GetOutputPort("end_effector_state").Eval(context)[0]
        assert measured == pytest.approx(width, abs=1e-3)


def test_suction_cup_lifts_a_cube_and_drops_it_when_released():
    scenario = _one_cube("suction_cell")
    scenario.arm.initial_q = None  # start at the arm's home, with the cup over the table
    station = build_station(scenario)
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    plant, plant_context = station.plant, station.plant.GetMyMutableContextFromRoot(context)
    X_WT = station.tool_frame.CalcPoseInWorld(plant_context)
    # The cube's top face 2 mm under the cup tip, resting on a support far below would fall, so
    # hold it there: put it on the cup's line and let the seal grab it on the first update.
    _put_cube(station, context, X_WT.translation() - [0, 0, CUBE + 0.002 + 1e-4])
    command = station.diagram.GetInputPort("end_effector_command")
    command.FixValue(context, [1.0])
    simulator.AdvanceTo(context.get_time() + 0.02)
    state = station.diagram.GetOutputPort("end_effector_state").Eval(context)
    assert state[0] == 1.0 and state[1] == int(station.object_body(0).index())
    q_up = station.initial_q().copy()
    q_up[1] -= 0.15  # shoulder lift: raises the tool
    station.diagram.GetInputPort("arm_command").FixValue(context, np.concatenate([q_up, 0 * q_up]))
    simulator.AdvanceTo(context.get_time() + 1.5)
    z_held = station.object_body(0).EvalPoseInWorld(plant_context).translation()[2]
    z_tip = station.tool_frame.CalcPoseInWorld(plant_context).translation()[2]
    assert z_tip > X_WT.translation()[2] + 0.05, "the arm should have raised the cup"
    assert z_held == pytest.approx(z_tip - CUBE / 2 - 0.002, abs=0.01)
    command.FixValue(context, [0.0])
    simulator.AdvanceTo(context.get_time() + 1.0)
    state = station.diagram.GetOutputPort("end_effector_state").Eval(context)
    z_dropped = station.object_body(0).EvalPoseInWorld(plant_context).translation()[2]
    assert state[0] == 0.0
    assert z_dropped < z_held - 0.05


def test_an_object_knocked_off_the_table_comes_to_rest_on_the_floor():
    station = build_station(_one_cube("grasping_cell"))
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    ws = station.scenario.workspace
    (lo, _), (_, hi) = ws.table_xy()
    _put_cube(station, context, np.array([lo - 0.2, hi + 0.2, ws.table_height + 0.1]))
    simulator.AdvanceTo(context.get_time() + 1.5)
    plant_context = station.plant.GetMyContextFromRoot(context)
    p = station.object_body(0).EvalPoseInWorld(plant_context).translation()
    v = station.object_body(0).EvalSpatialVelocityInWorld(plant_context).translational()
    assert p[2] == pytest.approx(ws.table_height - 0.75 + CUBE / 2, abs=2e-3)
    assert np.linalg.norm(v) < 0.01


def test_objects_that_left_the_cell_are_parked_and_those_on_the_floor_stay():
    from pydrake.multibody.math import SpatialVelocity

    from drake_manip.objects import p_WPark0

    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = "cubes", 3, False
    station = build_station(scenario)
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    z_floor = scenario.workspace.table_height - 0.75
    poses = {0: [0.5, 0.0, 0.03], 1: [1.5, 1.5, z_floor + 0.03], 2: [-30.0, 40.0, -5.0]}  # table, floor, gone
    for i, p in poses.items():
        station.plant.SetFreeBodyPose(plant_context, station.object_body(i), RigidTransform(p))
    station.plant.SetFreeBodySpatialVelocity(plant_context, station.object_body(1), SpatialVelocity(
        [0.0, 0.0, 0.5], [0.0, 0.0, 0.0]))  # rolling on the floor, slower than the ejection limits
    assert station.park_escaped(context) == [2]
    station.plant.SetFreeBodySpatialVelocity(plant_context, station.object_body(1), SpatialVelocity(
        [0.0, 0.0, 500.0], [0.0, 0.0, 0.0]))  # spun up by the solver, off the table
    station.plant.SetFreeBodySpatialVelocity(plant_context, station.object_body(0), SpatialVelocity(
        [0.0, 0.0, 500.0], [0.0, 0.0, 0.0]))  # on the table: the envs' ejection guard decides there
    assert station.park_escaped(context) == [1] and station.escaped == 2
    assert station.object_body(2).is_locked(plant_context)
    p = station.object_body(2).EvalPoseInWorld(plant_context).translation()
    assert p[1] >= p_WPark0[1]


def test_task_objects_and_a_locked_fixture_l_block_lifted_off_its_centre_of_mass():
    """build_station's object_specs and fixtures: the cup lifts an L-shaped block sealed 2.4 cm
    from its centre of mass (held at its origin, its rotation rang up and tore it off), and seals
    on a locked fixture without moving it."""
    from drake_manip.primitives import run_primitive
    from drake_manip.ravens import shapes

    station = build_station(load_scenario("ravens_cell"), with_planner=True,
                            object_specs=[shapes.l_block("l_block")], fixtures=[shapes.zone("zone", (0.1, 0.1))])
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    plant, plant_context = station.plant, station.plant.GetMyMutableContextFromRoot(context)
    block = station.object_body(0)
    zone = plant.GetBodyByName("body", station.fixture_instances[0])
    plant.SetFreeBodyPose(plant_context, block, RigidTransform([0.5, 0.1, 0.0205]))
    plant.SetFreeBodyPose(plant_context, zone, RigidTransform([0.5, -0.2, 0.0011]))
    zone.Lock(plant_context)
    simulator.AdvanceTo(0.3)
    p_pick = np.array([0.5, 0.1 - 0.03, 0.04])  # the middle of the long bar
    outcome = run_primitive(station, simulator, "pick", p_pick, 0.0, symmetric=False)
    assert outcome.result.status == "done" and outcome.result.grasped
    assert block.EvalPoseInWorld(plant_context).translation()[2] > 0.1
    run_primitive(station, simulator, "place", [0.5, 0.1, 0.0], 0.0, symmetric=False)
    run_primitive(station, simulator, "pick", [0.5, -0.2, 0.002], 0.0, symmetric=False)
    assert zone.EvalPoseInWorld(plant_context).translation() == pytest.approx([0.5, -0.2, 0.0011], abs=1e-9)
    assert station.diagram.GetOutputPort("end_effector_state").Eval(context)[0] == 0.0  # nothing came along

"""Builds the robot cell Diagram from a Scenario and exports its ports by what they carry.

Inputs: `arm_command` ([q_d; v_d] of the controlled joints), `end_effector_command` (gripper
opening width in m, or suction on > 0.5); with the planner `primitive_request` instead.

Outputs a real cell would also give: `arm_state`, `end_effector_state`, `color_image`,
`depth_image`, `camera_pose` (X_WC, the pose perception uses), `camera_intrinsics` (CameraInfo),
`color_heightmap` / `depth_heightmap` (HeightmapSystem over `Station.heightmap_workspace()`, and
`<bin>_color_heightmap` / `<bin>_depth_heightmap` for each of the scenario's bins); with the
planner `primitive_busy`, `primitive_result`; with a detector `grasp`, `grasps`; with a RoManNet
`push_q`, `pick_q`, `place_q`, `romannet_action` (and the optional input `romannet_candidates`).

Ground truth, simulation only (rewards, success tests, diagnostics; a policy must not read it):
`object_poses` ({name: X_WO}), `body_poses`, `plant_state`, `contact_results`, `label_image`,
`query_object`.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, MatrixGain
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from drake_manip import objects
from drake_manip.camera import Intrinsics, Workspace
from drake_manip.cell import FINGER_JOINTS, PALM_HEIGHT, TCP_ABOVE_EDGE, add_cell_models, plant_config
from drake_manip.mesh_objects import MeshFolder
from drake_manip.planning import MotionPlanner, PrimitiveRequest
from drake_manip.robots import ArmModel, offline_parser
from drake_manip.scenario import BinConfig, Scenario
from drake_manip.ejection import MAX_SPEED_M_S, MAX_SPIN_RAD_S
from drake_manip.sleeping import Sleeper
from drake_manip.snapshot import Recovery, Snapshot
from drake_manip.systems.arm_interface import arm_interface
from drake_manip.systems.depth_noise import DepthNoise, d415_sigma_quadratic
from drake_manip.systems.gripper import parallel_gripper_controller
from drake_manip.systems.heightmap import HeightmapSystem
from drake_manip.systems.object_poses import ObjectPoses
from drake_manip.systems.planner import PrimitivePlanner
from drake_manip.systems.suction import SuctionCup, SuctionTarget
from drake_manip.virtual_view import TOP_DOWN_HEIGHT, VirtualCamera

RENDERER = "vtk"
DROP_BOX_HEIGHT = 0.3  # taller than the pile of dropped objects, so none escapes over the walls
CHECK_PERIOD = 0.05    # s: simulated time between the station's checks (sleeping, primitive results)
SPAWN_TRIES = 3        # drops of a scene tried before spawning gives up
FLOOR_DEPTH = 0.75     # m: the floor's top below the table's (assets/table.sdf)


@dc.dataclass
class Station:
    """The built cell: the Diagram plus the handles scripts need to drive and inspect it."""

    scenario: Scenario
    diagram: Diagram | None  # None only while build_station assembles it
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: ArmModel
    end_effector: object  # ModelInstanceIndex of the gripper, suction cup or spatula
    tool_frame: object  # Frame T: gripper or spatula tcp, or cup tip, +z along the approach
    objects: list[objects.ObjectSpec]
    object_instances: list
    drop_box: object | None
    camera_info: CameraInfo
    X_WC: RigidTransform  # the camera pose perception uses (build_station's camera_pose)
    bins: dict[str, BinConfig]
    sleeper: Sleeper | None = None  # puts resting objects to sleep between advances (scenario.simulator.sleeping)
    escaped: int = 0  # objects `park_escaped` took out of the scene
    fixture_instances: list = dc.field(default_factory=list)  # build_station's `fixtures`, in order

    def create_simulator(self) -> Simulator:
        """A Simulator on a fresh context, with the arm commanded to hold its start pose."""
        simulator = Simulator(self.diagram)
        simulator.set_target_realtime_rate(self.scenario.simulator.target_realtime_rate)
        context = simulator.get_mutable_context()
        self.set_default_commands(context)
        simulator.Initialize()
        return simulator

    def set_default_commands(self, context) -> None:
        """Put the arm at its start configuration and fix the command inputs to hold it there
        with the gripper open / suction off (with a planner: an idle request)."""
        q0 = self.initial_q()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        for name, q in zip(self.arm.joint_names, q0):
            self.plant.GetJointByName(name, self.arm.model_instance).set_angle(plant_context, q)
        ee = self.scenario.end_effector
        if self.diagram.HasInputPort("primitive_request"):
            self.diagram.GetInputPort("primitive_request").FixValue(context, PrimitiveRequest("home"))
        else:
            self.diagram.GetInputPort("arm_command").FixValue(
                context, np.concatenate([q0, np.zeros_like(q0)]))
            self.diagram.GetInputPort("end_effector_command").FixValue(context, [_open_command(self.scenario)])
        if ee.type == "parallel_gripper":
            for joint in FINGER_JOINTS:
                self.plant.GetJointByName(joint, self.end_effector).set_translation(
                    plant_context, ee.stroke / 2)

    def advance(self, simulator: Simulator, t_end: float) -> None:
        """Advance `simulator` to `t_end` in CHECK_PERIOD steps, updating the sleeper between them."""
        context = simulator.get_context()
        while context.get_time() < t_end:
            simulator.AdvanceTo(min(context.get_time() + CHECK_PERIOD, t_end))
            self.between_advances(context)

    def between_advances(self, context) -> None:
        """What the station does between two simulator advances: take out of the scene any object
        that left the cell, wake and put objects to sleep."""
        self.park_escaped(context)
        if self.sleeper is not None:
            self.sleeper.update(context)

    def park_escaped(self, context) -> list[int]:
        """Park (`objects.park`) every object off the table that moves faster than the ejection
        limits (`drake_manip.ejection`) or has left the floor: in a clutter run a sphere knocked off
        the table spun up to 1,180 rad/s on the floor, rolled off it 150 m away and turned the
        state non-finite at every attempt after. An object resting on the floor stays. Returns
        the objects parked."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        ws = self.scenario.workspace
        lo, hi = ws.table_xy()
        parked = []
        for i in range(len(self.objects)):
            body = self.object_body(i)
            if body.is_locked(plant_context):
                continue
            p_WO = body.EvalPoseInWorld(plant_context).translation()
            on_table = bool(np.all(p_WO[:2] >= lo) and np.all(p_WO[:2] <= hi) and p_WO[2] > ws.table_height - 0.1)
            if on_table:
                continue
            V = body.EvalSpatialVelocityInWorld(plant_context)
            too_fast = not (np.linalg.norm(V.translational()) <= MAX_SPEED_M_S
                            and np.linalg.norm(V.rotational()) <= MAX_SPIN_RAD_S)
            off_floor = p_WO[2] < ws.table_height - FLOOR_DEPTH - 0.1 or not np.all(np.isfinite(p_WO))
            if too_fast or off_floor:
                objects.park(self.plant, plant_context, body, i)
                parked.append(i)
        self.escaped += len(parked)
        return parked

    def motion_planner(self):
        """The MotionPlanner of a station built with its planner."""
        return self.diagram.GetSubsystemByName("planner").motion_planner

    def initial_q(self) -> np.ndarray:
        """The arm's start configuration: the scenario's `initial_q`, else the arm's home."""
        return _initial_q(self.scenario, self.arm)

    def finger_positions(self, context) -> tuple[float, float]:
        """(left, right): each parallel-gripper finger's inner face distance from the centre plane
        (m) in the root `context`; their sum is the opening width."""
        plant_context = self.plant.GetMyContextFromRoot(context)
        return tuple(self.plant.GetJointByName(j, self.end_effector).get_translation(plant_context)
                     for j in FINGER_JOINTS)

    def object_body(self, i: int):
        """The free body of object i."""
        return objects.object_body(self.plant, self.object_instances[i])

    def spawn_objects(self, simulator: Simulator, rng: np.random.Generator | None = None, *,
                      perturb: float = 0.0, perturb_rng: np.random.Generator | None = None,
                      recoveries: list | None = None) -> float:
        """Drop the scenario's objects at random poses over the spawn region and let them settle.

        With `objects.drop_box`, they fall into the drop box, settle, and the box is removed
        (the clutter protocol). An object that rolls off the table is parked (`objects.settle`).
        `perturb` (m and rad) moves every drop pose by a uniform draw of at most that much per
        coordinate and roll-pitch-yaw angle, from `perturb_rng`: the same scene, another contact
        history. A drop whose simulation fails (Drake raises) is undone and drawn again, up to
        SPAWN_TRIES times, each noted in `recoveries` (`drake_manip.recovery.Recovery`).
        Returns the simulated time spent settling.
        """
        rng = rng if rng is not None else np.random.default_rng(self.scenario.objects.seed)
        snapshot = Snapshot(self, simulator)
        for attempt in range(1, SPAWN_TRIES + 1):
            try:
                return self._drop_and_settle(simulator, rng, perturb, perturb_rng)
            except RuntimeError as error:
                if recoveries is not None:
                    recoveries.append(Recovery("spawn", f"drop {attempt}: {error}", attempt < SPAWN_TRIES,
                                               round(simulator.get_context().get_time(), 3)))
                snapshot.restore()
                if attempt == SPAWN_TRIES:
                    raise RuntimeError(f"spawning failed {SPAWN_TRIES} times; last: {error}") from error

    def _drop_and_settle(self, simulator: Simulator, rng: np.random.Generator, perturb: float,
                         perturb_rng: np.random.Generator | None) -> float:
        lo, hi = self.spawn_region()
        z = self.scenario.workspace.table_height
        poses = objects.sample_drop_poses(self.objects, lo, hi, z, rng)
        if perturb > 0:
            poses = objects.perturbed(poses, perturb, perturb_rng if perturb_rng is not None else rng)
        context = simulator.get_mutable_context()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        if self.drop_box is not None:
            objects.hold_drop_box(self.plant, plant_context, self.drop_box)
        for spec, instance, X_WO in zip(self.objects, self.object_instances, poses):
            body = objects.object_body(self.plant, instance)
            self.plant.SetFreeBodyPose(plant_context, body, X_WO)
            self.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
        settle_kwargs = dict(z_floor=z - 0.05, max_time=4.0, table_xy=self.scenario.workspace.table_xy(),
                             between=self.between_advances)
        t = objects.settle(simulator, self.plant, self.object_instances, **settle_kwargs)
        if self.drop_box is not None:
            if self.sleeper is not None:
                self.sleeper.wake_all(context)  # the pile must fall apart when its walls go
            objects.remove_drop_box(self.plant, plant_context, self.drop_box)
            t += objects.settle(simulator, self.plant, self.object_instances, **settle_kwargs)
        return t

    def intrinsics(self):
        """The camera intrinsics as drake_manip.camera.Intrinsics (for the numpy image code)."""
        c = self.camera_info
        return Intrinsics(c.width(), c.height(), c.focal_x(), c.focal_y(), c.center_x(), c.center_y())

    def heightmap_workspace(self, bin: str | None = None) -> Workspace:
        """The workspace of the `heightmap` ports, or with `bin` of the `<bin>_heightmap` ports."""
        workspaces = heightmap_workspaces(self.scenario)
        if bin not in workspaces:
            raise ValueError(f"no heightmap of bin {bin!r}; the station's bins are {sorted(self.bins)}")
        return workspaces[bin]

    def heightmaps(self, context, workspace: Workspace | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(colour, depth) heightmaps of `workspace` (default `heightmap_workspace()`), one of the
        station's, evaluated from its ports in the root `context`: read-only, copy to change them."""
        workspaces = heightmap_workspaces(self.scenario)
        workspace = workspaces[None] if workspace is None else workspace
        bins = [name for name, ws in workspaces.items() if ws == workspace]
        if not bins:
            raise ValueError(f"the station has no heightmap port of {workspace}; its heightmap "
                             f"workspaces are {list(workspaces.values())}")
        color, depth = heightmap_port_names(bins[0])
        return self.diagram.GetOutputPort(color).Eval(context), self.diagram.GetOutputPort(depth).Eval(context)

    def image_crop(self, margin: float = 0.02, X_WC: RigidTransform | None = None) -> tuple[int, int, int]:
        """The square (top, left, size) of the camera image that covers the workspace bounds; with
        `X_WC`, of the image a camera of the same intrinsics takes from there."""
        ws = self.scenario.workspace
        X_CW = (self.X_WC if X_WC is None else X_WC).inverse()
        corners = [[x, y, ws.table_height] for x in (ws.bounds_min[0] - margin, ws.bounds_max[0] + margin)
                   for y in (ws.bounds_min[1] - margin, ws.bounds_max[1] + margin)]
        p_C = np.array([X_CW.multiply(np.array(c)) for c in corners])
        c = self.camera_info
        u = c.focal_x() * p_C[:, 0] / p_C[:, 2] + c.center_x()
        v = c.focal_y() * p_C[:, 1] / p_C[:, 2] + c.center_y()
        size = int(np.ceil(max(np.ptp(u), np.ptp(v))))
        size = min(size, c.width(), c.height())
        left = int(np.clip(round(u.mean() - size / 2), 0, c.width() - size))
        top = int(np.clip(round(v.mean() - size / 2), 0, c.height() - size))
        return top, left, size

    def top_down_pose(self) -> RigidTransform:
        """X_WV of the virtual camera GR-ConvNet looks through with `camera.top_down_view`: above
        the workspace centre at virtual_view.TOP_DOWN_HEIGHT, its image oriented as the grasping
        cell's camera (world +x at the top)."""
        ws = self.scenario.workspace
        center = [*ws.center_xy(), ws.table_height]
        return look_at(np.add(center, [0.0, 0.0, TOP_DOWN_HEIGHT]), center, [1.0, 0.0, 0.0])

    def spawn_region(self) -> tuple[np.ndarray, np.ndarray]:
        """The xy rectangle objects are dropped over (drop box footprint, or the configured one)."""
        cfg, ws = self.scenario.objects, self.scenario.workspace
        lo = np.array(cfg.spawn_min if cfg.spawn_min is not None else ws.bounds_min, dtype=float)
        hi = np.array(cfg.spawn_max if cfg.spawn_max is not None else ws.bounds_max, dtype=float)
        if self.drop_box is not None:
            center, half = (lo + hi) / 2, drop_box_inner_size(self.scenario) / 2 - 0.03
            lo, hi = center - half, center + half
        return lo, hi


def heightmap_workspaces(scenario: Scenario) -> dict[str | None, Workspace]:
    """The workspaces of the station's heightmap ports, by bin (None: the main one): the
    dissertation's 0.448 m square centred on the scenario's workspace, and that square recentred
    on each bin with heights from its floor."""
    ws = scenario.workspace
    center = ws.center_xy()
    size = 0.448
    main = Workspace(float(center[0] - size / 2), float(center[1] - size / 2), size=size, z_table=ws.table_height)
    return {None: main, **{b.name: main.recentred(b.center_xy, ws.table_height + b.wall) for b in ws.bins}}


def heightmap_port_names(bin: str | None = None) -> tuple[str, str]:
    """The (colour, depth) heightmap output ports of the main workspace, or of `bin`'s."""
    prefix = "" if bin is None else f"{bin}_"
    return f"{prefix}color_heightmap", f"{prefix}depth_heightmap"


def drop_box_inner_size(scenario: Scenario) -> np.ndarray:
    """The clutter drop box covers half the workspace width, so objects land close together."""
    ws = scenario.workspace
    size = np.subtract(ws.bounds_max, ws.bounds_min)
    return np.full(2, 0.5 * float(np.min(size)))


def look_at(position, target, up) -> RigidTransform:
    """X_WC of a camera at `position` looking at `target` (Drake camera frame: +z out of the lens,
    +x right, +y down in the image), with `up` the world direction shown at the top of the image."""
    p_WC = np.asarray(position, dtype=float)
    z = np.asarray(target, dtype=float) - p_WC
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    if np.linalg.norm(x) < 1e-6:
        raise ValueError(f"camera 'up' {list(up)} is parallel to the viewing direction {list(z)}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), p_WC)


def camera_info(scenario: Scenario) -> CameraInfo:
    """The camera intrinsics of the scenario (principal point at the centre unless given)."""
    c = scenario.camera
    cx = c.cx if c.cx is not None else (c.width - 1) / 2.0
    cy = c.cy if c.cy is not None else (c.height - 1) / 2.0
    return CameraInfo(c.width, c.height, c.fx, c.fy, cx, cy)


def build_station(scenario: Scenario, *, with_planner: bool = False, grasp_detector=None,
                  romannet=None, camera_pose: RigidTransform | None = None, meshcat=None,
                  object_specs: list[objects.ObjectSpec] | None = None,
                  fixtures: list[objects.ObjectSpec] | None = None, before_finalize=None) -> Station:
    """Build the cell's Diagram; pass a Meshcat to watch it (never needed headless).

    With `with_planner`, a PrimitivePlanner drives the arm and end effector, and the diagram
    takes `primitive_request` instead of `arm_command` / `end_effector_command`. With a
    `grasp_detector` (models.inference.GraspDetector), a GraspDetectorSystem looks at the
    camera's workspace crop and the diagram exports `grasp` and `grasps` (robot frame). With a
    `romannet` (models.romannet.RoManNet), a RoManNetPolicy reads the `heightmap` ports and the
    diagram exports its Q maps and greedy action. `camera_pose` is the X_WC perception uses (a
    calibrated one: `camera_pose` port, heightmaps, detector); the camera renders from the
    scenario's true pose, the default. `object_specs` replaces the scenario's object set with
    these loose objects; `fixtures` are free bodies kept apart from `Station.objects` (goal zones,
    fixtures a task poses and locks): a suction cup seals on them as on anything, so a pick on
    a locked one stops there and lifts nothing. `before_finalize(plant, object_instances)` is
    called just before the plant is finalized, to add what loose bodies alone do not model (the
    constraints that join a Ravens rope's links).
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(scenario.plant), builder)
    arm, ee_instance, tool_frame, bins = add_cell_models(plant, scenario)
    cfg = scenario.objects
    meshes = MeshFolder.of_scenario(scenario) if cfg.set in objects.MESH_SETS else None
    if object_specs is not None:
        specs = list(object_specs)
    else:
        specs = (objects.make_objects(cfg.set, cfg.count, np.random.default_rng(cfg.seed),
                                      difficulty=cfg.difficulty, meshes=meshes) if cfg.count > 0 else [])
    instances = objects.add_objects(plant, specs) if specs else []
    fixture_instances = objects.add_objects(plant, fixtures) if fixtures else []
    drop_box = None
    if cfg.drop_box and specs:
        ws = scenario.workspace
        center = ws.center_xy()
        (drop_box,) = offline_parser(plant).AddModelsFromString(objects.drop_box_sdf(
            drop_box_inner_size(scenario), DROP_BOX_HEIGHT, p_WB=[*center, ws.table_height + 0.001]), "sdf")
    if before_finalize is not None:
        before_finalize(plant, instances)
    plant.Finalize()

    arm_io = builder.AddSystem(arm_interface(plant, arm))
    builder.Connect(plant.get_state_output_port(arm.model_instance), arm_io.GetInputPort("instance_state"))
    builder.Connect(arm_io.GetOutputPort("desired_state"), plant.get_desired_state_input_port(arm.model_instance))
    builder.ExportOutput(arm_io.GetOutputPort("arm_state"), "arm_state")
    ee_command, ee_state = _connect_end_effector(builder, plant, scene_graph, scenario, ee_instance,
                                                 tool_frame, instances + fixture_instances)
    builder.ExportOutput(ee_state, "end_effector_state")
    if with_planner:
        _connect_planner(builder, scenario, arm, arm_io, ee_command, ee_state)
    else:
        builder.ExportInput(arm_io.GetInputPort("arm_command"), "arm_command")
        builder.ExportInput(ee_command, "end_effector_command")

    info = camera_info(scenario)
    X_WC_true = look_at(scenario.camera.position, scenario.camera.target, scenario.camera.up)
    X_WC = X_WC_true if camera_pose is None else camera_pose
    camera = add_camera(builder, scene_graph, scenario, info, X_WC_true, X_WC)

    poses = builder.AddNamedSystem("object_poses", ObjectPoses(
        {spec.name: int(objects.object_body(plant, inst).index())
         for spec, inst in zip(specs, instances)}))
    builder.Connect(plant.get_body_poses_output_port(), poses.get_input_port(0))
    builder.ExportOutput(poses.get_output_port(0), "object_poses")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    if meshcat is not None:
        from pydrake.visualization import AddDefaultVisualization

        AddDefaultVisualization(builder, meshcat)
    station = Station(scenario, None, plant, scene_graph, arm, ee_instance, tool_frame, specs,
                      instances, drop_box, info, X_WC, bins, fixture_instances=fixture_instances)
    _connect_heightmaps(builder, station, camera)
    if grasp_detector is not None:
        _connect_grasp_detector(builder, station, grasp_detector, camera)
    if romannet is not None:
        _connect_romannet(builder, romannet)
    station.diagram = builder.Build()
    station.diagram.set_name(scenario.name)
    if scenario.simulator.sleeping:
        station.sleeper = Sleeper(station, tool_box(scenario))
    return station


def tool_box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(centre p_TB, half extents) of the box in the tool frame T (+z along the approach) holding
    the end effector: the gripper's palm and fingers open at full stroke, the suction cup, or the
    spatula's shaft and blade."""
    ee = scenario.end_effector
    if ee.type == "parallel_gripper":
        top, bottom = -(ee.finger_length + PALM_HEIGHT - 0.01), 0.01  # the palm's top, the fingertips (tcp_z)
        half = [(ee.finger_width + 0.02) / 2, ee.stroke / 2 + ee.finger_thickness + 0.01, (bottom - top) / 2]
        return np.array([0.0, 0.0, (top + bottom) / 2]), np.array(half)
    if ee.type == "spatula":
        length = ee.cup_length + ee.blade_height  # shaft and blade, from the flange to the edge
        half = [max(ee.blade_thickness / 2, ee.cup_radius), ee.blade_width / 2, length / 2]
        return np.array([0.0, 0.0, TCP_ABOVE_EDGE - length / 2]), np.array(half)
    return np.array([0.0, 0.0, -ee.cup_length / 2]), np.array([ee.cup_radius, ee.cup_radius, ee.cup_length / 2])


def _connect_heightmaps(builder, station: Station, camera: dict) -> None:
    """One HeightmapSystem per heightmap workspace, on the camera's images and the perceived X_WC."""
    for bin, workspace in heightmap_workspaces(station.scenario).items():
        system = builder.AddNamedSystem("heightmap" if bin is None else f"{bin}_heightmap",
                                        HeightmapSystem(station.intrinsics(), workspace))
        builder.Connect(camera["color_image"], system.GetInputPort("color_image"))
        builder.Connect(camera["depth_image"], system.GetInputPort("depth_image"))
        builder.Connect(camera["camera_pose"], system.GetInputPort("X_WC"))
        for port, name in zip(("color_heightmap", "depth_heightmap"), heightmap_port_names(bin)):
            builder.ExportOutput(system.GetOutputPort(port), name)


def _connect_romannet(builder, model) -> None:
    """A RoManNetPolicy on the main heightmap ports: its `candidates` input exported as
    `romannet_candidates`, its Q maps and action as outputs."""
    from drake_manip.systems.romannet_policy import RoManNetPolicy

    policy = builder.AddNamedSystem("romannet", RoManNetPolicy(model))
    heightmaps = builder.GetSubsystemByName("heightmap")
    for name in ("color_heightmap", "depth_heightmap"):
        builder.Connect(heightmaps.GetOutputPort(name), policy.GetInputPort(name))
    for name in ("push_q", "pick_q", "place_q"):
        builder.ExportOutput(policy.GetOutputPort(name), name)
    builder.ExportInput(policy.GetInputPort("candidates"), "romannet_candidates")
    builder.ExportOutput(policy.GetOutputPort("action"), "romannet_action")


def _connect_grasp_detector(builder, station: Station, detector, camera: dict) -> None:
    from drake_manip.systems.grasp_detector import GraspDetectorSystem

    ws = station.scenario.workspace
    table = (ws.table_xy(), ws.table_height) if station.scenario.camera.mask_off_table else None
    K = station.intrinsics().K
    crop, view = station.image_crop(), None
    if station.scenario.camera.top_down_view:
        X_WV = station.top_down_pose()
        crop = station.image_crop(X_WC=X_WV)
        view = VirtualCamera(K, X_WV.GetAsMatrix4(), (station.camera_info.height(), station.camera_info.width()),
                             unseen_depth=TOP_DOWN_HEIGHT)  # unseen: the table, straight below
    system = builder.AddNamedSystem("grasp_detector", GraspDetectorSystem(detector, K, crop=crop, table=table,
                                                                          view=view))
    for name, port in camera.items():
        builder.Connect(port, system.GetInputPort(name))
    builder.ExportOutput(system.GetOutputPort("grasp"), "grasp")
    builder.ExportOutput(system.GetOutputPort("grasps"), "grasps")


def _connect_end_effector(builder, plant, scene_graph, scenario, ee_instance, tool_frame, instances):
    ee = scenario.end_effector
    if ee.type == "parallel_gripper":
        gripper = builder.AddSystem(parallel_gripper_controller(ee.stroke))
        builder.Connect(plant.get_state_output_port(ee_instance), gripper.GetInputPort("finger_state"))
        builder.Connect(gripper.GetOutputPort("finger_desired_state"),
                        plant.get_desired_state_input_port(ee_instance))
        return gripper.GetInputPort("width_command"), gripper.GetOutputPort("gripper_state")
    if ee.type == "spatula":
        # Nothing to actuate: the command goes nowhere and the state reads a gripper's (width,
        # speed) of zero, so the planner's push runs as it does with a closed gripper.
        passive = builder.AddNamedSystem("spatula", MatrixGain(np.zeros((2, 1))))
        return passive.get_input_port(), passive.get_output_port()
    targets = []
    for instance in instances:
        body = objects.object_body(plant, instance)
        M_BBo_B = body.default_spatial_inertia()
        p_BoBcm_B = M_BBo_B.get_com()
        I_BBcm_B = M_BBo_B.Shift(p_BoBcm_B).CalcRotationalInertia().CopyToFullMatrix3()
        targets.append(SuctionTarget(body.index(), tuple(plant.GetCollisionGeometriesForBody(body)),
                                     body.default_mass(), I_BBcm_B, p_BoBcm_B))
    cup = plant.GetBodyByName("cup", ee_instance)
    suction = builder.AddNamedSystem("suction", SuctionCup(
        cup.index(), tool_frame.GetFixedPoseInBodyFrame(), targets, max_load=ee.max_load,
        seal_angle=np.deg2rad(ee.seal_angle_deg)))
    builder.Connect(plant.get_body_poses_output_port(), suction.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    suction.GetInputPort("body_spatial_velocities"))
    builder.Connect(scene_graph.get_query_output_port(), suction.GetInputPort("query_object"))
    builder.Connect(suction.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    return suction.GetInputPort("suction_command"), suction.GetOutputPort("suction_state")


def _initial_q(scenario: Scenario, arm: ArmModel) -> np.ndarray:
    q = scenario.arm.initial_q
    return np.array(q if q is not None else arm.home_q, dtype=float)


def _open_command(scenario: Scenario) -> float:
    ee = scenario.end_effector
    return ee.stroke if ee.type == "parallel_gripper" else 0.0


def _connect_planner(builder, scenario, arm, arm_io, ee_command, ee_state) -> None:
    planner = builder.AddNamedSystem("planner", PrimitivePlanner(
        MotionPlanner(scenario), _initial_q(scenario, arm), _open_command(scenario)))
    builder.Connect(planner.GetOutputPort("arm_command"), arm_io.GetInputPort("arm_command"))
    builder.Connect(planner.GetOutputPort("end_effector_command"), ee_command)
    builder.Connect(arm_io.GetOutputPort("arm_state"), planner.GetInputPort("arm_state"))
    builder.Connect(ee_state, planner.GetInputPort("end_effector_state"))
    builder.ExportInput(planner.GetInputPort("primitive_request"), "primitive_request")
    builder.ExportOutput(planner.GetOutputPort("busy"), "primitive_busy")
    builder.ExportOutput(planner.GetOutputPort("primitive_result"), "primitive_result")


def add_camera(builder, scene_graph, scenario: Scenario, info: CameraInfo, X_WC: RigidTransform,
               camera_pose: RigidTransform | None = None):
    """An RgbdSensor at `X_WC`, its images and intrinsics exported, and `camera_pose` (the pose
    perception uses; `X_WC` if None) as the `camera_pose` port; returns the ports perception reads."""
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    near, far = scenario.camera.depth_range
    core = RenderCameraCore(RENDERER, info, ClippingRange(0.5 * near, 2.0 * far), RigidTransform())
    sensor = builder.AddNamedSystem("camera", RgbdSensor(
        scene_graph.world_frame_id(), X_WC, ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(near, far))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    builder.ExportOutput(sensor.color_image_output_port(), "color_image")
    builder.ExportOutput(sensor.label_image_output_port(), "label_image")
    depth = sensor.depth_image_32F_output_port()
    if scenario.camera.depth_noise == "d415":
        noise = builder.AddNamedSystem("depth_noise", DepthNoise(
            info.width(), info.height(), seed=scenario.camera.noise_seed,
            sigma_quadratic=d415_sigma_quadratic(info.focal_x())))
        builder.Connect(depth, noise.get_input_port(0))
        depth = noise.get_output_port(0)
    builder.ExportOutput(depth, "depth_image")
    pose = builder.AddNamedSystem("camera_pose", ConstantValueSource(AbstractValue.Make(
        X_WC if camera_pose is None else camera_pose)))
    builder.ExportOutput(pose.get_output_port(0), "camera_pose")
    intrinsics = builder.AddNamedSystem("camera_intrinsics",
                                        ConstantValueSource(AbstractValue.Make(info)))
    builder.ExportOutput(intrinsics.get_output_port(0), "camera_intrinsics")
    return {"color_image": sensor.color_image_output_port(), "depth_image": depth,
            "camera_pose": pose.get_output_port(0)}

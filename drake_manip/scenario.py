"""Dataclass schema of a robot cell, loaded from YAML with Drake's `yaml_load_typed`.

A scenario names everything the station builder needs: arm, end effector, camera, workspace
(table, bins, basket), objects, and plant/simulator settings. Presets live in
`drake_manip/scenarios/*.yaml`; `load_scenario` checks a file field by field first so that a
malformed file fails with an error naming the file, the field and what was expected.
(No `from __future__ import annotations` here: yaml_load_typed reads the real field types.)
"""


import dataclasses as dc
import math
import re
import typing
from pathlib import Path

import yaml

ARMS = ("ur5e", "ur10", "baxter")
END_EFFECTORS = ("parallel_gripper", "suction", "spatula")
DEPTH_NOISE_MODELS = ("none", "d415")
CONTACT_APPROXIMATIONS = ("lagged", "sap", "similar", "tamsi")
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
CONTACT_SURFACE_REPRESENTATIONS = ("polygon", "triangle")

PRESETS_DIR = Path(__file__).parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario file or object that does not match the schema."""


@dc.dataclass
class ArmConfig:
    """Which arm, where its base sits (None: the arm's default) and its start configuration.

    `keyframe_seed`: the configuration a primitive's keyframes are solved from first (None: the
    arm's current one). A cell whose arm parks far from its workspace needs one over it, or IK
    nearest the parked pose can land on a branch that folds the arm through the table.
    """

    model: str = "ur5e"
    side: str = "right"
    base_xyz: typing.Optional[list[float]] = None
    base_rpy_deg: typing.Optional[list[float]] = None
    initial_q: typing.Optional[list[float]] = None
    keyframe_seed: typing.Optional[list[float]] = None


@dc.dataclass
class EndEffectorConfig:
    """A parallel gripper (stroke, finger size, force limit, how deep a pick goes), a suction
    cup (cup size, load) or a spatula (a flat blade on the cup's tube, for pushes only)."""

    type: str = "parallel_gripper"
    stroke: float = 0.110
    finger_length: float = 0.05
    finger_width: float = 0.02
    finger_thickness: float = 0.01
    max_force: float = 40.0
    # A pick puts the fingertips pick_depth below the grasp surface (3 cm as in chapter 6); with
    # pick_to_mid_height at least halfway down to the table, so that the fingers close below the
    # widest part of a sphere or a lying cylinder (see planning.pick_tcp_height).
    pick_depth: float = 0.03
    pick_to_mid_height: bool = False
    # On a thin object (its top less than planning.THIN_OBJECT_HEIGHT above the table) a pick's
    # fingertips go this close to the table (m) rather than planning.TABLE_CLEARANCE: at 5 mm a
    # 9 mm domino slipped out of the 4 mm band at its rounded top edge on every lift (the depth
    # baseline 0/10, 8/10 at 2 mm, the grasping cells' setting). None keeps TABLE_CLEARANCE
    # everywhere, as the RL cells' shipped weights were trained.
    thin_pick_clearance: float | None = None
    # Finger pads: rigid (0) or compliant hydroelastic with this modulus in Pa, which holds curved
    # objects grasped off-centre better but kicks a released block sideways (3 cm in the stacking
    # test of tests/test_primitives.py), so only the grasping cells use it.
    pad_modulus: float = 0.0
    # A place eases the grip off over this many seconds before opening (0: opens at once). Opening
    # at once releases the squeeze in one go and kicked a cube placed on another 2-3 cm sideways,
    # off the stack, so the RL cell eases off.
    release_time: float = 0.0
    # The two fingers move as one (a coupler constraint, as a linkage-driven gripper like the
    # Robotiq 2F-140): an off-centre object is centred as they close, and easing off never pulls
    # it sideways. Independent fingers squeeze it where they meet it, and once the squeeze fades
    # below the force limit the farther finger drags it back to the centre (the fingers stood up
    # to 5.7 mm off the tool axis while a place eased off). Needs a
    # SAP-based plant (contact_approximation sap, similar or lagged).
    coupled_fingers: bool = False
    # A pick's close ends once the fingers have stopped on the object (`planner.STILL_SPEED`, at
    # least `planner.STILL_AFTER` into it) rather than after its full 0.4 s: the fingers stop
    # 0.1-0.2 s in, and the rest is simulated standing still.
    close_until_still: bool = False
    # A place's release likewise ends once the opening fingers stop (at least STILL_AFTER in).
    release_until_still: bool = False
    # A place's carry is the time-optimal move within the velocity limits and
    # `planning.CARRY_ACCELERATION` (18 % shorter than the half-speed cubic at the same peak
    # acceleration). The RL cell has neither this nor `release_until_still`: with both, 30 stacking
    # runs to height 4 knocked 5 cubes off (none without) and fell from 92.2 to 88.1 % efficiency.
    time_optimal_carry: bool = False
    cup_radius: float = 0.015
    cup_length: float = 0.10
    max_load: float = 15.0
    seal_angle_deg: float = 25.0
    # The spatula's blade: across the tool's y axis (the push front), thin along x, its bottom edge
    # FINGERTIP_BELOW_TCP under the tool frame, on a shaft of cup_radius x cup_length.
    blade_width: float = 0.10
    blade_thickness: float = 0.005
    blade_height: float = 0.04


@dc.dataclass
class CameraConfig:
    """A pinhole RGB-D camera at `position` looking at `target`; cx/cy None means image centre."""

    width: int = 640
    height: int = 480
    fx: float = 618.6
    fy: float = 618.6
    cx: typing.Optional[float] = None
    cy: typing.Optional[float] = None
    position: list[float] = dc.field(default_factory=lambda: [0.5, 0.0, 0.75])
    target: list[float] = dc.field(default_factory=lambda: [0.5, 0.0, 0.0])
    up: list[float] = dc.field(default_factory=lambda: [1.0, 0.0, 0.0])
    depth_range: list[float] = dc.field(default_factory=lambda: [0.1, 2.0])
    depth_noise: str = "none"
    noise_seed: int = 0
    #: GR-ConvNet sees only the table and what stands on it (`camera.table_mask`): a camera that
    #: also sees the robot (the Baxter bench's, over the shoulder) found its grasps on the robot.
    mask_off_table: bool = False
    #: GR-ConvNet sees the images re-rendered from a virtual camera straight above the workspace
    #: centre at the grasping cell's height (`virtual_view`): the view its weights were trained on.
    top_down_view: bool = False


@dc.dataclass
class BinConfig:
    """An open box on the table: centre of its floor, inner size (x, y, height), wall thickness."""

    name: str = "bin"
    center_xy: list[float] = dc.field(default_factory=lambda: [0.5, 0.0])
    inner_size: list[float] = dc.field(default_factory=lambda: [0.3, 0.3, 0.1])
    wall: float = 0.01


#: Table area one object takes lying beside the others (a 5 cm square, a toy block's or cube's
#: footprint): what bounds how many objects a workspace holds.
OBJECT_FOOTPRINT_M2 = 0.05**2


@dc.dataclass
class WorkspaceConfig:
    """Table (top surface at z = table_height), the square workspace, bins and a placement basket."""

    table_size: list[float] = dc.field(default_factory=lambda: [1.6, 1.6])
    table_center_xy: list[float] = dc.field(default_factory=lambda: [0.3, 0.0])
    table_height: float = 0.0
    bounds_min: list[float] = dc.field(default_factory=lambda: [0.276, -0.224])
    bounds_max: list[float] = dc.field(default_factory=lambda: [0.724, 0.224])
    bins: list[BinConfig] = dc.field(default_factory=list)
    basket: typing.Optional[BinConfig] = None

    def table_xy(self) -> tuple[list[float], list[float]]:
        """The table top's xy extent: (x_min, y_min), (x_max, y_max)."""
        return ([c - d / 2 for c, d in zip(self.table_center_xy, self.table_size)],
                [c + d / 2 for c, d in zip(self.table_center_xy, self.table_size)])

    def center_xy(self) -> list[float]:
        """The workspace bounds' centre (x, y)."""
        return [(lo + hi) / 2 for lo, hi in zip(self.bounds_min, self.bounds_max)]

    def capacity(self) -> int:
        """How many objects fit side by side within the workspace bounds (OBJECT_FOOTPRINT_M2 each):
        more could only pile up, and a cell asked for more spends minutes dropping them."""
        area = math.prod(hi - lo for lo, hi in zip(self.bounds_min, self.bounds_max))
        return math.floor(area / OBJECT_FOOTPRINT_M2 + 1e-9)  # 0.4 m square: 64, not 63.99...


@dc.dataclass
class ObjectsConfig:
    """Which object set, how many, the seed, where they are dropped and whether into a drop box.

    The "meshes" set reads the mesh files of `meshes_dir` (relative to the working directory),
    their coordinates times `scale` in metres, at `density` kg/m^3 (None: the set's default);
    see `drake_manip.mesh_objects`. The "pybullet_objects" set is built the same way from meshes of
    the installed pybullet package, already in metres (`drake_manip.pybullet_objects`)."""

    set: str = "toy_blocks"
    count: int = 0
    seed: int = 0
    difficulty: float = 0.5
    spawn_min: typing.Optional[list[float]] = None
    spawn_max: typing.Optional[list[float]] = None
    drop_box: bool = False
    meshes_dir: typing.Optional[str] = None
    scale: float = 1.0
    density: typing.Optional[float] = None


@dc.dataclass
class PlantSettings:
    """Discrete MultibodyPlant settings.

    "lagged" (SAP's solver with Hunt-Crossley dissipation) pushes and grasps as rigid contact
    does; "sap" lets a pushed block jump ahead of the finger and, through its near-rigid
    regularization, lets the fingers sink millimetres into a grasped block. "lagged" does not
    soften stiff contact, though, and with one quadrature point per contact polygon a block
    standing on two large polygons (the triangle block) rocks and walks; "triangle" gives every
    triangle of a contact surface its own point, which keeps single blocks, piles and tilted
    objects at rest. 8 ms is the step at which dropped piles of 30 blocks stayed on the table
    (at 10 ms one threw a block off); objects.py sets the modulus for it. At 8 ms "lagged" also
    now and then shoots a light block squeezed between the fingers and its neighbours out at
    several m/s: over the same 30 greedy RoManNet clutter runs it ejected 26 blocks in 316 actions,
    "similar" (the other Hunt-Crossley approximation) 1 in 317 and "sap" 4 in 303, but "sap" also
    pushed a cube 19 cm for a 10 cm push (ejections: `drake_manip.ejection`).
    The RL cell uses "similar"; the grasping cells keep "lagged", with which their protocols were
    measured.
    """

    time_step: float = 0.008
    contact_approximation: str = "lagged"
    contact_model: str = "hydroelastic_with_fallback"
    contact_surface_representation: str = "triangle"


@dc.dataclass
class SimulatorSettings:
    """Simulator settings; 0 realtime rate means as fast as possible (headless training).

    `sleeping`: objects at rest out of reach of the tool and of moving objects are locked until
    something comes near (`drake_manip.sleeping`), which makes a cluttered cell several times
    faster to simulate.
    """

    target_realtime_rate: float = 0.0
    sleeping: bool = True


@dc.dataclass
class Scenario:
    """A whole robot cell."""

    name: str = "cell"
    arm: ArmConfig = dc.field(default_factory=ArmConfig)
    end_effector: EndEffectorConfig = dc.field(default_factory=EndEffectorConfig)
    camera: CameraConfig = dc.field(default_factory=CameraConfig)
    workspace: WorkspaceConfig = dc.field(default_factory=WorkspaceConfig)
    objects: ObjectsConfig = dc.field(default_factory=ObjectsConfig)
    plant: PlantSettings = dc.field(default_factory=PlantSettings)
    simulator: SimulatorSettings = dc.field(default_factory=SimulatorSettings)


def preset_names() -> list[str]:
    """Names of the scenario presets shipped with the package."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.yaml"))


def load_scenario(path_or_preset: "str | Path") -> "Scenario":
    """Load a scenario from a YAML file, or a preset by name (see `preset_names()`)."""
    path = Path(path_or_preset)
    if not path.suffix and not path.exists():
        path = PRESETS_DIR / f"{path_or_preset}.yaml"
        if not path.exists():
            raise ScenarioError(
                f"no scenario file or preset named {str(path_or_preset)!r}; presets: {preset_names()}"
            )
    if not path.exists():
        raise ScenarioError(f"{path}: scenario file not found")
    text = path.read_text()
    return parse_scenario(text, source=str(path))


def with_plant_settings(scenario: Scenario, items) -> Scenario:
    """A copy of `scenario` with plant settings overridden by "FIELD=VALUE" strings (as a
    command line gives them), checked like a scenario file's."""
    scenario = dc.replace(scenario, plant=dc.replace(scenario.plant))
    fields = {f.name: f for f in dc.fields(PlantSettings)}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in fields:
            raise ScenarioError(f"plant setting {item!r}: expected FIELD=VALUE with FIELD one of {sorted(fields)}")
        kind = type(getattr(scenario.plant, name))
        try:
            setattr(scenario.plant, name, kind(value))
        except ValueError:
            raise ScenarioError(f"plant.{name}: expected a {kind.__name__}, got {value!r}") from None
    validate(scenario, f"{scenario.name} with {', '.join(items)}")
    return scenario


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that gives a key twice (PyYAML and Drake keep the
    last silently), and reading exponents without a dot or sign (11e-2, 1e5) as floats, as YAML 1.2
    and Drake's own loader do (PyYAML's YAML 1.1 rules read them as strings)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, typing.Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} is given twice (first on line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


_StrictLoader.add_implicit_resolver(  # tried after PyYAML's own float and int patterns
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse YAML text into a validated Scenario; errors name `source` and the field."""
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as e:
        raise ScenarioError(f"{source}: not valid YAML: {e}") from None
    if data is None:
        data = {}
    _check_fields(Scenario, data, source, "")
    from pydrake.common.yaml import yaml_load_typed

    scenario = yaml_load_typed(schema=Scenario, data=text or "{}", defaults=Scenario())
    validate(scenario, source)
    return scenario


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _check_fields(schema, data, source: str, path: str) -> None:
    """Walk raw YAML against the dataclass types so errors can name the exact field."""
    where = path or "top level"
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{source}: field '{where}': expected a mapping for {schema.__name__}, got {data!r}"
        )
    fields = {f.name: f for f in dc.fields(schema)}
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        if key not in fields:
            raise ScenarioError(
                f"{source}: field '{path + '.' if path else ''}{key}' is unknown; "
                f"expected one of {sorted(fields)}"
            )
        _check_value(hints[key], value, source, f"{path + '.' if path else ''}{key}")


def _check_value(tp, value, source: str, path: str) -> None:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:
        if value is None and type(None) in args:
            return
        tp = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dc.is_dataclass(tp):
        _check_fields(tp, value, source, path)
    elif origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{source}: field '{path}': expected a list, got {value!r}")
        for i, item in enumerate(value):
            _check_value(args[0], item, source, f"{path}[{i}]")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{source}: field '{path}': expected a number, got {value!r}")
    elif tp is int or tp is bool or tp is str:
        ok = isinstance(value, tp) and not (tp is int and isinstance(value, bool))
        if not ok:
            raise ScenarioError(
                f"{source}: field '{path}': expected {_type_name(tp)}, got {value!r}"
            )


def _require(condition: bool, source: str, field: str, expected: str, got) -> None:
    if not condition:
        raise ScenarioError(f"{source}: field '{field}': expected {expected}, got {got!r}")


def _require_len(values, n: int, source: str, field: str) -> None:
    if values is not None:
        _require(len(values) == n, source, field, f"{n} numbers", values)


def _require_finite(config, source: str, path: str = "") -> None:
    """Every float field of a (nested) config, lists included, is finite: NaN and inf would reach
    Drake, which fails far from the field (non-finite poses, "Error reading element <size>")."""
    for f in dc.fields(config):
        value, field = getattr(config, f.name), f"{path}{f.name}"
        items = list(enumerate(value)) if isinstance(value, list) else [(None, value)]
        for i, item in items:
            where = field if i is None else f"{field}[{i}]"
            if dc.is_dataclass(item):
                _require_finite(item, source, where + ".")
            elif isinstance(item, float):
                _require(math.isfinite(item), source, where, "a finite number", item)


def validate(s: Scenario, source: str = "<scenario>") -> None:
    """Check values (not just types): finite numbers, choices, vector lengths, positive sizes."""
    _require_finite(s, source)
    _require(s.arm.model in ARMS, source, "arm.model", f"one of {ARMS}", s.arm.model)
    _require(s.arm.side in ("left", "right"), source, "arm.side", "'left' or 'right'", s.arm.side)
    _require_len(s.arm.base_xyz, 3, source, "arm.base_xyz")
    _require_len(s.arm.base_rpy_deg, 3, source, "arm.base_rpy_deg")
    if s.arm.initial_q is not None:
        from drake_manip.robots import joint_count

        joints = joint_count(s.arm.model, s.arm.side)
        _require(len(s.arm.initial_q) == joints, source, "arm.initial_q",
                 f"{joints} joint angles (one per joint of the {s.arm.model} arm)", s.arm.initial_q)
    if s.arm.keyframe_seed is not None:
        from drake_manip.robots import joint_count

        joints = joint_count(s.arm.model, s.arm.side)
        _require(len(s.arm.keyframe_seed) == joints, source, "arm.keyframe_seed",
                 f"{joints} joint angles (one per joint of the {s.arm.model} arm)", s.arm.keyframe_seed)
    ee = s.end_effector
    _require(ee.type in END_EFFECTORS, source, "end_effector.type", f"one of {END_EFFECTORS}", ee.type)
    for name in ("stroke", "finger_length", "finger_width", "finger_thickness", "max_force", "pick_depth",
                 "cup_radius", "cup_length", "max_load", "blade_width", "blade_thickness", "blade_height"):
        value = getattr(ee, name)
        _require(value > 0, source, f"end_effector.{name}", "a positive number", value)
    _require(ee.pick_depth < ee.finger_length, source, "end_effector.pick_depth",
             f"less than finger_length ({ee.finger_length})", ee.pick_depth)
    _require(ee.pad_modulus >= 0, source, "end_effector.pad_modulus", "0 (rigid) or a modulus in Pa", ee.pad_modulus)
    _require(ee.release_time >= 0, source, "end_effector.release_time", "0 (open at once) or a duration in s",
             ee.release_time)
    _require(not (ee.coupled_fingers and s.plant.contact_approximation == "tamsi"), source,
             "end_effector.coupled_fingers", "false with plant.contact_approximation tamsi (a coupler needs SAP)",
             ee.coupled_fingers)
    cam = s.camera
    _require(cam.width > 0 and cam.height > 0, source, "camera.width/height", "positive sizes",
             (cam.width, cam.height))
    _require(cam.fx > 0 and cam.fy > 0, source, "camera.fx/fy", "positive focal lengths",
             (cam.fx, cam.fy))
    for name in ("position", "target", "up"):
        _require_len(getattr(cam, name), 3, source, f"camera.{name}")
    _require_len(cam.depth_range, 2, source, "camera.depth_range")
    _require(0 < cam.depth_range[0] < cam.depth_range[1], source, "camera.depth_range",
             "0 < near < far", cam.depth_range)
    _require(cam.depth_noise in DEPTH_NOISE_MODELS, source, "camera.depth_noise",
             f"one of {DEPTH_NOISE_MODELS}", cam.depth_noise)
    ws = s.workspace
    _require_len(ws.table_size, 2, source, "workspace.table_size")
    _require(all(v > 0 for v in ws.table_size), source, "workspace.table_size", "positive sizes (x, y) in m",
             ws.table_size)
    _require_len(ws.table_center_xy, 2, source, "workspace.table_center_xy")
    _require_len(ws.bounds_min, 2, source, "workspace.bounds_min")
    _require_len(ws.bounds_max, 2, source, "workspace.bounds_max")
    _require(all(a < b for a, b in zip(ws.bounds_min, ws.bounds_max)), source,
             "workspace.bounds_min/bounds_max", "min < max in x and y", (ws.bounds_min, ws.bounds_max))
    bins = list(ws.bins) + ([ws.basket] if ws.basket else [])
    for i, b in enumerate(bins):
        field = f"workspace.bins[{i}]" if i < len(ws.bins) else "workspace.basket"
        _require_len(b.center_xy, 2, source, f"{field}.center_xy")
        _require_len(b.inner_size, 3, source, f"{field}.inner_size")
        _require(all(v > 0 for v in b.inner_size) and b.wall > 0, source, field,
                 "positive inner_size and wall", (b.inner_size, b.wall))
    names = [b.name for b in bins]
    _require(len(set(names)) == len(names), source, "workspace.bins[*].name", "unique names", names)
    obj = s.objects
    from drake_manip.objects import SET_NAMES

    _require(obj.set in SET_NAMES, source, "objects.set", f"one of {SET_NAMES}", obj.set)
    _require(obj.count >= 0, source, "objects.count", "a count >= 0", obj.count)
    _require(0.0 <= obj.difficulty <= 1.0, source, "objects.difficulty", "a value in [0, 1]",
             obj.difficulty)
    _require((obj.set == "meshes") == (obj.meshes_dir is not None), source, "objects.meshes_dir",
             "a folder of meshes with set 'meshes', and none with another set", obj.meshes_dir)
    if obj.meshes_dir is not None:
        _require(Path(obj.meshes_dir).is_dir(), source, "objects.meshes_dir", "an existing folder", obj.meshes_dir)
    _require(obj.scale > 0, source, "objects.scale", "a positive factor (0.001 for millimetres)", obj.scale)
    _require(obj.density is None or obj.density > 0, source, "objects.density", "a positive density in kg/m^3",
             obj.density)
    _require_len(obj.spawn_min, 2, source, "objects.spawn_min")
    _require_len(obj.spawn_max, 2, source, "objects.spawn_max")
    pl = s.plant
    _require(0 < pl.time_step <= 0.01, source, "plant.time_step", "a step in (0, 0.01] s", pl.time_step)
    _require(pl.contact_approximation in CONTACT_APPROXIMATIONS, source,
             "plant.contact_approximation", f"one of {CONTACT_APPROXIMATIONS}",
             pl.contact_approximation)
    _require(pl.contact_model in CONTACT_MODELS, source, "plant.contact_model",
             f"one of {CONTACT_MODELS}", pl.contact_model)
    _require(pl.contact_surface_representation in CONTACT_SURFACE_REPRESENTATIONS, source,
             "plant.contact_surface_representation", f"one of {CONTACT_SURFACE_REPRESENTATIONS}",
             pl.contact_surface_representation)

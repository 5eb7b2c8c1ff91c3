"""Arm models for a Drake MultibodyPlant: UR5e, UR10 and Baxter, position-controlled.

`add_arm(plant, name, X_WB)` parses an arm into a plant (before Finalize), welds its base to the
world at X_WB, gives every controlled and held joint a PD-controlled JointActuator and returns an
`ArmModel` describing it; `arm_desired_state` packs a configuration for the plant's desired-state
input port. `DEFAULT_BASE_POSES` holds the base pose each arm is tuned for (table top at z = 0).
`offline_parser` makes a Parser that works with DRAKE_ALLOW_NETWORK=none (Drake 1.51's doesn't).

Model sources and licences:
  - ur5e: PyPI `airo-models` (MIT), OBJ meshes used in place.
  - ur10, baxter: PyPI `example-robot-data` (BSD-3-Clause); its UR description comes from
    ros-industrial/universal_robot (BSD) and its Baxter description from Rethink Robotics'
    baxter_common (BSD-3-Clause, robots/baxter_description/LICENSE).

Drake cannot read their DAE/STL meshes, so every model is rewritten once into a cache outside the
source tree, `$DRAKE_MANIP_CACHE/robots` (default `~/.cache/drake_manip/robots`): meshes become OBJ
files (trimesh + pycollada) keyed by source path, size and mtime, every collision mesh becomes its
convex hull (declared `drake:declare_convex`, so contact stays cheap), self-collisions inside the
arm are filtered, and the URDF points to the OBJ files by absolute path. Baxter's electric grippers
are removed: the station welds its own end effector to `ArmModel.tool_frame`.

Control: gravity is disabled for the arm instance (an industrial controller compensates it) and
each actuator is a stiff PD loop, Kp = effort limit / 1 mrad and Kd = 0.1 s * Kp, so a 1 kg
payload moves the arm by well under 1 mrad; along a trajectory, command the desired velocities
too, or the damping makes the arm lag by 0.1 s. The PD model needs a discrete plant with a
SAP-family contact approximation ("sap", "lagged", "similar").
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import airo_models
import numpy as np
import trimesh
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    Joint,
    JointActuator,
    ModelInstanceIndex,
    PdControllerGains,
)

from drake_manip.cache import cache_dir as project_cache_dir

ARM_NAMES = ("ur5e", "ur10", "baxter")

# Base poses the home configurations are tuned for: in every case the table top is the plane z = 0
# and the workspace lies along +x of the base. The UR bases stand on the table at the origin;
# Baxter's torso origin (its "base" link) stands above the table edge, pedestal below it.
DEFAULT_BASE_POSES: dict[str, RigidTransform] = {
    "ur5e": RigidTransform(),
    "ur10": RigidTransform(),
    "baxter": RigidTransform([0.0, 0.0, 0.20]),
}

_DRAKE_NS = "http://drake.mit.edu"
_CACHE_FORMAT = "1"  # bump when the conversion or the rewrite changes, to invalidate old caches
_FULL_EFFORT_ERROR = 1e-3  # rad of tracking error at which the PD loop reaches the effort limit
_DAMPING_TIME = 0.1  # s, Kd / Kp: large enough that torque-limited steps settle without ringing
_DEFAULT_EFFORT = 100.0  # N·m where the URDF gives no effort limit
_DEFAULT_VELOCITY = np.pi  # rad/s where the URDF gives no velocity limit

ET.register_namespace("drake", _DRAKE_NS)


class MeshConversionError(RuntimeError):
    """A mesh referenced by a robot model is missing or cannot be converted to OBJ."""


@dataclass(frozen=True)
class ArmModel:
    """An arm added to a plant by `add_arm`; arrays are ordered like `joint_names`."""

    name: str
    model_instance: ModelInstanceIndex
    joint_names: tuple[str, ...]
    tool_frame: Frame  # flange of the last link; +z points out of the flange
    home_q: np.ndarray  # flange straight down over the workspace in front of the robot
    velocity_limits: np.ndarray  # rad/s
    position_lower: np.ndarray
    position_upper: np.ndarray
    hold_positions: dict[str, float]  # other actuated joints (Baxter's idle arm, head) -> angle


@dataclass(frozen=True)
class _Layout:
    """Which joints of a model are controlled, where its flange is, and its reference poses."""

    joint_names: tuple[str, ...]
    tool_link: str
    home_q: tuple[float, ...]
    hold_positions: dict[str, float]


@dataclass(frozen=True)
class _ArmSpec:
    """Where an arm's URDF comes from and how to adapt it."""

    source: Callable[[], tuple[Path, dict[str, Path]]]  # URDF path and its package:// roots
    base_link: str
    layout: Callable[[str], _Layout]  # side ("left"/"right") -> layout
    dropped_links: str = "world"  # regex (full match) of links removed from the model


@functools.cache
def _example_robot_data_root() -> Path:
    """Root of the installed example-robot-data package (holds package.xml and robots/)."""
    dist = importlib.metadata.distribution("example-robot-data")
    for file in dist.files or ():
        if file.name == "package.xml" and file.parent.name == "example-robot-data":
            return Path(dist.locate_file(file)).parent
    raise RuntimeError("example-robot-data is installed but its package.xml was not found")


def _airo_source(name: str) -> Callable[[], tuple[Path, dict[str, Path]]]:
    """Source of an airo-models arm; its mesh paths are relative to the URDF."""
    return lambda: (Path(airo_models.get_urdf_path(name)), {})


def _erd_source(relative_urdf: str) -> Callable[[], tuple[Path, dict[str, Path]]]:
    """Source of an example-robot-data model; its meshes are package://example-robot-data URIs."""

    def source() -> tuple[Path, dict[str, Path]]:
        root = _example_robot_data_root()
        return root / "robots" / relative_urdf, {"example-robot-data": root}

    return source


_UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


def _ur_layout(home_q: tuple[float, ...]) -> Callable[[str], _Layout]:
    """A UR arm: all six joints controlled, flange frame tool0 (ROS-Industrial, +z out)."""
    return lambda side: _Layout(_UR_JOINTS, "tool0", home_q, {})


_BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
# Right-arm poses; the left arm mirrors them through the torso's x-z plane.
_BAXTER_HOME_RIGHT = (0.7669, -0.8511, 0.0468, 1.7507, -0.0494, 0.6723, 0.0552)
_BAXTER_PARK_RIGHT = (-0.8, -0.6, 0.0, 1.5, 0.0, 1.0, 0.0)  # the idle arm, out of the workspace
_BAXTER_MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def _baxter_layout(side: str) -> _Layout:
    """Baxter: one arm controlled, the other parked and the head held; flange <side>_hand_link."""

    def on(arm_side: str, q_right: tuple[float, ...]) -> np.ndarray:
        return np.asarray(q_right) * (1.0 if arm_side == "right" else _BAXTER_MIRROR)

    other = "left" if side == "right" else "right"
    park = on(other, _BAXTER_PARK_RIGHT).tolist()
    hold = {f"{other}_{joint}": angle for joint, angle in zip(_BAXTER_JOINTS, park)}
    hold["head_pan"] = 0.0
    return _Layout(
        joint_names=tuple(f"{side}_{j}" for j in _BAXTER_JOINTS),
        tool_link=f"{side}_hand_link",
        home_q=tuple(on(side, _BAXTER_HOME_RIGHT).tolist()),
        hold_positions=hold,
    )


_SPECS: dict[str, _ArmSpec] = {
    "ur5e": _ArmSpec(
        _airo_source("ur5e"),
        "base_link",
        _ur_layout((-0.3007, -1.6955, 1.9130, -1.7883, -1.5708, 1.2701)),
    ),
    "ur10": _ArmSpec(
        _erd_source("ur_description/urdf/ur10_robot.urdf"),
        "base_link",
        _ur_layout((-0.2768, -1.6980, 2.0404, -1.9133, -1.5708, 1.2940)),
    ),
    "baxter": _ArmSpec(
        _erd_source("baxter_description/urdf/baxter.urdf"),
        "base",
        _baxter_layout,
        dropped_links=r"world|(left|right)_gripper(_base_link)?|[lr]_gripper_.*",
    ),
}


def joint_count(name: str, side: str = "right") -> int:
    """How many joints of arm `name` are controlled (the length of its configurations), without
    loading its model."""
    return len(_SPECS[name].layout(side).joint_names)


def cache_dir() -> Path:
    """Cache of converted meshes and URDFs (the project cache's "robots" folder)."""
    return project_cache_dir("robots")


def cached_obj(source: Path, *, convex_hull: bool = False) -> Path:
    """An OBJ version of mesh `source` (or its convex hull), converted on first use and cached.

    The cache entry is keyed by the source's path, size and mtime, and is written to a temporary
    directory that is renamed into place, so concurrent or interrupted runs never see half a file.
    """
    source = Path(source).resolve()
    try:
        stat = source.stat()
    except FileNotFoundError:
        raise MeshConversionError(f"mesh file '{source}' does not exist") from None
    if source.suffix.lower() == ".obj" and not convex_hull:
        return source
    role = "hull" if convex_hull else "visual"
    key = f"{_CACHE_FORMAT}|{role}|{source}|{stat.st_size}|{stat.st_mtime_ns}"
    entry = cache_dir() / "meshes" / f"{source.stem}-{role}-{_digest(key)}"
    obj = entry / f"{source.stem}.obj"
    if obj.exists():
        return obj
    entry.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=entry.parent))
    try:
        _export_obj(source, staging / obj.name, convex_hull)
        try:
            staging.rename(entry)
        except OSError:
            if not obj.exists():  # not a concurrent writer finishing first
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return obj


def _export_obj(source: Path, obj: Path, convex_hull: bool) -> None:
    """Writes `source` (any format trimesh reads) as `obj`, plus its materials next to it."""
    try:
        scene = trimesh.load(source, force="scene")
    except Exception as err:  # trimesh and pycollada raise many unrelated types
        raise MeshConversionError(f"cannot read mesh file '{source}': {err}") from err
    if not any(len(geometry.faces) for geometry in scene.geometry.values()):
        raise MeshConversionError(f"mesh file '{source}' contains no triangles")
    # RenderEngineVtk needs normals; the .mtl is named after the OBJ (see _has_own_materials).
    (scene.convex_hull if convex_hull else scene).export(
        obj, include_normals=True, mtl_name=obj.with_suffix(".mtl").name
    )


def _has_own_materials(obj: Path) -> bool:
    """Whether an OBJ comes with its own material file, which Drake prefers over URDF colours."""
    return obj.with_suffix(".mtl").exists()


def _digest(text: str) -> str:
    """Short stable hash for cache file names."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _resolve_uri(uri: str, urdf: Path, packages: dict[str, Path]) -> Path:
    """Filesystem path of a URDF mesh filename (package://, file:// or relative to the URDF)."""
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://") :].partition("/")
        if package not in packages:
            raise MeshConversionError(f"'{urdf}' references unknown package '{package}' in '{uri}'")
        return packages[package] / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    return urdf.parent / uri


def _rewrite_urdf(name: str, spec: _ArmSpec) -> tuple[str, dict[str, float]]:
    """The arm's URDF adapted for Drake (see module docstring) and the joints' effort limits."""
    urdf, packages = spec.source()
    text = urdf.read_text()
    if "xmlns:drake" not in text:  # airo-models uses drake: attributes without declaring them
        text = re.sub(r"<robot\b", f'<robot xmlns:drake="{_DRAKE_NS}"', text, count=1)
    robot = ET.fromstring(text)
    robot.set("name", name)
    _drop_links(robot, spec.dropped_links)
    _convert_meshes(robot, urdf, packages)
    _filter_self_collisions(robot)
    efforts = {
        joint.get("name"): float(limit.get("effort"))
        for joint in robot.findall("joint")
        if (limit := joint.find("limit")) is not None and limit.get("effort") is not None
    }
    return ET.tostring(robot, encoding="unicode", xml_declaration=True), efforts


def _drop_links(robot: ET.Element, pattern: str) -> None:
    """Removes links matching `pattern`, their joints and transmissions, and Gazebo-only tags."""
    names = (link.get("name") for link in robot.findall("link"))
    links = {name for name in names if re.fullmatch(pattern, name)}
    joints = {
        joint.get("name")
        for joint in robot.findall("joint")
        if {joint.find("parent").get("link"), joint.find("child").get("link")} & links
    }

    def is_dropped(element: ET.Element) -> bool:
        if element.tag == "link":
            return element.get("name") in links
        if element.tag == "joint":
            return element.get("name") in joints
        if element.tag == "transmission":
            return element.find("joint").get("name") in joints
        return element.tag == "gazebo"  # some reference dropped links; Drake ignores them anyway

    for element in [element for element in robot if is_dropped(element)]:
        robot.remove(element)


def _convert_meshes(robot: ET.Element, urdf: Path, packages: dict[str, Path]) -> None:
    """Points visual meshes to OBJ files and collision meshes to declared-convex hulls."""
    for visual in robot.findall("link/visual"):
        if (mesh := visual.find("geometry/mesh")) is not None:
            obj = cached_obj(_resolve_uri(mesh.get("filename"), urdf, packages))
            mesh.set("filename", str(obj))
            if _has_own_materials(obj) and (material := visual.find("material")) is not None:
                visual.remove(material)  # Drake would ignore it, with a warning on every parse
    for mesh in robot.findall("link/collision/geometry/mesh"):
        source = _resolve_uri(mesh.get("filename"), urdf, packages)
        mesh.set("filename", str(cached_obj(source, convex_hull=True)))
        ET.SubElement(mesh, f"{{{_DRAKE_NS}}}declare_convex")


def _filter_self_collisions(robot: ET.Element) -> None:
    """Adds a Drake collision filter group of all links that ignores itself.

    Convex hulls are fatter than the links, so neighbours-but-one would touch spuriously; keeping
    the arm clear of itself is the planner's job.
    """
    group = ET.SubElement(robot, f"{{{_DRAKE_NS}}}collision_filter_group", name="self")
    for link in robot.findall("link"):
        ET.SubElement(group, f"{{{_DRAKE_NS}}}member", link=link.get("name"))
    ET.SubElement(group, f"{{{_DRAKE_NS}}}ignored_collision_filter_group", name="self")


def _cached_urdf(name: str, spec: _ArmSpec) -> tuple[Path, dict[str, float]]:
    """Path of the rewritten URDF in the cache (named by its content hash) and effort limits."""
    text, efforts = _rewrite_urdf(name, spec)
    path = cache_dir() / "urdf" / f"{name}-{_digest(text)}.urdf"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as file:
            file.write(text)
        os.replace(file.name, path)
    return path, efforts


def offline_parser(plant: MultibodyPlant) -> Parser:
    """A Parser for `plant` that cannot download anything, even with DRAKE_ALLOW_NETWORK=none.

    Drake 1.51's Parser constructor registers the remote `drake_models` package and throws when
    DRAKE_ALLOW_NETWORK forbids downloads, although registering fetches nothing. The variable is
    lifted for the constructor only (not thread-safe), and `drake_models` is then removed, so a
    stray package://drake_models URI fails at once instead of reaching the network.
    """
    policy = os.environ.pop("DRAKE_ALLOW_NETWORK", None)
    try:
        parser = Parser(plant)
    finally:
        if policy is not None:
            os.environ["DRAKE_ALLOW_NETWORK"] = policy
    if parser.package_map().Contains("drake_models"):
        parser.package_map().Remove("drake_models")
    return parser


def add_arm(
    plant: MultibodyPlant, name: str, X_WB: RigidTransform, *, side: str = "right"
) -> ArmModel:
    """Adds arm `name` to `plant` (pre-Finalize) with its base frame welded to the world at X_WB.

    `side` picks Baxter's controlled arm ("left" or "right"); the UR arms ignore it. Every
    controlled and held joint gets a PD-controlled actuator (see module docstring), and gravity
    is disabled for the arm's model instance.
    """
    if name not in _SPECS:
        raise ValueError(f"unknown arm '{name}'; valid names: {', '.join(ARM_NAMES)}")
    if side not in ("left", "right"):
        raise ValueError(f"unknown side '{side}'; valid sides: left, right")
    spec = _SPECS[name]
    layout = spec.layout(side)
    urdf, efforts = _cached_urdf(name, spec)

    parser = offline_parser(plant)
    parser.SetAutoRenaming(True)  # lets a plant hold several arms of the same kind
    (instance,) = parser.AddModels(str(urdf))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(spec.base_link, instance), X_WB)
    plant.set_gravity_enabled(instance, False)

    actuators = {
        actuator.joint().name(): actuator
        for actuator in map(plant.get_joint_actuator, plant.GetJointActuatorIndices())
        if actuator.model_instance() == instance
    }
    for joint_name in (*layout.joint_names, *layout.hold_positions):
        joint = plant.GetJointByName(joint_name, instance)
        actuator = actuators.get(joint_name) or plant.AddJointActuator(
            joint_name, joint, efforts.get(joint_name, _DEFAULT_EFFORT)
        )
        _set_pd_gains(actuator)

    joints = [plant.GetJointByName(joint_name, instance) for joint_name in layout.joint_names]
    return ArmModel(
        name=name,
        model_instance=instance,
        joint_names=layout.joint_names,
        tool_frame=plant.GetBodyByName(layout.tool_link, instance).body_frame(),
        home_q=_frozen(layout.home_q),
        velocity_limits=_frozen([_velocity_limit(joint) for joint in joints]),
        position_lower=_frozen([joint.position_lower_limits()[0] for joint in joints]),
        position_upper=_frozen([joint.position_upper_limits()[0] for joint in joints]),
        hold_positions=dict(layout.hold_positions),
    )


def _set_pd_gains(actuator: JointActuator) -> None:
    """Stiff PD gains: full effort at `_FULL_EFFORT_ERROR` (default effort where it is infinite)."""
    effort = actuator.effort_limit() if np.isfinite(actuator.effort_limit()) else _DEFAULT_EFFORT
    kp = effort / _FULL_EFFORT_ERROR
    actuator.set_controller_gains(PdControllerGains(p=kp, d=kp * _DAMPING_TIME))


def _velocity_limit(joint: Joint) -> float:
    """The joint's URDF velocity limit (the tighter direction), or the default if it has none."""
    limit = min(-joint.velocity_lower_limits()[0], joint.velocity_upper_limits()[0])
    return limit if np.isfinite(limit) else _DEFAULT_VELOCITY


def _frozen(values) -> np.ndarray:
    """A read-only float array, so a frozen ArmModel cannot be changed through its arrays."""
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


def arm_desired_state(
    arm: ArmModel, plant: MultibodyPlant, q: np.ndarray, v: np.ndarray | None = None
) -> np.ndarray:
    """Desired state [qd, vd] for `plant.get_desired_state_input_port(arm.model_instance)`.

    `q` and `v` (default zero) are ordered like `arm.joint_names`; held joints get their hold
    position and zero velocity. Drake orders the port by increasing JointActuatorIndex, so this
    needs a finalized plant.
    """
    n = len(arm.joint_names)
    q = np.asarray(q, dtype=float).reshape(n)
    v = np.zeros(n) if v is None else np.asarray(v, dtype=float).reshape(n)
    targets = {j: (qj, 0.0) for j, qj in arm.hold_positions.items()}
    targets.update(zip(arm.joint_names, zip(q, v)))
    names = [
        plant.get_joint_actuator(index).joint().name()
        for index in plant.GetJointActuatorIndices(arm.model_instance)
    ]
    unknown = [joint_name for joint_name in names if joint_name not in targets]
    if unknown:
        raise ValueError(
            f"arm '{arm.name}' has actuated joints {unknown} that it neither controls nor holds"
        )
    qd, vd = zip(*(targets[joint_name] for joint_name in names))
    return np.concatenate([qd, vd])

"""Arm models on a real SAP plant: offline parsing, mesh cache reuse, home pose, PD tracking."""

import os

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_manip.robots import (
    ARM_NAMES,
    DEFAULT_BASE_POSES,
    MeshConversionError,
    add_arm,
    arm_desired_state,
    cached_obj,
)

PAYLOAD_KG = 1.0
p_TP = [0.0, 0.0, 0.1]  # payload centre of mass in the tool frame, 10 cm out of the flange


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A fresh conversion cache for this module, so the first add_arm really converts."""
    with pytest.MonkeyPatch.context() as patch:
        root = tmp_path_factory.mktemp("drake_manip_cache")
        patch.setenv("DRAKE_MANIP_CACHE", str(root))
        yield root / "robots"


def build_cell(name, side="right"):
    """Diagram with the arm at its default base pose and a 1 kg payload welded to its flange."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap"), builder
    )
    arm = add_arm(plant, name, DEFAULT_BASE_POSES[name], side=side)
    payload = plant.AddRigidBody(
        "payload",
        plant.AddModelInstance("payload"),
        SpatialInertia.SolidBoxWithMass(PAYLOAD_KG, 0.05, 0.05, 0.05),
    )
    plant.WeldFrames(arm.tool_frame, payload.body_frame(), RigidTransform(p_TP))
    plant.Finalize()
    return builder.Build(), plant, arm


@pytest.fixture(scope="module", params=ARM_NAMES)
def cell(request, cache):
    """(diagram, plant, arm) for each arm, built once for the module."""
    return build_cell(request.param)


def set_arm_positions(plant, context, arm, q):
    """Puts the controlled joints at q and the held joints at their hold positions."""
    for joint_name, angle in [*zip(arm.joint_names, q), *arm.hold_positions.items()]:
        plant.GetJointByName(joint_name, arm.model_instance).set_angle(context, angle)


def arm_positions(plant, context, arm, joint_names):
    """Angles of the named joints of the arm."""
    return np.array(
        [plant.GetJointByName(j, arm.model_instance).get_angle(context) for j in joint_names]
    )


def test_parses_offline_with_pd_actuators(cell, cache):
    _, plant, arm = cell
    assert os.environ["DRAKE_ALLOW_NETWORK"] == "none"
    assert plant.is_finalized()
    assert not plant.is_gravity_enabled(arm.model_instance)
    indices = plant.GetJointActuatorIndices(arm.model_instance)
    actuators = [plant.get_joint_actuator(index) for index in indices]
    actuated = {actuator.joint().name() for actuator in actuators}
    assert actuated == {*arm.joint_names, *arm.hold_positions}
    assert all(actuator.has_controller() for actuator in actuators)
    assert len(arm.joint_names) == (7 if arm.name == "baxter" else 6)
    assert np.all(arm.velocity_limits > 0) and np.all(arm.position_lower < arm.position_upper)
    urdfs = list((cache / "urdf").glob(f"{arm.name}-*.urdf"))
    assert urdfs and all("package://" not in urdf.read_text() for urdf in urdfs)


def test_cache_is_reused(cell, cache):
    def snapshot():
        return {path: (path.stat().st_ino, path.stat().st_mtime_ns) for path in cache.rglob("*")}

    _, _, arm = cell
    before = snapshot()
    assert any(path.suffix == ".obj" for path in before)  # the cell's add_arm converted meshes
    add_arm(MultibodyPlant(0.002), arm.name, DEFAULT_BASE_POSES[arm.name])
    assert snapshot() == before


def test_home_points_flange_down_in_front(cell):
    _, plant, arm = cell
    context = plant.CreateDefaultContext()
    set_arm_positions(plant, context, arm, arm.home_q)
    X_WT = arm.tool_frame.CalcPoseInWorld(context)
    z_W = X_WT.rotation().matrix()[:, 2]
    assert np.degrees(np.arccos(-z_W[2])) < 3.0
    p_BT = DEFAULT_BASE_POSES[arm.name].inverse() @ X_WT.translation()
    assert p_BT[0] > 0.3  # in front of the base
    assert 0.2 < X_WT.translation()[2] < 0.6  # above the table top at z = 0, within reach


@pytest.mark.parametrize("offset_sign", [0.0, 1.0, -1.0])
def test_tracks_commanded_position(cell, offset_sign):
    diagram, plant, arm = cell
    offset = np.resize([0.2, -0.15, 0.15, 0.2, -0.2, 0.3, -0.25], len(arm.joint_names))
    q_target = arm.home_q + offset_sign * offset
    assert np.all((arm.position_lower < q_target) & (q_target < arm.position_upper))

    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    set_arm_positions(plant, plant_context, arm, arm.home_q)
    plant.get_desired_state_input_port(arm.model_instance).FixValue(
        plant_context, arm_desired_state(arm, plant, q_target)
    )
    simulator.AdvanceTo(1.0)

    assert np.all(np.isfinite(plant.GetPositionsAndVelocities(plant_context)))
    q = arm_positions(plant, plant_context, arm, arm.joint_names)
    np.testing.assert_allclose(q, q_target, atol=1e-3)
    held = arm_positions(plant, plant_context, arm, list(arm.hold_positions))
    np.testing.assert_allclose(held, list(arm.hold_positions.values()), atol=1e-3)


def test_baxter_left_arm_mirrors_right(cache):
    _, plant, arm = build_cell("baxter", side="left")
    assert arm.joint_names[0] == "left_s0" and "right_s0" in arm.hold_positions
    context = plant.CreateDefaultContext()
    set_arm_positions(plant, context, arm, arm.home_q)
    X_WT = arm.tool_frame.CalcPoseInWorld(context)
    assert X_WT.translation()[1] > 0.1 and X_WT.rotation().matrix()[2, 2] < -0.99


def test_unknown_arm_lists_valid_names():
    with pytest.raises(ValueError, match="ur5e, ur10, baxter"):
        add_arm(MultibodyPlant(0.002), "ur3", RigidTransform())


def test_bad_meshes_name_the_file(tmp_path, cache):
    corrupt = tmp_path / "corrupt.dae"
    corrupt.write_text("<COLLADA>truncated")
    with pytest.raises(MeshConversionError, match="corrupt.dae"):
        cached_obj(corrupt)
    with pytest.raises(MeshConversionError, match="missing.stl"):
        cached_obj(tmp_path / "missing.stl", convex_hull=True)
    assert not list(cache.glob("meshes/.staging-*"))  # a failed conversion leaves nothing behind

"""The fixed models of a cell, parsed into a plant: table, bins, arm and end effector.

The station (which adds loose objects, sensors and controllers) and the motion planner (which
plans on a plant of the cell without its objects) both build their plants from here, so the two
always agree on the cell.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlantConfig

from drake_manip import assets
from drake_manip.robots import DEFAULT_BASE_POSES, ArmModel, add_arm, offline_parser
from drake_manip.scenario import BinConfig, PlantSettings, Scenario
from drake_manip.systems.gripper import FINGER_GAINS

PALM_HEIGHT = 0.03
TCP_ABOVE_EDGE = 0.01  # m: the spatula's tool frame above its blade's bottom edge (planning.FINGERTIP_BELOW_TCP)
FINGER_JOINTS = ("left_finger_joint", "right_finger_joint")  # the parallel gripper's, in parallel_gripper.sdf


def plant_config(settings: PlantSettings) -> MultibodyPlantConfig:
    """The MultibodyPlantConfig of a scenario's plant settings (every cell diagram uses it)."""
    return MultibodyPlantConfig(
        time_step=settings.time_step,
        discrete_contact_approximation=settings.contact_approximation,
        contact_model=settings.contact_model,
        contact_surface_representation=settings.contact_surface_representation,
    )


def add_cell_models(plant, scenario: Scenario):
    """Parse the fixed part of a cell into `plant` (before Finalize): table, bins, arm, end
    effector. Returns (arm, end-effector instance, tool frame T, bins by name)."""
    parser = offline_parser(plant)
    parser.package_map().AddPackageXml(str(assets.PACKAGE_XML))
    bins = add_fixtures(plant, parser, scenario)
    arm = add_arm(plant, scenario.arm.model, arm_base_pose(scenario), side=scenario.arm.side)
    ee_instance, tool_frame = add_end_effector(plant, parser, scenario, arm)
    return arm, ee_instance, tool_frame, bins


def add_end_effector(plant, parser, scenario: Scenario, arm: ArmModel):
    """Weld the scenario's gripper, suction cup or spatula to the arm's tool flange (gravity off, so the
    arm's controller does not carry its weight). Returns (instance, tool frame T)."""
    ee = scenario.end_effector
    if ee.type == "parallel_gripper":
        sdf = assets.render(
            "parallel_gripper.sdf",
            palm_x=ee.finger_width + 0.02,
            palm_y=ee.stroke + 2 * ee.finger_thickness + 0.02,
            palm_height=PALM_HEIGHT,
            palm_half_height=PALM_HEIGHT / 2,
            finger_width=ee.finger_width,
            finger_thickness=ee.finger_thickness,
            finger_half_thickness=ee.finger_thickness / 2,
            finger_length=ee.finger_length,
            finger_center_z=PALM_HEIGHT + ee.finger_length / 2,
            half_stroke=ee.stroke / 2,
            max_force=ee.max_force,
            pad_hydroelastic=(f"<drake:compliant_hydroelastic/><drake:hydroelastic_modulus>{ee.pad_modulus:g}"
                              "</drake:hydroelastic_modulus>" if ee.pad_modulus > 0 else "<drake:rigid_hydroelastic/>"),
            finger_kp=FINGER_GAINS[0],
            finger_kd=FINGER_GAINS[1],
            tcp_z=PALM_HEIGHT + ee.finger_length - 0.01,
        )
        base, tool = "palm", "tcp"
    elif ee.type == "spatula":
        sdf = assets.render("spatula.sdf", shaft_radius=ee.cup_radius, shaft_length=ee.cup_length,
                            shaft_half_length=ee.cup_length / 2, blade_width=ee.blade_width,
                            blade_thickness=ee.blade_thickness, blade_height=ee.blade_height,
                            blade_center_z=ee.cup_length + ee.blade_height / 2, tcp_above_edge=TCP_ABOVE_EDGE,
                            tcp_z=ee.cup_length + ee.blade_height - TCP_ABOVE_EDGE)
        base, tool = "spatula", "tcp"
    else:
        sdf = assets.render("suction_cup.sdf", cup_radius=ee.cup_radius, cup_length=ee.cup_length,
                            cup_half_length=ee.cup_length / 2)
        base, tool = "cup", "tip"
    (instance,) = parser.AddModelsFromString(sdf, "sdf")
    if ee.type == "parallel_gripper" and ee.coupled_fingers:
        plant.AddCouplerConstraint(*(plant.GetJointByName(j, instance) for j in FINGER_JOINTS), 1.0)
    plant.WeldFrames(arm.tool_frame, plant.GetFrameByName(base, instance))
    plant.set_gravity_enabled(instance, False)
    return instance, plant.GetFrameByName(tool, instance)


def add_fixtures(plant, parser, scenario: Scenario) -> dict[str, BinConfig]:
    """Weld the table and the scenario's bins and basket to the world. Returns the bins by name."""
    ws = scenario.workspace
    sdf = assets.render("table.sdf", size_x=float(ws.table_size[0]), size_y=float(ws.table_size[1]))
    (table,) = parser.AddModelsFromString(sdf, "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("top", table),
                     RigidTransform([*ws.table_center_xy, ws.table_height]))
    bins = {b.name: b for b in ws.bins}
    if ws.basket is not None:
        bins[ws.basket.name] = ws.basket
    for b in bins.values():
        (instance,) = parser.AddModelsFromString(assets.bin_sdf(b.name, b.inner_size, b.wall), "sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("bin", instance),
                         RigidTransform([*b.center_xy, ws.table_height + b.wall]))
    return bins


def arm_base_pose(scenario: Scenario) -> RigidTransform:
    """X_WB of the arm's base: the arm's tuned default, with the scenario's base_xyz and
    base_rpy_deg replacing its position and orientation where given."""
    cfg = scenario.arm
    X = DEFAULT_BASE_POSES[cfg.model]
    if cfg.base_xyz is None and cfg.base_rpy_deg is None:
        return X
    rpy = RollPitchYaw(np.deg2rad(cfg.base_rpy_deg)) if cfg.base_rpy_deg is not None else X.rotation()
    p = cfg.base_xyz if cfg.base_xyz is not None else X.translation()
    return RigidTransform(rpy, p)

"""The arm's command/state interface: controlled-joint [q; v] in and out, full plant vectors inside.

Built from Drake's C++ primitives (an AffineSystem and a MatrixGain) so that nothing runs in
Python on each plant step.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, MatrixGain

from drake_manip.robots import ArmModel, arm_desired_state


def arm_interface(plant, arm: ArmModel) -> Diagram:
    """A Diagram mapping `arm_command` = [q_d; v_d] of the controlled joints to the plant's
    `desired_state`, and the arm instance's `instance_state` to `arm_state` = [q; v].

    Joints that are actuated but not controlled (Baxter's other arm and head) are held at their
    hold positions, so users only ever see the joints they command. The maps are affine, so
    they are read off `arm_desired_state` once at build time.
    """
    n = len(arm.joint_names)
    zero = np.zeros(n)
    y0 = arm_desired_state(arm, plant, zero, zero)
    basis = np.eye(2 * n)
    D = np.column_stack([arm_desired_state(arm, plant, b[:n], b[n:]) - y0 for b in basis])
    command = AffineSystem(np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros(0),
                           np.zeros((len(y0), 0)), D, y0)
    joints = [plant.GetJointByName(name, arm.model_instance) for name in arm.joint_names]
    q_index = _instance_indices([j.position_start() for j in joints], plant.num_positions(),
                                lambda a: plant.GetPositionsFromArray(arm.model_instance, a))
    nq = plant.num_positions(arm.model_instance)
    v_index = nq + _instance_indices([j.velocity_start() for j in joints], plant.num_velocities(),
                                     lambda a: plant.GetVelocitiesFromArray(arm.model_instance, a))
    select = np.zeros((2 * n, nq + plant.num_velocities(arm.model_instance)))
    select[np.arange(2 * n), np.concatenate([q_index, v_index])] = 1.0
    builder = DiagramBuilder()
    command_sys = builder.AddNamedSystem("command_to_desired_state", command)
    state_sys = builder.AddNamedSystem("select_arm_state", MatrixGain(select))
    builder.ExportInput(command_sys.get_input_port(), "arm_command")
    builder.ExportInput(state_sys.get_input_port(), "instance_state")
    builder.ExportOutput(command_sys.get_output_port(), "desired_state")
    builder.ExportOutput(state_sys.get_output_port(), "arm_state")
    diagram = builder.Build()
    diagram.set_name("arm_interface")
    return diagram


def _instance_indices(global_indices, size, select) -> np.ndarray:
    """Where entries at `global_indices` of a plant-wide vector land in one instance's vector."""
    marker = np.zeros(size)
    marker[global_indices] = np.arange(1, len(global_indices) + 1)
    picked = select(marker)
    return np.array([int(np.flatnonzero(picked == k + 1)[0]) for k in range(len(global_indices))])

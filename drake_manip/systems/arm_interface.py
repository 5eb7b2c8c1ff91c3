"""The arm's command/state interface: controlled-joint [q; v] in and out, full plant vectors inside."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_manip.robots import ArmModel, arm_desired_state


class ArmInterface(LeafSystem):
    """Maps `arm_command` = [q_d; v_d] of the controlled joints to the plant's desired state, and
    the arm instance's plant state to `arm_state` = [q; v] of the controlled joints.

    Joints that are actuated but not controlled (Baxter's other arm and head) are held at their
    hold positions, so users only ever see the joints they command.
    """

    def __init__(self, plant, arm: ArmModel):
        super().__init__()
        self._plant = plant
        self._arm = arm
        n = len(arm.joint_names)
        instance_q = plant.num_positions(arm.model_instance)
        joints = [plant.GetJointByName(name, arm.model_instance) for name in arm.joint_names]
        self._q_index = _instance_indices(
            [j.position_start() for j in joints], plant.num_positions(),
            lambda a: plant.GetPositionsFromArray(arm.model_instance, a))
        self._v_index = instance_q + _instance_indices(
            [j.velocity_start() for j in joints], plant.num_velocities(),
            lambda a: plant.GetVelocitiesFromArray(arm.model_instance, a))
        instance_x = instance_q + plant.num_velocities(arm.model_instance)
        desired_size = plant.get_desired_state_input_port(arm.model_instance).size()
        self.DeclareVectorInputPort("arm_command", 2 * n)
        self.DeclareVectorInputPort("instance_state", instance_x)
        self.DeclareVectorOutputPort("desired_state", desired_size, self._calc_desired)
        self.DeclareVectorOutputPort("arm_state", 2 * n, self._calc_state)

    def _calc_desired(self, context, output: BasicVector) -> None:
        command = self.get_input_port(0).Eval(context)
        n = len(self._arm.joint_names)
        if not np.all(np.isfinite(command)):
            raise ValueError(f"arm_command must be finite, got {command}")
        output.SetFromVector(arm_desired_state(self._arm, self._plant, command[:n], command[n:]))

    def _calc_state(self, context, output: BasicVector) -> None:
        x = self.get_input_port(1).Eval(context)
        output.SetFromVector(np.concatenate([x[self._q_index], x[self._v_index]]))


def _instance_indices(global_indices, size, select) -> np.ndarray:
    """Where entries at `global_indices` of a plant-wide vector land in one instance's vector."""
    marker = np.zeros(size)
    marker[global_indices] = np.arange(1, len(global_indices) + 1)
    picked = select(marker)
    return np.array([int(np.flatnonzero(picked == k + 1)[0]) for k in range(len(global_indices))])

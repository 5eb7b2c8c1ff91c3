"""Parallel-gripper controller: a commanded opening width in, finger set points and measured width out."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class ParallelGripperController(LeafSystem):
    """Turns a width command into the two fingers' PD set points and reports the opening.

    The fingers are force-limited PD actuators in the plant (their effort limit is the grip
    force), so commanding a width smaller than an object squeezes it with at most that force.
    Input `width_command` (m); input `finger_state` = [q_left, q_right, v_left, v_right] from the
    plant; outputs `finger_desired_state` (for the plant's desired-state port) and
    `gripper_state` = [width, width rate].
    """

    def __init__(self, stroke: float):
        super().__init__()
        self._half_stroke = stroke / 2.0
        self.DeclareVectorInputPort("width_command", 1)
        self.DeclareVectorInputPort("finger_state", 4)
        self.DeclareVectorOutputPort("finger_desired_state", 4, self._calc_desired)
        self.DeclareVectorOutputPort("gripper_state", 2, self._calc_state)

    def _calc_desired(self, context, output: BasicVector) -> None:
        width = float(self.get_input_port(0).Eval(context)[0])
        if not np.isfinite(width):
            raise ValueError(f"gripper width command must be finite, got {width}")
        q = np.clip(width / 2.0, 0.0, self._half_stroke)
        output.SetFromVector([q, q, 0.0, 0.0])

    def _calc_state(self, context, output: BasicVector) -> None:
        x = self.get_input_port(1).Eval(context)
        output.SetFromVector([x[0] + x[1], x[2] + x[3]])

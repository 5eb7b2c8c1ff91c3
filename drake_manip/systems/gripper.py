"""Parallel-gripper controller: a commanded opening width in, finger set points and measured width out.

Built from Drake's C++ primitives (Saturation, MatrixGain) so nothing runs in Python per step.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Saturation

#: Each finger's PD gains in the plant (N/m, N·s/m); with its effort limit, the grip force.
FINGER_GAINS = (2000.0, 40.0)


def parallel_gripper_controller(stroke: float) -> Diagram:
    """A Diagram turning `width_command` (m) into `finger_desired_state` and reporting
    `gripper_state` = [width, width rate] from `finger_state` = [q_left, q_right, v_left, v_right].

    The fingers are force-limited PD actuators in the plant (their effort limit is the grip
    force), so commanding a width smaller than an object squeezes it with at most that force.
    Each finger's set point is half the width, clipped to the stroke.
    """
    builder = DiagramBuilder()
    clip = builder.AddNamedSystem("clip_to_stroke", Saturation([0.0], [stroke]))
    to_fingers = builder.AddNamedSystem("width_to_fingers", MatrixGain(np.array([[0.5], [0.5], [0.0], [0.0]])))
    measure = builder.AddNamedSystem("measure_width", MatrixGain(np.array([[1.0, 1.0, 0, 0], [0, 0, 1.0, 1.0]])))
    builder.Connect(clip.get_output_port(), to_fingers.get_input_port())
    builder.ExportInput(clip.get_input_port(), "width_command")
    builder.ExportInput(measure.get_input_port(), "finger_state")
    builder.ExportOutput(to_fingers.get_output_port(), "finger_desired_state")
    builder.ExportOutput(measure.get_output_port(), "gripper_state")
    diagram = builder.Build()
    diagram.set_name("parallel_gripper_controller")
    return diagram

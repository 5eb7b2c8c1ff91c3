"""EjectionGuard on a real discrete plant: it stops the simulator at the first step where a free
body is faster than its limits, says which body, and leaves slow and locked bodies alone."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_manip.ejection import MAX_SPEED_M_S, MAX_SPIN_RAD_S, EjectionGuard

STEP = 0.008


def _two_boxes():
    """A plant with two free 5 cm boxes in free fall (no geometry), its simulator and the guard."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=STEP)
    bodies = []
    for name in ("a", "b"):
        bodies.append(plant.AddRigidBody(name, SpatialInertia.SolidBoxWithMass(0.1, 0.05, 0.05, 0.05)))
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for i, body in enumerate(bodies):
        plant.SetFreeBodyPose(context, body, RigidTransform([i * 1.0, 0.0, 1.0]))
    simulator.Initialize()  # as in the envs: the guard is installed on a running simulator
    guard = EjectionGuard(plant, bodies)
    guard.install(simulator)
    return plant, bodies, simulator, context, guard


def test_slow_bodies_run_to_the_requested_time():
    _, _, simulator, _, guard = _two_boxes()
    simulator.AdvanceTo(0.2)  # free fall for 0.2 s: under 2 m/s
    assert simulator.get_context().get_time() == pytest.approx(0.2)
    assert guard.ejected(simulator.get_context()) == []


@pytest.mark.parametrize("velocity", [
    SpatialVelocity(w=[0.0, 0.0, 0.0], v=[MAX_SPEED_M_S + 1.0, 0.0, 0.0]),
    SpatialVelocity(w=[0.0, MAX_SPIN_RAD_S + 50.0, 0.0], v=[0.0, 0.0, 0.0]),
])
def test_a_body_over_a_limit_stops_the_simulator_at_the_next_step_and_is_named(velocity):
    plant, bodies, simulator, context, guard = _two_boxes()
    plant.SetFreeBodySpatialVelocity(context, bodies[1], velocity)
    simulator.AdvanceTo(1.0)
    assert simulator.get_context().get_time() == pytest.approx(STEP)
    assert guard.ejected(simulator.get_context()) == [1]


def test_a_locked_body_is_not_watched_and_speeds_under_the_limits_pass():
    plant, bodies, simulator, context, guard = _two_boxes()
    plant.SetFreeBodySpatialVelocity(context, bodies[0], SpatialVelocity(w=[0, 0, MAX_SPIN_RAD_S * 0.9],
                                                                        v=[MAX_SPEED_M_S * 0.9, 0, 0]))
    plant.SetFreeBodySpatialVelocity(context, bodies[1], SpatialVelocity(w=[0, 0, 0], v=[10.0, 0, 0]))
    bodies[1].Lock(context)
    simulator.AdvanceTo(0.05)
    assert simulator.get_context().get_time() == pytest.approx(0.05)
    assert guard.ejected(simulator.get_context()) == []


def test_limits_must_be_positive():
    plant, bodies, *_ = _two_boxes()
    with pytest.raises(ValueError, match="max_speed and max_spin must be positive"):
        EjectionGuard(plant, bodies, max_speed=0.0)

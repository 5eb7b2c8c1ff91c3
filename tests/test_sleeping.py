"""Sleeping objects on a real station: resting objects out of reach sleep (locked, their contacts
filtered), a sleeping block next to a grasp is woken and behaves as it does with sleeping off."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.primitives import run_primitive
from drake_manip.scenario import load_scenario
from drake_manip.station import build_station
from drake_manip.success import object_lifted

CUBE = 0.05
TARGET_INDEX, NEIGHBOUR_INDEX = 0, 1
TARGET, NEIGHBOUR, FAR = (0.5, 0.0), (0.5, 0.058), (0.35, -0.15)  # the neighbour 8 mm beside the target


def _cell(sleeping: bool):
    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = "cubes", 3, False
    scenario.simulator.sleeping = sleeping
    station = build_station(scenario, with_planner=True)
    simulator = station.create_simulator()
    plant_context = station.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for i, xy in enumerate([TARGET, NEIGHBOUR, FAR]):
        station.plant.SetFreeBodyPose(plant_context, station.object_body(i), RigidTransform(
            RotationMatrix(), [*xy, scenario.workspace.table_height + CUBE / 2 + 1e-4]))
    station.advance(simulator, 1.0)
    return station, simulator


def _p(station, simulator, i):
    return station.object_body(i).EvalPoseInWorld(station.plant.GetMyContextFromRoot(simulator.get_context())).translation().copy()


def _pick_and_watch(station, simulator):
    """Pick the target; return the outcome, whether the neighbour was ever awake during it, and the
    neighbour's position after."""
    awake = []
    sleeper = station.sleeper

    def watch():
        if sleeper is not None:
            awake.append(1 not in sleeper.asleep(simulator.get_context()))

    z0 = _p(station, simulator, 0)[2]
    outcome = run_primitive(station, simulator, "pick", [*TARGET, CUBE], 0.0, after_advance=watch)  # fingers along x
    return outcome, object_lifted(z0, _p(station, simulator, 0)[2]), any(awake), _p(station, simulator, 1)


@pytest.fixture(scope="module")
def both():
    return _cell(True), _cell(False)


def test_resting_objects_sleep_and_their_contacts_are_filtered(both):
    (station, simulator), (reference, reference_sim) = both
    assert station.sleeper.asleep(simulator.get_context()) == [TARGET_INDEX, NEIGHBOUR_INDEX]  # the RL cell
    # ("similar" contact) keeps one object awake: the far cube, whose table contact is all that is left.
    contacts = station.diagram.GetOutputPort("contact_results").Eval(simulator.get_context())
    everything = reference.diagram.GetOutputPort("contact_results").Eval(reference_sim.get_context())
    assert contacts.num_hydroelastic_contacts() == 1 and everything.num_hydroelastic_contacts() == 3


def test_a_sleeping_neighbour_of_a_grasp_is_woken_and_behaves_as_without_sleeping(both):
    (asleep_station, asleep_sim), (awake_station, awake_sim) = both
    assert NEIGHBOUR_INDEX in asleep_station.sleeper.asleep(asleep_sim.get_context())
    wakes = asleep_station.sleeper.wakes
    outcome, lifted, neighbour_woken, p_neighbour = _pick_and_watch(asleep_station, asleep_sim)
    reference, lifted_ref, _, p_neighbour_ref = _pick_and_watch(awake_station, awake_sim)
    assert neighbour_woken and asleep_station.sleeper.wakes > wakes
    assert outcome.result.grasped and lifted
    assert reference.result.grasped and lifted_ref
    np.testing.assert_allclose(p_neighbour, p_neighbour_ref, atol=0.005)
    np.testing.assert_allclose(_p(asleep_station, asleep_sim, 2)[:2], FAR, atol=1e-3)  # the far cube untouched

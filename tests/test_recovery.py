"""Snapshots and recovery on a real station: a NaN written into the state mid-primitive is undone and
the primitive retried; a fault on the retry too leaves the simulator where it was before."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_manip.recovery import SAFE_SPEED, SimulationFailed, check_state, run_recoverable
from drake_manip.scenario import load_scenario
from drake_manip.snapshot import Snapshot
from drake_manip.station import build_station

CUBE = 0.05


@pytest.fixture(scope="module")
def cell():
    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count, scenario.objects.drop_box = "cubes", 2, False
    station = build_station(scenario, with_planner=True)
    simulator = station.create_simulator()
    plant_context = station.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for i, xy in enumerate([(0.5, 0.05), (0.45, -0.12)]):
        station.plant.SetFreeBodyPose(plant_context, station.object_body(i),
                                      RigidTransform([*xy, scenario.workspace.table_height + CUBE / 2 + 1e-4]))
    station.advance(simulator, 0.5)
    return station, simulator


def _poison(station, simulator, after_checks: int):
    """An after_advance hook that writes NaN into cube 1's velocity at its `after_checks`-th call."""
    calls = [0]

    def hook():
        calls[0] += 1
        if calls[0] == after_checks:
            context = simulator.get_mutable_context()
            plant = station.plant
            plant_context = plant.GetMyMutableContextFromRoot(context)
            body = station.object_body(1)
            if body.is_locked(plant_context):
                body.Unlock(plant_context)
            # Past the plant's own checks (SetVelocities refuses NaN): straight into its state vector.
            state = plant_context.get_mutable_discrete_state_vector()
            state.SetAtIndex(plant.num_positions() + body.floating_velocities_start_in_v() + 3, np.nan)
    return hook, calls


def _q(station, simulator):
    return station.plant.GetPositions(station.plant.GetMyContextFromRoot(simulator.get_context())).copy()


def test_nan_mid_primitive_is_recovered_and_recorded(cell):
    station, simulator = cell
    hook, calls = _poison(station, simulator, after_checks=5)
    recoveries = []
    t0 = simulator.get_context().get_time()
    outcome = run_recoverable(station, simulator, "pick", [0.5, 0.05, CUBE], 0.0, recoveries=recoveries,
                              after_advance=hook)
    assert len(recoveries) == 1 and recoveries[0].recovered and recoveries[0].primitive == "pick"
    assert "non-finite" in recoveries[0].error or "nan" in recoveries[0].error.lower()
    assert outcome.result.status == "done" and outcome.result.grasped
    check_state(station, simulator.get_context())  # raises if anything is still NaN
    # The retry ran at SAFE_SPEED: the primitive took longer than a plain one would have from t0.
    assert outcome.result.sim_end - outcome.result.sim_start > 1.0 / SAFE_SPEED
    assert outcome.result.sim_start >= t0
    assert station.motion_planner().speed_scale == 1.0 and station.sleeper is not None  # safe mode left
    run_recoverable(station, simulator, "place", [0.5, 0.05, 0.0], 0.0, recoveries=recoveries)
    run_recoverable(station, simulator, "home", recoveries=recoveries)
    assert len(recoveries) == 1


def test_a_fault_on_the_retry_too_restores_the_state_before(cell):
    station, simulator = cell
    q_before, t_before = _q(station, simulator), simulator.get_context().get_time()
    recoveries = []
    calls = [0]

    def always():  # poisons the try and the retry alike
        calls[0] += 1
        if calls[0] % 4 == 0:
            _poison(station, simulator, 1)[0]()

    with pytest.raises(SimulationFailed, match="safe retry"):
        run_recoverable(station, simulator, "pick", [0.45, -0.12, CUBE], 0.0, recoveries=recoveries,
                        after_advance=always)
    assert len(recoveries) == 1 and not recoveries[0].recovered
    assert simulator.get_context().get_time() == t_before
    np.testing.assert_array_equal(_q(station, simulator), q_before)
    check_state(station, simulator.get_context())
    # ... and the cell goes on from there: the same pick without the fault works.
    outcome = run_recoverable(station, simulator, "pick", [0.45, -0.12, CUBE], 0.0, recoveries=recoveries)
    assert outcome.result.grasped and len(recoveries) == 1
    run_recoverable(station, simulator, "place", [0.45, -0.12, 0.0], 0.0, recoveries=recoveries)
    run_recoverable(station, simulator, "home", recoveries=recoveries)


def test_snapshot_restores_time_state_locks_and_request(cell):
    station, simulator = cell
    context = simulator.get_mutable_context()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    body = station.object_body(0)
    locked = body.is_locked(plant_context)
    snapshot = Snapshot(station, simulator)
    q, t = _q(station, simulator), context.get_time()
    request = station.diagram.GetInputPort("primitive_request").Eval(context)
    (body.Unlock if locked else body.Lock)(plant_context)
    run_recoverable(station, simulator, "pick", [0.5, 0.3, CUBE], 0.0, recoveries=[])
    snapshot.restore()
    assert context.get_time() == t and body.is_locked(plant_context) == locked
    np.testing.assert_array_equal(_q(station, simulator), q)
    assert station.diagram.GetInputPort("primitive_request").Eval(context).id == request.id

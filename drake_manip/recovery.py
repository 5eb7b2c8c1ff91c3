"""Snapshots and recovery: no run is lost to physics.

`run_recoverable` keeps a snapshot of the whole diagram context before a primitive. When the
primitive raises (a non-finite state reaching SceneGraph, a contact-solver failure, any Drake
error) or leaves a non-finite plant state, the snapshot is restored and the primitive tried once
more in the safe mode: every sleeping object awake and never put to sleep, the arm at
SAFE_SPEED of its planned speed. If the retry fails too, the snapshot is restored once more and
`SimulationFailed` raised: the caller records the attempt as a simulation failure and goes on
from the state before it. Each recovery, successful or not, is appended to the caller's list as a
`Recovery`, which results files keep.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from drake_manip.primitives import PrimitiveOutcome, run_primitive
from drake_manip.snapshot import Recovery, Snapshot

SAFE_SPEED = 0.5  # of the planned joint speeds, on a retry
T = TypeVar("T")


class SimulationFailed(RuntimeError):
    """A primitive whose simulation failed on its try and on its safe retry; the simulator is back
    at the state before it."""


def check_state(station, context) -> None:
    """Raise RuntimeError naming the bodies whose pose or velocity is not finite."""
    plant = station.plant
    x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))
    if np.all(np.isfinite(x)):
        return
    bad = sorted({plant.get_joint(j).child_body().scoped_name() for j in plant.GetJointIndices()
                  if _joint_not_finite(plant, plant.get_joint(j), x)})
    raise RuntimeError(f"non-finite plant state at t={context.get_time():.3f} s in {', '.join(bad) or 'the plant'}")


def _joint_not_finite(plant, joint, x) -> bool:
    q = x[joint.position_start():joint.position_start() + joint.num_positions()]
    v = x[plant.num_positions() + joint.velocity_start():plant.num_positions() + joint.velocity_start()
          + joint.num_velocities()]
    return not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)))


@contextlib.contextmanager
def safe_mode(station, simulator):
    """Within: nothing sleeps (sleepers woken) and the arm moves at SAFE_SPEED."""
    planner, sleeper = station.motion_planner(), station.sleeper
    station.sleeper = None
    speed, planner.speed_scale = planner.speed_scale, SAFE_SPEED * planner.speed_scale
    if sleeper is not None:
        sleeper.wake_all(simulator.get_mutable_context())
    try:
        yield
    finally:
        planner.speed_scale, station.sleeper = speed, sleeper


def recoverable(station, simulator, what: str, simulate: Callable[[], T], recoveries: list[Recovery],
                on_restore: Callable[[], None] | None = None) -> T:
    """`simulate()`, restored and retried once in `safe_mode` if it raises or leaves a non-finite
    plant state; raises SimulationFailed (the state restored) if the retry fails too. `what`
    names it in the Recovery appended to `recoveries`; `on_restore()` is called after each restore
    (for what the caller keeps outside the context)."""
    snapshot = Snapshot(station, simulator)

    def restore() -> None:
        snapshot.restore()
        if on_restore is not None:
            on_restore()

    def attempt() -> T:
        result = simulate()
        check_state(station, simulator.get_context())
        return result

    try:
        return attempt()
    except RuntimeError as error:
        first = error
    t = round(simulator.get_context().get_time(), 3)
    restore()
    try:
        with safe_mode(station, simulator):
            result = attempt()
    except RuntimeError as error:
        restore()
        recoveries.append(Recovery(what, f"{first}; on the safe retry: {error}", False, t))
        raise SimulationFailed(f"{what}: {first}; on the safe retry: {error}") from error
    recoveries.append(Recovery(what, str(first), True, t))
    return result


def run_recoverable(station, simulator, primitive: str, p_W=(0.0, 0.0, 0.0), theta: float = 0.0, *,
                    recoveries: list[Recovery], after_advance: Callable[[], None] | None = None,
                    on_restore: Callable[[], None] | None = None, **kwargs) -> PrimitiveOutcome:
    """`run_primitive` made `recoverable` (the retry plans the request afresh, at SAFE_SPEED)."""
    return recoverable(station, simulator, primitive, lambda: run_primitive(
        station, simulator, primitive, p_W, theta, after_advance=after_advance, **kwargs), recoveries, on_restore)

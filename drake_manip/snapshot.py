"""A snapshot of a station's simulator to go back to, and the record of one recovery made with it."""

from __future__ import annotations

import dataclasses as dc


@dc.dataclass(frozen=True)
class Recovery:
    """One primitive (or spawn) whose simulation failed: the error, whether the retry worked, when."""

    primitive: str
    error: str
    recovered: bool
    sim_time: float


def recovery_records(recoveries: list[Recovery]) -> list[dict]:
    """The recoveries as results files and env `info` keep them."""
    return [dc.asdict(r) for r in recoveries]


class Snapshot:
    """What a station's simulator needs to go back to a moment: time, discrete and abstract state
    (plant, planner, end effector), which joints and bodies are locked, and the primitive request in
    force. Cloning the whole context would copy SceneGraph's geometry and render engines too
    (0.29 s in a 10-object cell, against well under a millisecond for this); collision filters,
    which only sleeping changes, are put right by the sleeper on restore."""

    def __init__(self, station, simulator):
        self._station, self._simulator = station, simulator
        context = simulator.get_context()
        self._time = context.get_time()
        self._discrete = context.get_discrete_state().Clone()
        self._abstract = context.get_abstract_state().Clone()
        plant = station.plant
        plant_context = plant.GetMyContextFromRoot(context)
        self._joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
        self._locked = [joint.is_locked(plant_context) for joint in self._joints]
        diagram = station.diagram
        self._request = (diagram.GetInputPort("primitive_request").Eval(context)
                         if diagram.HasInputPort("primitive_request") else None)

    def restore(self) -> None:
        """Put the simulator back where the snapshot was taken."""
        context = self._simulator.get_mutable_context()
        plant_context = self._station.plant.GetMyMutableContextFromRoot(context)
        for joint, locked in zip(self._joints, self._locked):  # before the state: locking zeroes velocities
            if locked and not joint.is_locked(plant_context):
                joint.Lock(plant_context)
            elif not locked and joint.is_locked(plant_context):
                joint.Unlock(plant_context)
        context.SetTime(self._time)
        context.get_mutable_discrete_state().SetFrom(self._discrete)
        context.get_mutable_abstract_state().SetFrom(self._abstract)
        if self._request is not None:
            self._station.diagram.GetInputPort("primitive_request").FixValue(context, self._request)
        if self._station.sleeper is not None:
            self._station.sleeper.resync(context)
        self._simulator.Initialize()

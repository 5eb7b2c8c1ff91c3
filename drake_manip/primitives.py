"""Run one primitive on a station simulator and return how it ended: the one path scripts,
environments and tests share."""

from __future__ import annotations

import dataclasses as dc
import itertools
import time
from collections.abc import Callable

import numpy as np

from drake_manip.planning import PRE_HEIGHT, PUSH_LENGTH, PrimitiveRequest
from drake_manip.station import CHECK_PERIOD
from drake_manip.systems.planner import PrimitiveResult

_ids = itertools.count(1)


@dc.dataclass(frozen=True)
class PrimitiveOutcome:
    """The planner's result plus the wall time spent, split into planning and simulation."""

    result: PrimitiveResult
    wall_time: float
    sim_wall_time: float


def run_primitive(station, simulator, primitive: str, p_W=(0.0, 0.0, 0.0), theta: float = 0.0,
                  *, timeout: float = 30.0, after_advance: Callable[[], None] | None = None,
                  symmetric: bool = True, push_length: float = PUSH_LENGTH,
                  pre_height: float = PRE_HEIGHT, normal_W=None) -> PrimitiveOutcome:
    """Send one request to a station built `with_planner=True` and simulate until it ends.

    `timeout` is in simulated seconds; a primitive still running then raises RuntimeError.
    `after_advance` is called after every `AdvanceTo`, which a simulator monitor may have ended
    early (see `drake_manip.ejection`), to act on the state there. `symmetric`, `push_length`,
    `pre_height` and `normal_W` go to the request (`PrimitiveRequest`).
    """
    diagram = station.diagram
    if not diagram.HasInputPort("primitive_request"):
        raise ValueError("run_primitive needs a station built with build_station(..., with_planner=True)")
    context = simulator.get_mutable_context()
    request = PrimitiveRequest(primitive, tuple(float(v) for v in p_W), float(theta), next(_ids), symmetric,
                               float(push_length), float(pre_height),
                               None if normal_W is None else tuple(float(v) for v in normal_W))
    diagram.GetInputPort("primitive_request").FixValue(context, request)
    result_port = diagram.GetOutputPort("primitive_result")
    t_start, wall_start = context.get_time(), time.perf_counter()
    while True:
        simulator.AdvanceTo(context.get_time() + CHECK_PERIOD)
        if after_advance is not None:
            after_advance()
        station.between_advances(context)
        result = result_port.Eval(context)
        if result.id == request.id and result.status != "running":
            break
        if context.get_time() - t_start > timeout:
            raise RuntimeError(f"{primitive} still running after {timeout} s of simulated time")
    wall = time.perf_counter() - wall_start
    return PrimitiveOutcome(result, wall, wall - result.plan_wall_time)


def tool_position(station, context) -> np.ndarray:
    """p_WT: where the tool frame is now."""
    plant_context = station.plant.GetMyContextFromRoot(context)
    return station.tool_frame.CalcPoseInWorld(plant_context).translation()

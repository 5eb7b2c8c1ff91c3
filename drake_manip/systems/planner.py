"""Primitive planner system: a push / pick / place request in, arm and end-effector commands out."""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_manip.planning import MotionPlanner, Phase, PlanningError, PrimitiveRequest

UPDATE_PERIOD = 0.01
GRASP_MIN_WIDTH = 0.004
#: rad: a joint this far from where its phase ends, when the phase ends, did not follow the path:
#: in 2 greedy stacking episodes phases ended within 0.042 rad, and the pick that stalled 17 cm
#: above a cube ended 0.25 rad short.
OFF_PATH = 0.1
#: m/s and s: a phase `until="still"` ends once the fingers move slower than STILL_SPEED, at least
#: STILL_AFTER into it. Closing on RL-cell blocks, the fingers had slowed under 3 mm/s 0.15-0.21 s in
#: (and stayed so); one sliding off a block's edge still moved at 15 mm/s 0.4 s in.
STILL_SPEED = 0.003
STILL_AFTER = 0.15


@dc.dataclass(frozen=True)
class PrimitiveResult:
    """How a primitive ended: "running", "done", "infeasible" (arm never moved) or "failed".

    `message` also names each phase the arm ended more than OFF_PATH from (blocked, not
    following its path), though the primitive still ran to its end. `grasped` is what a robot observes: the gripper stopped before fully closing, or the suction
    cup sealed. `ik_solves`/`ik_time` and `plan_wall_time` say what planning cost.
    """

    id: int = 0
    primitive: str = ""
    status: str = "done"
    message: str = ""
    grasped: bool = False
    gripper_width: float = 0.0
    sim_start: float = 0.0
    sim_end: float = 0.0
    ik_solves: int = 0
    ik_time: float = 0.0
    plan_wall_time: float = 0.0


@dc.dataclass(frozen=True)
class _Execution:
    """What the planner is doing: the phases left, when the current one started, the hold pose."""

    result: PrimitiveResult
    phases: tuple[Phase, ...] = ()
    phase_start: float = 0.0
    q_hold: np.ndarray | None = None
    ee_command: float = 0.0
    ee_measured: float = 0.0  # the gripper width when the current phase started (its ee_ramp's origin)
    off_path: tuple[str, ...] = ()  # the phases the arm ended away from their path, said in the result

    def __post_init__(self):
        if self.q_hold is not None:
            self.q_hold.flags.writeable = False

    def __deepcopy__(self, memo) -> "_Execution":
        """Itself: an execution is never changed in place (updates make a new one), and Drake clones
        abstract state at every plant step, where a deep copy of the phases' trajectories took
        18 % of an arm motion's py-spy samples."""
        return self


class PrimitivePlanner(LeafSystem):
    """Plans each new request (by `id`) from the measured arm state and plays its phases.

    Inputs: `primitive_request` (PrimitiveRequest), `arm_state` ([q; v]), `end_effector_state`.
    Outputs: `arm_command` ([q_d; v_d]), `end_effector_command`, `busy`, `primitive_result`.
    An infeasible request leaves the arm holding where it is; the next request works as usual.
    The outputs depend only on the execution state, so Drake caches them and the commands are
    sampled at the 100 Hz update, like a real arm controller's command rate.
    """

    def __init__(self, planner: MotionPlanner, q_initial: np.ndarray, ee_initial: float):
        super().__init__()
        self._planner = planner
        self._suction = planner.scenario.end_effector.type == "suction"
        n = len(q_initial)
        self._n = n
        self.DeclareAbstractInputPort("primitive_request", AbstractValue.Make(PrimitiveRequest("home")))
        self.DeclareVectorInputPort("arm_state", 2 * n)
        self.DeclareVectorInputPort("end_effector_state", 3 if self._suction else 2)
        initial = _Execution(PrimitiveResult(), q_hold=np.array(q_initial, float), ee_command=ee_initial)
        self._exec = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD, 0.0, self._update)
        self.DeclareVectorOutputPort("arm_command", 2 * n, self._calc_arm, {self.abstract_state_ticket(self._exec)})
        self.DeclareVectorOutputPort("end_effector_command", 1, self._calc_ee,
                                     {self.abstract_state_ticket(self._exec)})
        self.DeclareVectorOutputPort("busy", 1, self._calc_busy, {self.abstract_state_ticket(self._exec)})
        self.DeclareAbstractOutputPort("primitive_result", lambda: AbstractValue.Make(PrimitiveResult()),
                                       self._calc_result, {self.abstract_state_ticket(self._exec)})

    @property
    def motion_planner(self) -> MotionPlanner:
        """The planner of the primitives' paths (its `speed_scale` applies to the next request)."""
        return self._planner

    def _state(self, context) -> _Execution:
        return context.get_abstract_state(self._exec).get_value()

    def _update(self, context, state) -> None:
        ex = self._state(context)
        t = context.get_time()
        request = self.get_input_port(0).Eval(context)
        if request.id > 0 and request.id != ex.result.id:
            ex = self._start(request, t, self.get_input_port(1).Eval(context)[: self._n], ex,
                             float(self.get_input_port(2).Eval(context)[0]))
        elif ex.phases:
            ex = self._advance(context, ex, t)
        state.get_mutable_abstract_state(self._exec).set_value(ex)

    def _start(self, request: PrimitiveRequest, t: float, q_now: np.ndarray, ex: _Execution,
               ee_measured: float) -> _Execution:
        t0 = time.perf_counter()
        base = PrimitiveResult(id=request.id, primitive=request.primitive, status="running", sim_start=t)
        try:
            plan = self._planner.plan(request, q_now)
        except PlanningError as e:
            result = dc.replace(base, status="infeasible", message=str(e), sim_end=t,
                                plan_wall_time=time.perf_counter() - t0)
            return _Execution(result, q_hold=q_now.copy(), ee_command=ex.ee_command)
        result = dc.replace(base, ik_solves=plan.ik_solves, ik_time=plan.ik_time,
                            plan_wall_time=time.perf_counter() - t0)
        return self._enter(_Execution(result, tuple(plan.phases), t, q_now.copy(), ex.ee_command), t, ee_measured)

    def _enter(self, ex: _Execution, t: float, ee_measured: float) -> _Execution:
        """Start the first remaining phase at time t (the gripper measuring `ee_measured`)."""
        phase = ex.phases[0]
        ee = ex.ee_command if phase.ee_command is None else phase.ee_command
        if phase.ee_ramp is not None:
            ee = ee_measured + phase.ee_ramp[0]
        return dc.replace(ex, phase_start=t, ee_command=ee, ee_measured=ee_measured)

    def _advance(self, context, ex: _Execution, t: float) -> _Execution:
        phase = ex.phases[0]
        tau = t - ex.phase_start
        ee_state = self.get_input_port(2).Eval(context)
        stopped_early = (phase.until == "sealed" and ee_state[0] > 0.5) or (
            phase.until == "still" and tau >= STILL_AFTER and abs(ee_state[1]) < STILL_SPEED)
        if tau < phase.trajectory.end_time() and not stopped_early:
            if phase.ee_ramp is None:
                return ex
            start, end = phase.ee_ramp
            return dc.replace(ex, ee_command=ex.ee_measured + start + (end - start) * tau / phase.trajectory.end_time())
        q_end = phase.trajectory.value(min(tau, phase.trajectory.end_time())).ravel()
        ex = self._check_path(context, ex, phase.name, q_end)
        rest = ex.phases[1:]
        if phase.then is not None:
            if not stopped_early:
                return self._finish(ex, t, q_end, ee_state, "failed", f"{phase.name}: condition never met")
            try:
                rest = (phase.then(q_end),) + rest
            except PlanningError as e:
                return self._finish(ex, t, q_end, ee_state, "failed", str(e))
        if not rest:
            return self._finish(ex, t, q_end, ee_state, "done", "")
        return self._enter(dc.replace(ex, phases=rest, q_hold=q_end), t, float(ee_state[0]))

    def _check_path(self, context, ex: _Execution, phase: str, q_end: np.ndarray) -> _Execution:
        """`ex` noting the phase if the measured arm ended more than OFF_PATH from q_end."""
        error = np.abs(self.get_input_port(1).Eval(context)[: self._n] - q_end)
        joint = int(np.argmax(error))
        if error[joint] <= OFF_PATH:
            return ex
        note = f"{phase}: the arm ended {error[joint]:.2f} rad from its path at joint {joint + 1} (blocked?)"
        return dc.replace(ex, off_path=ex.off_path + (note,))

    def _finish(self, ex, t, q_end, ee_state, status, message) -> _Execution:
        if self._suction:
            grasped, width = bool(ee_state[0] > 0.5), 0.0
        else:
            width = float(ee_state[0])
            grasped = ex.ee_command < GRASP_MIN_WIDTH and width > GRASP_MIN_WIDTH
        message = "; ".join(filter(None, (*ex.off_path, message)))
        result = dc.replace(ex.result, status=status, message=message, sim_end=t, grasped=grasped,
                            gripper_width=width)
        return _Execution(result, (), t, q_end, ex.ee_command)

    def _calc_arm(self, context, output: BasicVector) -> None:
        ex = self._state(context)
        if ex.phases:
            traj = ex.phases[0].trajectory
            tau = min(context.get_time() - ex.phase_start, traj.end_time())
            q = traj.value(tau).ravel()
            v = traj.EvalDerivative(tau, 1).ravel() if tau < traj.end_time() else np.zeros(self._n)
        else:
            q, v = ex.q_hold, np.zeros(self._n)
        output.SetFromVector(np.concatenate([q, v]))

    def _calc_ee(self, context, output: BasicVector) -> None:
        output.SetFromVector([self._state(context).ee_command])

    def _calc_busy(self, context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self._state(context).phases else 0.0])

    def _calc_result(self, context, output) -> None:
        output.set_value(self._state(context).result)

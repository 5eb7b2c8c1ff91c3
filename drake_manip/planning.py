"""Motion planning for the push / pick / place primitives: IK keyframes and timed joint paths.

A `MotionPlanner` owns a plant of the cell without its loose objects (fixtures, arm, end
effector), solves Drake `InverseKinematics` for top-down tool poses with yaw θ, and turns
keyframes into joint trajectories: rest-to-rest cubics within the arm's velocity limits for free
moves and (at half speed) carries, or with `end_effector.time_optimal_carry` the time-optimal move
within the velocity limits and a low acceleration for a carry (a trapezoid in path speed, what
Toppra gives on a straight path with box limits), and rest-to-rest splines through Cartesian IK
chains. Straight-line
Cartesian segments (approach, push, retreat) are IK chains at short spacing, each seeded by the
previous solution. Primitive geometry follows the dissertation's chapter 6 (push 10 cm along θ, or
`PrimitiveRequest.push_length`; pick 3 cm below).
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial

from drake_manip.cell import add_cell_models
from drake_manip.scenario import EndEffectorConfig, Scenario
from drake_manip.systems.gripper import FINGER_GAINS

PRIMITIVES = ("push", "pick", "place", "home")
PUSH_LENGTH = 0.10
PUSH_ABOVE = 0.01            # m: a push's fingertips (or blade edge) this far above the given surface
PRE_HEIGHT = 0.15
LINE_STEP = 0.025
LINE_MAX_JUMP = 0.5          # rad, the most any joint may move between two IK points of a line
LINE_RESEED_NUDGE = 1e-3     # rad added to every joint of a line step's seed on its second try
TABLE_CLEARANCE = 0.005
THIN_OBJECT_HEIGHT = 0.015  # m: a surface lower than this over the table is a thin object's (see thin_pick_clearance)
PLACE_FINGERTIP_HEIGHT = 0.02  # a place stops with the fingertips this far above the given surface
FINGERTIP_BELOW_TCP = 0.01
CARTESIAN_SPEED = 0.4
SPEED_FRACTION = 0.9
CARRY_SPEED_FRACTION = 0.5  # of the free-move speed while holding: a quarter of the acceleration
# rad/s², every joint's limit on a time-optimal carry: the peak of the half-speed cubic on a 1.3 rad
# carry, at which held objects no longer slipped out of the grasping cell's gripper on the way.
CARRY_ACCELERATION = 4.0
MIN_MOVE_S = 0.3            # s: no joint move is shorter
MID_HEIGHT_MARGIN = 0.01    # pick_to_mid_height: fingertips this far below half the surface height
FINGER_ROOT_CLEARANCE = 0.015  # ... but the surface never closer than this to the palm
RELEASE_CLEARANCE = 0.01    # easing off (release_time > 0) ends with the set point this far wider than held


class PlanningError(RuntimeError):
    """A primitive that cannot be planned: unreachable pose, out of bounds or bad request."""


@dc.dataclass(frozen=True)
class PrimitiveRequest:
    """One primitive: type, a world point (x, y, surface z there) and the tool yaw θ (rad).

    For a gripper θ is the direction the fingers open along (pick, place) or the push direction.
    `id` tells the planner system a new request from a repeated one. `symmetric`: the tool may
    take yaw θ + π instead where that is nearer (a gripper, or a suction cup whose held object's
    turn does not matter); False holds θ exactly, so a suction place turns the object by the
    change of θ from its pick. `push_length`: how far a push goes along θ (m; the dissertation's
    10 cm by default, Ravens' push from a start to an end point gives its own). `pre_height`: how
    far above its points the tool approaches and retreats (m; manipulating-rope's is low, so a
    lifted bead does not lift the whole rope). `normal_W`: for a suction pick, the surface normal
    at p_W (a unit vector with positive z): the cup approaches along it and meets the surface
    head-on, so it seals on a tilted face beyond its seal cone; None comes straight down.
    """

    primitive: str
    p_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta: float = 0.0
    id: int = 0
    symmetric: bool = True
    push_length: float = PUSH_LENGTH
    pre_height: float = PRE_HEIGHT
    normal_W: tuple[float, float, float] | None = None


@dc.dataclass
class Phase:
    """A timed joint path with the end-effector command held during it.

    `until` names a condition that ends it early ("sealed": the suction cup sealed; "still": the
    gripper's fingers stopped, see `systems.planner.STILL_SPEED`); `then`
    builds the following phase from the joint configuration where this one stopped. `ee_ramp`
    (start, end) instead moves the command linearly over the phase between these offsets from the
    gripper width measured when it starts.
    """

    trajectory: PiecewisePolynomial
    ee_command: float | None  # None: keep the previous command
    name: str
    until: str | None = None
    then: object | None = None
    ee_ramp: tuple[float, float] | None = None


@dc.dataclass
class Plan:
    """The phases of one primitive plus what planning cost."""

    request: PrimitiveRequest
    phases: list[Phase]
    ik_solves: int
    ik_time: float


def tcp_height(fingertip_z, z_table: float, clearance=TABLE_CLEARANCE):
    """TCP height for fingertips at `fingertip_z`, never closer than `clearance` to the table
    (works on arrays too, for labelling many candidate grasps at once)."""
    return np.maximum(fingertip_z, z_table + clearance) + FINGERTIP_BELOW_TCP


def pick_tcp_height(z_surface, z_table: float, gripper: EndEffectorConfig):
    """Where a pick puts the TCP over a surface at `z_surface`: fingertips `gripper.pick_depth`
    below it or, with `pick_to_mid_height`, at least MID_HEIGHT_MARGIN below half its height above
    the table (fingers closing above a round object's widest part squeeze it out), but never
    deeper than the finger length less FINGER_ROOT_CLEARANCE, and no nearer the table than
    TABLE_CLEARANCE (the gripper's `thin_pick_clearance` on a thin object)."""
    z_surface = np.asarray(z_surface, dtype=float)
    depth = np.full_like(z_surface, gripper.pick_depth)
    if gripper.pick_to_mid_height:
        mid = 0.5 * (z_surface - z_table) + MID_HEIGHT_MARGIN
        depth = np.maximum(depth, np.minimum(mid, gripper.finger_length - FINGER_ROOT_CLEARANCE))
    clearance = TABLE_CLEARANCE
    if gripper.thin_pick_clearance is not None:
        clearance = np.where(z_surface - z_table < THIN_OBJECT_HEIGHT, gripper.thin_pick_clearance, TABLE_CLEARANCE)
    return tcp_height(z_surface - depth, z_table, clearance)


def R_WT_top_down(theta: float) -> RotationMatrix:
    """Tool pointing down (z_T = -z_W) with its finger axis y_T along (cos θ, sin θ, 0)."""
    return RotationMatrix(RollPitchYaw(0, 0, theta + np.pi / 2)).multiply(
        RotationMatrix.MakeXRotation(np.pi))


def R_WT_facing(normal_W, theta: float) -> RotationMatrix:
    """Tool pointing against the unit `normal_W` (z_T = -normal): the top-down pose of yaw θ tilted
    by the smallest turn that takes +z_W onto the normal."""
    n = np.asarray(normal_W, dtype=float)
    axis = np.cross([0.0, 0.0, 1.0], n)
    angle = float(np.arctan2(np.linalg.norm(axis), n[2]))
    if angle < 1e-9:
        return R_WT_top_down(theta)
    tilt = RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis)))
    return tilt.multiply(R_WT_top_down(theta))


def build_arm_plant(scenario: Scenario):
    """A plant of the fixtures, arm and end effector only (no loose objects), for planning."""
    plant = MultibodyPlant(0.0)
    arm, ee_instance, tool_frame, _ = add_cell_models(plant, scenario)
    plant.Finalize()
    return plant, arm, ee_instance, tool_frame


class MotionPlanner:
    """Plans primitives for one scenario's arm; reused across requests (IK plant built once)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.plant, self.arm, _, self.tool_frame = build_arm_plant(scenario)
        self._context = self.plant.CreateDefaultContext()
        self._joints = [self.plant.GetJointByName(n, self.arm.model_instance) for n in self.arm.joint_names]
        self._q_index = np.array([j.position_start() for j in self._joints])
        self._q_fixed = self.plant.GetPositions(self._context).copy()
        for name, q in self.arm.hold_positions.items():
            joint = self.plant.GetJointByName(name, self.arm.model_instance)
            self._q_fixed[joint.position_start()] = q
        ee = scenario.end_effector
        self._open = ee.stroke if ee.type == "parallel_gripper" else 0.0
        self._suction = ee.type == "suction"
        self._z_table = scenario.workspace.table_height
        self._vmax = np.asarray(self.arm.velocity_limits) * SPEED_FRACTION
        q0 = scenario.arm.initial_q
        self.home_q = np.array(q0 if q0 is not None else self.arm.home_q, dtype=float)
        self.ik_solves = 0
        self.ik_time = 0.0
        self._keyframe_seed = self.home_q
        seed = scenario.arm.keyframe_seed
        self._first_seed = None if seed is None else np.array(seed, dtype=float)
        self._symmetric = True  # the request's, while `plan` builds its phases
        self._push_length = PUSH_LENGTH  # likewise
        self._pre_height = PRE_HEIGHT
        self._normal = None
        self.speed_scale = 1.0  # every timed path's speed is scaled by this (recovery's safe retry slows it)

    # ---- kinematics -------------------------------------------------------------------------
    def _full_q(self, q_arm: np.ndarray) -> np.ndarray:
        q = self._q_fixed.copy()
        q[self._q_index] = q_arm
        return q

    def tool_pose(self, q_arm: np.ndarray) -> RigidTransform:
        """X_WT of the tool frame at arm configuration q."""
        self.plant.SetPositions(self._context, self._full_q(q_arm))
        return self.tool_frame.CalcPoseInWorld(self._context)

    def solve_pose(self, p_WT, theta: float, q_seed: np.ndarray, *, symmetric: bool = True):
        """Arm q putting the tool at p_WT pointing down with yaw θ (or θ + π when symmetric),
        nearest the seed; None when IK finds no solution."""
        best = None
        yaws = (theta, theta + np.pi) if symmetric else (theta,)
        for yaw in yaws:
            q = self.solve_tool_pose(np.asarray(p_WT, dtype=float), R_WT_top_down(yaw), q_seed)
            if q is not None and (best is None or np.linalg.norm(q - q_seed) < np.linalg.norm(best - q_seed)):
                best = q
        return best

    def solve_tool_pose(self, p_WT, R_WT, q_seed):
        """Arm q putting the tool frame at (p_WT, R_WT) within 0.5 mm / 0.5°, nearest the seed;
        None when IK finds no solution."""
        t0 = time.perf_counter()
        ik = InverseKinematics(self.plant, with_joint_limits=True)
        q = ik.q()
        prog = ik.prog()
        W = self.plant.world_frame()
        ik.AddPositionConstraint(self.tool_frame, np.zeros(3), W, p_WT - 5e-4, p_WT + 5e-4)
        ik.AddOrientationConstraint(W, R_WT, self.tool_frame, RotationMatrix(), np.deg2rad(0.5))
        fixed = np.setdiff1d(np.arange(self.plant.num_positions()), self._q_index)
        if len(fixed):
            prog.AddBoundingBoxConstraint(self._q_fixed[fixed], self._q_fixed[fixed], q[fixed])
        seed = self._full_q(q_seed)
        prog.AddQuadraticErrorCost(np.eye(len(self._q_index)), q_seed, q[self._q_index])
        prog.SetInitialGuess(q, seed)
        result = Solve(prog)
        self.ik_solves += 1
        self.ik_time += time.perf_counter() - t0
        if not result.is_success():
            return None
        return result.GetSolution(q)[self._q_index]

    def line(self, q_start: np.ndarray, p_from, p_to, R_WT: RotationMatrix | None = None) -> list[np.ndarray] | None:
        """IK chain along the straight segment p_from → p_to, the tool held at `R_WT` (None:
        pointing down at the start's yaw)."""
        p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
        R_WT = R_WT if R_WT is not None else R_WT_top_down(_yaw_of(self.tool_pose(q_start)))
        n = max(1, int(np.ceil(np.linalg.norm(p_to - p_from) / LINE_STEP)))
        qs = [q_start]
        for s in np.linspace(0, 1, n + 1)[1:]:
            q = self._line_step(p_from + s * (p_to - p_from), R_WT, qs[-1])
            if q is None:
                return None
            qs.append(q)
        return qs

    def _line_step(self, p_WT, R_WT: RotationMatrix, q_prev: np.ndarray) -> np.ndarray | None:
        """The next q of an IK chain, within LINE_MAX_JUMP of q_prev in every joint; None if none.

        Seeded at q_prev itself, SNOPT can leave for another IK branch: an IK solution nearest
        its seed sits on the edge of the orientation tolerance, and started there SNOPT sometimes
        takes a large step (it did on the first step of a pick lift retracing its approach). A seed nudged
        LINE_RESEED_NUDGE off q_prev does not, so that is the second try."""
        for seed in (q_prev, q_prev + LINE_RESEED_NUDGE):
            q = self.solve_tool_pose(p_WT, R_WT, seed)
            if q is not None and np.max(np.abs(q - q_prev)) <= LINE_MAX_JUMP:
                return q
        return None

    # ---- timing -----------------------------------------------------------------------------
    def joint_move(self, q_from: np.ndarray, q_to: np.ndarray, speed: float = 1.0) -> PiecewisePolynomial:
        """A rest-to-rest cubic in joint space whose peak speed (1.5× mean) is `speed` times the
        limits.

        Free moves keep the cubic: the time-optimal move at the cubic's own peak acceleration
        (16 rad/s² on a 1.3 rad move) is 8 % shorter, but in the RL cell it made each step of
        those moves costlier and an env step slower overall (0.80 s against 0.43 s median)."""
        duration = max(MIN_MOVE_S, 1.5 * float(np.max(np.abs(q_to - q_from) / (speed * self._vmax))))
        return _rest_to_rest([0.0, duration / self.speed_scale], [q_from, q_to])

    def carry_move(self, q_from: np.ndarray, q_to: np.ndarray) -> PiecewisePolynomial:
        """The time-optimal rest-to-rest straight move q_from → q_to within the velocity limits
        and CARRY_ACCELERATION on every joint: constant acceleration, a cruise at the limit speed
        where it is reached, constant deceleration. At the same peak acceleration it is 18 %
        shorter than a cubic, whose acceleration peaks only at its ends. It lasts at least
        MIN_MOVE_S and is slowed by `speed_scale`."""
        q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
        dq = q_to - q_from
        span = np.abs(dq)
        moving = span > 1e-12
        if not moving.any():
            return _rest_to_rest([0.0, MIN_MOVE_S / self.speed_scale], [q_from, q_to])
        # Along q(s) = q_from + s·dq, s in [0, 1]: the path speed and acceleration the joints allow.
        sdot_max = float(np.min(self._vmax[moving] / span[moving]))
        sddot = float(np.min(CARRY_ACCELERATION / span[moving]))
        t_acc = sdot_max / sddot
        if sdot_max * t_acc >= 1.0:  # the limit speed is never reached: accelerate half way
            t_acc = float(np.sqrt(1.0 / sddot))
            breaks, s, sdot = [0.0, t_acc, 2 * t_acc], [0.0, 0.5, 1.0], [0.0, sddot * t_acc, 0.0]
        else:
            end = 1.0 / sdot_max + t_acc
            ramp = 0.5 * sddot * t_acc**2
            breaks, s, sdot = [0.0, t_acc, end - t_acc, end], [0.0, ramp, 1.0 - ramp, 1.0], [0.0, sdot_max, sdot_max, 0.0]
        stretch = max(1.0, MIN_MOVE_S / breaks[-1]) / self.speed_scale
        Q = q_from[:, None] + dq[:, None] * np.array(s)[None, :]
        Qdot = dq[:, None] * np.array(sdot)[None, :] / stretch
        # A cubic Hermite segment through the ends' positions and velocities is the quadratic itself.
        return PiecewisePolynomial.CubicHermite(np.array(breaks) * stretch, Q, Qdot)

    def cartesian_path(self, qs: list[np.ndarray], length: float) -> PiecewisePolynomial:
        """Timed path through an IK chain at about CARTESIAN_SPEED along the line."""
        duration = max(0.3, length / CARTESIAN_SPEED,
                       1.5 * float(np.max(np.abs(qs[-1] - qs[0]) / self._vmax)))
        return _rest_to_rest(np.linspace(0.0, duration / self.speed_scale, len(qs)), qs)

    @staticmethod
    def hold(q: np.ndarray, duration: float) -> PiecewisePolynomial:
        """Stand still at q for `duration` seconds (gripper closing, settling)."""
        return PiecewisePolynomial.ZeroOrderHold([0.0, duration], np.column_stack([q, q]))

    # ---- primitives -------------------------------------------------------------------------
    def plan(self, request: PrimitiveRequest, q_now: np.ndarray) -> Plan:
        """The phases of `request` from configuration q_now; PlanningError when infeasible."""
        if request.primitive not in PRIMITIVES:
            raise PlanningError(f"unknown primitive {request.primitive!r}; expected one of {PRIMITIVES}")
        p = np.asarray(request.p_W, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or not np.isfinite(request.theta):
            raise PlanningError(f"request position/yaw must be finite, got {request.p_W}, {request.theta}")
        if not (np.isfinite(request.push_length) and request.push_length > 0):
            raise PlanningError(f"push_length must be a positive length in m, got {request.push_length}")
        if not (np.isfinite(request.pre_height) and request.pre_height > 0):
            raise PlanningError(f"pre_height must be a positive height in m, got {request.pre_height}")
        if request.normal_W is not None and not (
                np.all(np.isfinite(request.normal_W)) and abs(np.linalg.norm(request.normal_W) - 1) < 1e-6
                and request.normal_W[2] > 0):
            raise PlanningError(f"normal_W must be a unit vector with positive z, got {request.normal_W}")
        solves0, time0 = self.ik_solves, self.ik_time
        builder = getattr(self, f"_plan_{request.primitive}")
        q_now = np.asarray(q_now, dtype=float)
        self._symmetric = request.symmetric
        self._push_length = request.push_length
        self._pre_height = request.pre_height
        self._normal = None if request.normal_W is None else np.asarray(request.normal_W, dtype=float)
        # Keyframes are solved from the current configuration (or the scenario's keyframe seed)
        # first, then from the arm's own home over the workspace: from the parked pose IK can
        # land on a wrist branch whose straight approach or lift lines are not reachable.
        first = q_now if self._first_seed is None else self._first_seed
        for self._keyframe_seed in (first, np.asarray(self.arm.home_q, dtype=float)):
            try:
                phases = builder(p, float(request.theta), q_now)
                break
            except PlanningError:
                if self._keyframe_seed is not first:
                    raise
        return Plan(request, phases, self.ik_solves - solves0, self.ik_time - time0)

    def _reach(self, p_WT, theta, q_now, what: str, symmetric: bool = True) -> np.ndarray:
        """A keyframe q, seeded as `plan` chooses (q_now on the first try)."""
        q = self.solve_pose(p_WT, theta, self._keyframe_seed, symmetric=symmetric and self._symmetric)
        if q is None:
            raise PlanningError(f"{what}: no IK solution for the tool at {np.round(p_WT, 3).tolist()}"
                                f" with yaw {np.degrees(theta):.0f} deg")
        return q

    def _chain(self, q_start, p_from, p_to, what: str, R_WT: RotationMatrix | None = None):
        qs = self.line(q_start, p_from, p_to, R_WT)
        if qs is None:
            raise PlanningError(f"{what}: the straight line {np.round(p_from, 3).tolist()} → "
                                f"{np.round(p_to, 3).tolist()} is not reachable")
        return qs, self.cartesian_path(qs, float(np.linalg.norm(np.subtract(p_to, p_from))))

    def _tcp_z(self, fingertip_z: float) -> float:
        return float(tcp_height(fingertip_z, self._z_table))

    def _plan_home(self, p, theta, q_now):
        return [Phase(self.joint_move(q_now, self.home_q), None, "home")]

    def _plan_push(self, p, theta, q_now):
        direction = np.array([np.cos(theta), np.sin(theta), 0.0])
        start = np.array([p[0], p[1], self._tcp_z(p[2] + PUSH_ABOVE)])
        end = start + self._push_length * direction
        above = start + [0, 0, self._pre_height]
        # Fingers (or a spatula's blade) across the push direction so they sweep a wide front.
        q_above = self._reach(above, theta + np.pi / 2, q_now, "push pre-pose")
        qs_down, down = self._chain(q_above, above, start, "push approach")
        qs_push, push = self._chain(qs_down[-1], start, end, "push stroke")
        qs_up, up = self._chain(qs_push[-1], end, end + [0, 0, self._pre_height], "push retreat")
        ee = 0.0  # gripper closed / suction off
        return [Phase(self.joint_move(q_now, q_above), ee, "move above"), Phase(down, ee, "approach"),
                Phase(push, ee, "push"), Phase(up, ee, "retreat")]

    def _plan_pick(self, p, theta, q_now):
        if self._suction:
            return self._plan_suction_pick(p, theta, q_now)
        target = np.array([p[0], p[1], float(pick_tcp_height(p[2], self._z_table, self.scenario.end_effector))])
        above = target + [0, 0, self._pre_height]
        q_above = self._reach(above, theta, q_now, "pick pre-pose")
        qs_down, down = self._chain(q_above, above, target, "pick approach")
        qs_up, up = self._chain(qs_down[-1], target, above, "pick lift")
        return [Phase(self.joint_move(q_now, q_above), self._open, "move above"),
                Phase(down, self._open, "approach"),
                Phase(self.hold(qs_down[-1], 0.4), 0.0, "close",
                      until="still" if self.scenario.end_effector.close_until_still else None),
                Phase(up, 0.0, "lift")]

    def _plan_suction_pick(self, p, theta, q_now):
        if self._normal is not None:
            q_above, down = self._suction_approach_facing(p, theta, q_now, self._normal)
        else:
            target = np.array([p[0], p[1], max(p[2] - 0.02, self._z_table + TABLE_CLEARANCE)])
            above = np.array([p[0], p[1], p[2] + self._pre_height])
            q_above = self._reach(above, theta, q_now, "suction pre-pose")
            _, down = self._chain(q_above, above, target, "suction approach")
        return [Phase(self.joint_move(q_now, q_above), 0.0, "move above"),
                Phase(down, 1.0, "descend until sealed", until="sealed", then=self._suction_lift)]

    def _suction_approach_facing(self, p, theta, q_now, normal):
        """(pre-pose q, approach path) of a suction pick along the surface normal: the cup tilted
        to face it, from `pre_height` out along it to 2 cm into the surface (the descent stops
        where it seals; `_suction_lift` then goes straight up)."""
        p = np.asarray(p, dtype=float)
        above, target = p + self._pre_height * normal, p - 0.02 * normal
        target[2] = max(target[2], self._z_table + TABLE_CLEARANCE)
        q_above, R_WT = None, None
        for yaw in (theta, theta + np.pi):  # the cup is round: either yaw will do
            R = R_WT_facing(normal, yaw)
            q = self.solve_tool_pose(above, R, self._keyframe_seed)
            if q is not None and (q_above is None or np.linalg.norm(q - q_now) < np.linalg.norm(q_above - q_now)):
                q_above, R_WT = q, R
        if q_above is None:
            raise PlanningError(f"suction pre-pose: no IK solution for the tool at {np.round(above, 3).tolist()} "
                                f"facing the normal {np.round(normal, 3).tolist()}")
        _, down = self._chain(q_above, above, target, "suction approach", R_WT)
        return q_above, down

    def _suction_lift(self, q_stop):
        """The lift from where the cup sealed: `pre_height` straight up, a tilted cup held as it is."""
        X_WT = self.tool_pose(q_stop)
        p_stop = X_WT.translation()
        R_WT = X_WT.rotation() if self._normal is not None else None
        _, up = self._chain(q_stop, p_stop, p_stop + [0, 0, self._pre_height], "suction lift", R_WT)
        return Phase(up, 1.0, "lift")

    def _plan_place(self, p, theta, q_now):
        ee = self.scenario.end_effector
        release = 0.0 if self._suction else self._open
        hold = 1.0 if self._suction else 0.0
        target = np.array([p[0], p[1], self._tcp_z(p[2] + PLACE_FINGERTIP_HEIGHT)])
        above = target + [0, 0, self._pre_height]
        q_above = self._reach(above, theta, q_now, "place pre-pose")
        qs_down, down = self._chain(q_above, above, target, "place approach")
        _, up = self._chain(qs_down[-1], target, above, "place retreat")
        ease_off = []
        if not self._suction and ee.release_time > 0:
            # From the set point whose PD force equals the grip force limit (where the squeeze
            # starts to lessen) to just wider than the held object: the squeeze fades out.
            squeezed = -2.0 * ee.max_force / FINGER_GAINS[0]
            ease_off = [Phase(self.hold(qs_down[-1], ee.release_time), None, "ease off",
                              ee_ramp=(squeezed, RELEASE_CLEARANCE))]
        carry = (self.carry_move(q_now, q_above) if ee.time_optimal_carry
                 else self.joint_move(q_now, q_above, CARRY_SPEED_FRACTION))
        return [Phase(carry, hold, "move above"),
                Phase(down, hold, "descend"),
                *ease_off,
                Phase(self.hold(qs_down[-1], 0.4), release, "release",
                      until="still" if not self._suction and ee.release_until_still else None),
                Phase(up, release, "retreat")]


def _yaw_of(X_WT: RigidTransform) -> float:
    """The yaw θ of a top-down tool pose (inverse of R_WT_top_down)."""
    y = X_WT.rotation().col(1)
    return float(np.arctan2(y[1], y[0]))


def _rest_to_rest(times, qs) -> PiecewisePolynomial:
    Q = np.column_stack(qs)
    zero = np.zeros(Q.shape[0])
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(np.asarray(times, float), Q, zero, zero)

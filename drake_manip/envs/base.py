"""Primitive-level gymnasium environments over a Drake station: one step is one push, pick or place.

`PrimitiveEnv` owns a station built with its planner and one Simulator, and shares everything the
tasks have in common: the action encoding, the heightmap observation, success flags, the episode
end, object parking and the ground truth reported in `info`. Task modules (clutter, arrangements,
stacking, suction) say what is spawned, what task progress means and when the task is done.

Action `MultiDiscrete([3, 224, 224, n_angles])` = (primitive, row, col, angle bin):
  - primitive 0 push, 1 pick, 2 place (`PRIMITIVES`);
  - (row, col) a cell of the action's heightmap workspace (camera.py convention: column grows with
    world x, row with world y); the world point is the cell centre, its z the workspace surface
    plus the heightmap height there, i.e. the top of whatever is in that cell;
  - angle bin k: pick and place yaw θ = k·π/n_angles over [0, π) (a parallel gripper is symmetric;
    θ is the direction the fingers open along), push direction θ = k·2π/n_angles over [0, 2π).
Observation `Dict(color=224×224×3 uint8, depth=224×224 float32 in [0, 0.4] m)`: heightmaps of the
observation workspace, read from the station's heightmap ports (`Station.heightmaps`), taken after the arm has gone `home` (the scenario's
initial configuration, parked out of the camera's view), holding whatever it picked.

Success flag X (`info["success"]`): push, the heightmap changed (> 300 cells by > 1 cm); pick, the
gripper reports a grasp and an object in the gripper rose at least 5 cm (`lifted_object`, ground
truth; judged at home, or right after the lift where the task removes what it picks); place, the task's rule (default: an object held before was let go; stacking: the stack
measured from depth grew; suction: the object landed in the destination bin). A failed attempt is
a step with X false. `info` also holds the executed action (`primitive`, `action`, `p_W`, `theta`),
`planner_status` / `planner_message`, `grasped`, `heightmap_changed`, task progress P (`progress`,
from depth, per task) and `progress_reversal`, the counters `actions` and `failed_attempts`, ground
truth (`objects_total`, `objects_in_play`, `objects_in_workspace`, `objects_held`,
`object_positions` {name: p_WO}, `objects_ejected`) plus the task's own entries, and `done_reason`.

An object the contact solve throws off mid-primitive (faster than `drake_manip.ejection`'s limits,
which nothing in the cell reaches otherwise) is parked and out of play at once, as one that left
the cell, before its state turns non-finite; `objects_ejected` counts them in the episode.

Episode end (dissertation, chapter 6): the task is done (terminated), or `max_failed_attempts` (10)
unsuccessful primitives in a row, or `max_actions` primitives (both truncated); `info["done_reason"]`
says which. The reward is `reward_fn(info)`, by default the baseline R = X (the success flag);
task rewards such as TPG are computed from `info` by the learner.

With `skip_unreachable` (default), a primitive whose tool could touch nothing is not simulated:
nothing is held and every heightmap cell within the end effector's reach of the target (a disc
for pick and place, the swept band for push) is bare surface. It reports planner status "skipped"
and counts as a failed attempt, exactly what executing it would have given, minus the motion.

`reset(seed=...)` restores the simulator's initial context (one station per env, never rebuilt)
and re-spawns the objects from the seeded `np_random`, so equal seeds give equal episodes. `step`
before the first reset, or after the episode ended (terminated or truncated), raises
`gymnasium.error.ResetNeeded`, as gymnasium's OrderEnforcing wrapper would.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import functools
from typing import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from drake_manip import objects
from drake_manip.camera import Workspace
from drake_manip.ejection import EjectionGuard
from drake_manip.planning import PUSH_LENGTH
from drake_manip.recovery import SimulationFailed, run_recoverable
from drake_manip.scenario import Scenario, load_scenario
from drake_manip.snapshot import Recovery, Snapshot, recovery_records
from drake_manip.station import build_station
from drake_manip.success import heightmap_changed, object_lifted

PRIMITIVES = ("push", "pick", "place")
N_ANGLES = 16
MAX_FAILED_ATTEMPTS = 10
FREE_HEIGHT = 0.005     # m: heightmap cells lower than this read as bare surface
REACH_MARGIN = 0.03     # m: added to the end effector's half-width when deciding a skip
HOLD_MARGIN = 0.01      # m: the tool is inside an object's bounding sphere plus this: held
ACTIONS_PER_OBJECT = 5  # default action cap of object-moving tasks: this many primitives per object
SIMULATION_FAILED = "simulation_failed"  # planner status of a step whose simulation failed on its retry too


def task_scenario(scenario: str | Scenario, object_set: str, count: int, seed: int, drop_box: bool,
                  objects_dir: str | None = None) -> Scenario:
    """A copy of a scenario (preset name or object) with the given objects; with `objects_dir`, the
    meshes of that folder (the "meshes" set) whatever `object_set` says."""
    scenario = load_scenario(scenario) if isinstance(scenario, str) else copy.deepcopy(scenario)
    scenario.objects.set, scenario.objects.count = object_set, count
    if objects_dir is not None:
        scenario.objects.set, scenario.objects.meshes_dir = "meshes", str(objects_dir)
    scenario.objects.seed, scenario.objects.drop_box = seed, drop_box
    return scenario


def occupied_cells(depth_hm: np.ndarray, mask: np.ndarray | None = None) -> int:
    """How many heightmap cells (within `mask`, if given) hold something above FREE_HEIGHT."""
    occupied = depth_hm > FREE_HEIGHT
    return int(np.count_nonzero(occupied if mask is None else occupied & mask))


def cleared_fraction(depth_hm: np.ndarray, occupied_at_start: int, mask: np.ndarray | None = None) -> float:
    """Clutter-task progress: the fraction of the initially occupied area that is now clear."""
    if occupied_at_start == 0:
        return 1.0
    return float(np.clip(1.0 - occupied_cells(depth_hm, mask) / occupied_at_start, 0.0, 1.0))


def success_reward(info: dict) -> float:
    """The baseline reward R = X: 1 for a successful primitive, else 0."""
    return float(info["success"])


@dc.dataclass
class Transition:
    """What one step did: the action in world terms, the planner's verdict, ground truth around it.

    Object indices refer to `station.objects`; positions are p_WO of every object (N×3).
    """

    primitive: str
    action: tuple[int, int, int, int]  # (primitive index, row, col, angle bin)
    theta: float
    p_W: np.ndarray
    status: str
    message: str
    grasped: bool
    held_before: list[int]
    held_after: list[int]
    p_WO_before: np.ndarray
    p_WO_after: np.ndarray
    lifted: int | None  # pick: the held object that rose at least 5 cm

    @property
    def picked(self) -> bool:
        """A successful pick: the gripper holds something and an object was raised."""
        return self.primitive == "pick" and self.grasped and self.lifted is not None


class PrimitiveEnv(gym.Env):
    """A station and its simulator as a gymnasium Env of push / pick / place primitives.

    Subclasses call `__init__` with their scenario and override the task hooks (`_spawn`,
    `_begin_task`, `_progress`, `_place_success`, `_progress_reversal`, `_apply`, `_advance_task`,
    `_task_done_reason`, `_task_info`, `_action_workspace`). See the module docstring for the API.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}
    #: A place is worth trying only on an object (the learner's place candidates): true where the
    #: task builds on objects (stacking), false where a place may go to free table.
    place_on_objects = False
    #: Picks and places are worth trying only this far (m) inside an object's outline (the
    #: learner's candidates): 0 in general; stacking keeps them off a cube's edges. The keyword
    #: `candidate_inset` of `__init__` overrides it for one env.
    candidate_inset = 0.0
    #: A successful pick takes the object out of the scene (`_park`) as soon as the lift has raised
    #: it, before the way home: true where the task removes what it picks (clutter), as VPG's
    #: simulation does, so the arm goes home empty-handed instead of simulating the carry.
    removes_picked = False

    def __init__(self, scenario: Scenario, *, max_actions: int, n_angles: int = N_ANGLES,
                 max_failed_attempts: int = MAX_FAILED_ATTEMPTS, skip_unreachable: bool = True,
                 reward_fn: Callable[[dict], float] = success_reward, render_mode: str | None = None,
                 candidate_inset: float | None = None, perturb: float = 0.0):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        if n_angles < 1 or max_actions < 1 or max_failed_attempts < 1:
            raise ValueError(f"n_angles, max_actions and max_failed_attempts must be positive, got "
                             f"{n_angles}, {max_actions}, {max_failed_attempts}")
        if candidate_inset is not None:
            if not candidate_inset >= 0:
                raise ValueError(f"candidate_inset must be a distance >= 0 m, got {candidate_inset!r}")
            self.candidate_inset = float(candidate_inset)
        if not perturb >= 0:
            raise ValueError(f"perturb must be a size >= 0 (m and rad), got {perturb!r}")
        self.perturb = float(perturb)
        self.render_mode = render_mode
        self.n_angles = n_angles
        self.max_actions = max_actions
        self.max_failed_attempts = max_failed_attempts
        self.skip_unreachable = skip_unreachable
        self.reward_fn = reward_fn
        self.station = build_station(scenario, with_planner=True)
        self.simulator = self.station.create_simulator()
        self.obs_workspace = self.station.heightmap_workspace()
        rows, cols = self.obs_workspace.shape
        self.action_space = spaces.MultiDiscrete([len(PRIMITIVES), rows, cols, n_angles])
        self.observation_space = spaces.Dict({
            "color": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
            "depth": spaces.Box(0.0, self.obs_workspace.z_max, (rows, cols), np.float32),
        })
        station = self.station
        self._bodies = [station.object_body(i) for i in range(len(station.objects))]
        self._guard = EjectionGuard(station.plant, self._bodies)
        self._bounding_radius = np.array([np.hypot(s.radius, s.half_height) for s in station.objects])
        ee = scenario.end_effector
        half_width = ee.stroke / 2 + ee.finger_thickness if ee.type == "parallel_gripper" else ee.cup_radius
        self._reach_radius = half_width + REACH_MARGIN
        self._initial_context = self.simulator.get_context().Clone()
        self._in_play = np.zeros(len(self._bodies), bool)
        self._obs: tuple[np.ndarray, np.ndarray] | None = None
        self._done_reason: str | None = None  # None: never reset; "": an episode is running
        self._actions = 0
        self._failures = 0
        self._ejected = 0
        self._recoveries: list[Recovery] = []  # this episode's, from the spawn on
        self._perturb_rng: np.random.Generator | None = None
        self._objects_total = 0
        self._occupied_at_start = 0

    # ---- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Restore the initial simulator state, spawn the task's objects from `np_random`, observe."""
        super().reset(seed=seed)
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self._initial_context)
        self.station.set_default_commands(context)
        plant_context = self._plant_context()
        for body in self._bodies:
            if body.is_locked(plant_context):
                body.Unlock(plant_context)
        self._in_play[:] = True
        self.simulator.Initialize()
        if self.station.sleeper is not None:
            self.station.sleeper.resync(context)
        self._recoveries = []
        if self.perturb > 0:
            self._perturb_rng = objects.perturbation_rng(seed if seed is not None else int(self.np_random.integers(2**31)))
        self._spawn(self.np_random, options or {})
        self._actions = 0
        self._failures = 0
        self._ejected = 0
        self._objects_total = int(np.count_nonzero(self._in_play))
        obs = self._observe()
        self._begin_task(self._obs[1])
        self._done_reason = ""
        info = self._common_info(progress=self._progress(self._obs[1]), done_reason="")
        return obs, info

    def step(self, action):
        """Execute one primitive; return the new heightmaps, R, terminated, truncated and info."""
        if self._done_reason != "":
            raise gym.error.ResetNeeded("call reset() before step(): " + (
                "the env was never reset" if self._done_reason is None else f"the episode ended ({self._done_reason})"))
        depth_before = self._obs[1]
        t = self._execute(*self._decode(action))
        self._apply(t)
        obs = self._observe()
        depth_after = self._obs[1]
        changed = heightmap_changed(depth_before, depth_after)
        if t.primitive == "push":
            success = changed
        elif t.primitive == "pick":
            success = t.picked
        else:
            success = self._place_success(t, depth_before, depth_after)
        progress = self._progress(depth_after)
        reversal = self._progress_reversal(depth_before, depth_after)
        if self._advance_task(t):
            obs = self._observe()
            self._begin_task(self._obs[1])
        self._actions += 1
        self._failures = 0 if success else self._failures + 1
        done_reason = self._task_done_reason()
        terminated = bool(done_reason)
        if not terminated:
            if self._failures >= self.max_failed_attempts:
                done_reason = "failed_attempts"
            elif self._actions >= self.max_actions:
                done_reason = "action_cap"
        info = self._common_info(progress=progress, done_reason=done_reason)
        info.update(
            primitive=t.primitive, action=list(t.action), p_W=[float(v) for v in t.p_W], theta=t.theta,
            planner_status=t.status, planner_message=t.message, grasped=t.grasped,
            lifted_object=self.station.objects[t.lifted].name if t.lifted is not None else "",
            heightmap_changed=changed, success=bool(success), progress_reversal=bool(reversal))
        truncated = bool(done_reason) and not terminated
        self._done_reason = done_reason
        return obs, float(self.reward_fn(info)), terminated, truncated, info

    def render(self):
        """The camera's colour image (H×W×3 uint8) in "rgb_array" mode, else None."""
        if self.render_mode != "rgb_array":
            return None
        return self.station.diagram.GetOutputPort("color_image").Eval(
            self.simulator.get_context()).data[..., :3].copy()

    # ---- task hooks (defaults suit clutter-like tasks) --------------------------------------
    def _spawn(self, rng: np.random.Generator, options: dict) -> None:
        """Put the task's objects in the scene: the station's random drop by default (moved by up to
        `perturb` from `_perturb_rng`)."""
        self.station.spawn_objects(self.simulator, rng, perturb=self.perturb, perturb_rng=self._perturb_rng,
                                   recoveries=self._recoveries)

    def _begin_task(self, depth_hm: np.ndarray) -> None:
        """Remember what progress is measured against, from the first observation of a (sub)task:
        by default the occupied area within `_progress_mask`."""
        self._occupied_at_start = occupied_cells(depth_hm, self._progress_mask())

    def _progress(self, depth_hm: np.ndarray) -> float:
        """Task progress P in [0, 1] from the depth heightmap: by default the cleared fraction."""
        return cleared_fraction(depth_hm, self._occupied_at_start, self._progress_mask())

    def _progress_mask(self) -> np.ndarray | None:
        """The heightmap cells the default progress measure looks at (None: all of them)."""
        return None

    def _place_success(self, t: Transition, depth_before: np.ndarray, depth_after: np.ndarray) -> bool:
        """Place succeeded: by default, an object held before the place was let go (it landed)."""
        return bool(set(t.held_before) - set(t.held_after))

    def _progress_reversal(self, depth_before: np.ndarray, depth_after: np.ndarray) -> bool:
        """The step undid task progress (only stacking defines it)."""
        return False

    def _apply(self, t: Transition) -> None:
        """Task consequences of a primitive before the scene is observed (clutter: remove the pick)."""

    def _advance_task(self, t: Transition) -> bool:
        """Move to the next sub-task after a step; True if the observation must be taken again."""
        return False

    def _task_done_reason(self) -> str:
        """"task_done" (or another terminal reason) when the task is over, else ""."""
        raise NotImplementedError

    def _task_info(self) -> dict:
        """Task-specific ground truth and counts for `info`."""
        return {}

    def _action_workspace(self, primitive: str) -> Workspace:
        """The heightmap workspace an action's (row, col) refers to: the observed one by default."""
        return self.obs_workspace

    def candidate_region(self, primitive: str) -> np.ndarray | None:
        """H×W bool of the cells where the learner's actions of `primitive` are worth trying, beyond
        what the heightmap says (e.g. inside a bin, off its walls); None, the default: anywhere."""
        return None

    # ---- shared machinery -------------------------------------------------------------------
    def _execute(self, primitive: str, row: int, col: int, k: int) -> Transition:
        """Turn the action into a world pose, run it (or skip it) and send the arm home."""
        workspace = self._action_workspace(primitive)
        depth = self._obs[1] if workspace is self.obs_workspace else self._heightmap(workspace)[1]
        theta = self._executed_angle(primitive, depth, row, col, k)
        p_W = workspace.pixel_to_world(row, col, float(depth[row, col]))
        held_before = self._held()
        p_WO_before = self._positions()
        if self.skip_unreachable and not held_before and self._nothing_within_reach(
                depth, workspace, primitive, row, col, theta):
            status, message, grasped, removed = "skipped", "nothing within reach in the heightmap", False, None
        else:
            options = self._request_options(primitive, depth, workspace, row, col)
            status, message, grasped, removed = self._run(primitive, p_W, theta, p_WO_before, **options)
        p_WO_after = self._positions()
        held_after = self._held()
        lifted = removed if self.removes_picked else self._lifted(primitive, held_after, p_WO_before, p_WO_after)
        return Transition(primitive, (PRIMITIVES.index(primitive), row, col, k), float(theta), p_W,
                          status, message, grasped, held_before, held_after, p_WO_before, p_WO_after,
                          lifted)

    @staticmethod
    def _lifted(primitive: str, held: list[int], p_WO_before: np.ndarray, p_WO_now: np.ndarray) -> int | None:
        """The held object a pick raised at least 5 cm (`object_lifted`), if any."""
        return next((i for i in held if primitive == "pick" and object_lifted(p_WO_before[i, 2], p_WO_now[i, 2])),
                    None)

    def _request_options(self, primitive: str, depth: np.ndarray, workspace: Workspace, row: int,
                         col: int) -> dict:
        """Keyword arguments of the primitive's request (`run_primitive`) beyond its point and θ,
        from what `depth` shows at (row, col); by default none."""
        return {}

    def _run(self, primitive: str, p_W, theta: float, p_WO_before: np.ndarray,
             **options) -> tuple[str, str, bool, int | None]:
        """Simulate the primitive (its request given `options`) and the way home, each
        `recoverable`: (planner status, message, grasped, the object removed after its lift when
        `removes_picked`). If a retry fails too, the scene is back to before the step, whose status
        says so."""
        in_play, ejected = self._in_play.copy(), self._ejected
        removed = None
        before = Snapshot(self.station, self.simulator)

        def restored() -> None:  # what a failed try parked is back in the scene
            self._in_play[:], self._ejected = in_play, ejected

        self._guard.install(self.simulator)
        try:
            step = functools.partial(run_recoverable, self.station, self.simulator, recoveries=self._recoveries,
                                     after_advance=self._park_ejected, on_restore=restored)
            result = step(primitive, p_W, theta, **options).result
            status, message, grasped = result.status, result.message, bool(result.grasped)
            if self.removes_picked and grasped:
                removed = self._lifted(primitive, self._held(), p_WO_before, self._positions())
                if removed is not None:
                    self._park(removed)
            if status != "infeasible":  # the arm moved: park it out of the camera's view again
                home = step("home").result
                if home.status != "done":
                    message = f"{message}; home {home.status}: {home.message}".lstrip("; ")
        except SimulationFailed as error:
            before.restore()
            restored()
            status, message, grasped, removed = SIMULATION_FAILED, str(error), False, None
        finally:
            self.simulator.clear_monitor()
        return status, message, grasped, removed

    def _executed_angle(self, primitive: str, depth: np.ndarray, row: int, col: int, k: int) -> float:
        """θ (rad) at which the primitive of angle bin `k` runs at cell (row, col): the bin's angle;
        a task may turn it to what it sees in `depth` there."""
        return k * (2 * np.pi if primitive == "push" else np.pi) / self.n_angles

    def _plant_context(self):
        return self.station.plant.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())

    def _heightmap(self, workspace: Workspace) -> tuple[np.ndarray, np.ndarray]:
        """Colour and depth heightmaps of `workspace` (one of the station's) from its ports."""
        return self.station.heightmaps(self.simulator.get_context(), workspace)

    def _observe(self) -> dict:
        """Build the observation heightmaps and keep them for the next step."""
        self._obs = self._heightmap(self.obs_workspace)
        return {"color": self._obs[0].copy(), "depth": self._obs[1].copy()}

    def _positions(self) -> np.ndarray:
        """p_WO of every object (N×3)."""
        plant_context = self._plant_context()
        return np.array([b.EvalPoseInWorld(plant_context).translation() for b in self._bodies]).reshape(-1, 3)

    def _held(self) -> list[int]:
        """Objects in play whose bounding sphere (plus HOLD_MARGIN) contains the tool point p_WT.

        Between steps the arm is at home, far above the table (and after a pick's lift 15 cm above
        the pile), so an object that close to the tool is in the gripper or on the suction cup.
        """
        p_WT = self.station.tool_frame.CalcPoseInWorld(self._plant_context()).translation()
        distance = np.linalg.norm(self._positions() - p_WT, axis=1)
        return [int(i) for i in np.flatnonzero(self._in_play & (distance < self._bounding_radius + HOLD_MARGIN))]

    def _park(self, i: int) -> None:
        """Take object i out of the scene: to its parking spot, at rest, locked, out of play."""
        objects.park(self.station.plant, self._plant_context(), self._bodies[i], i)
        self._in_play[i] = False

    def _park_ejected(self) -> None:
        """Take every object the ejection guard stopped the simulator for out of play (it left the
        cell: see `drake_manip.ejection`), counting it in `info["objects_ejected"]`."""
        for i in self._guard.ejected(self.simulator.get_context()):
            self._park(i)
            self._ejected += 1

    def _in_workspace(self, p_WO: np.ndarray, workspace: Workspace) -> np.ndarray:
        """Which objects in play have their origin over `workspace` (xy inside its square)."""
        lo = np.array([workspace.x_min, workspace.y_min])
        inside = np.all((p_WO[:, :2] >= lo) & (p_WO[:, :2] < lo + workspace.size), axis=1)
        return self._in_play & inside

    def _nothing_within_reach(self, depth_hm: np.ndarray, workspace: Workspace, primitive: str,
                              row: int, col: int, theta: float) -> bool:
        """True when every cell the tool could touch is bare: within the reach radius of the target
        cell (pick, place) or of the push stroke from it."""
        r = self._reach_radius / workspace.resolution
        length = PUSH_LENGTH / workspace.resolution if primitive == "push" else 0.0
        end = np.array([row + length * np.sin(theta), col + length * np.cos(theta)])  # row ↔ y, col ↔ x
        lo = np.maximum(np.floor(np.minimum([row, col], end) - r).astype(int), 0)
        hi = np.minimum(np.ceil(np.maximum([row, col], end) + r).astype(int) + 1, depth_hm.shape)
        rows, cols = np.mgrid[lo[0]:hi[0], lo[1]:hi[1]]
        d = end - [row, col]
        s = np.clip(((rows - row) * d[0] + (cols - col) * d[1]) / max(d @ d, 1e-12), 0.0, 1.0)
        near = np.hypot(rows - row - s * d[0], cols - col - s * d[1]) <= r
        return not np.any(depth_hm[lo[0]:hi[0], lo[1]:hi[1]][near] > FREE_HEIGHT)

    def _decode(self, action) -> tuple[str, int, int, int]:
        """(primitive name, row, col, angle bin) of an action, checked against the action space;
        floats are refused rather than truncated (0.9 would silently become cell 0)."""
        a = np.asarray(action).ravel()
        if (a.shape != (4,) or not np.issubdtype(a.dtype, np.integer)
                or not np.all((a >= 0) & (a < self.action_space.nvec))):
            raise ValueError(f"action must be 4 integers below {self.action_space.nvec.tolist()}, got {action!r}"
                             + (f" of dtype {a.dtype}" if not np.issubdtype(a.dtype, np.integer) else ""))
        return PRIMITIVES[int(a[0])], int(a[1]), int(a[2]), int(a[3])

    def _common_info(self, *, progress: float, done_reason: str) -> dict:
        """Counts, progress and ground truth reported at reset and after every step."""
        p_WO = self._positions()
        names = [spec.name for spec in self.station.objects]
        info = {
            "progress": float(progress),
            "done_reason": done_reason,
            "actions": self._actions,
            "failed_attempts": self._failures,
            "objects_total": self._objects_total,
            "objects_in_play": int(np.count_nonzero(self._in_play)),
            "objects_ejected": self._ejected,
            "recoveries": recovery_records(self._recoveries),
            "objects_in_workspace": int(np.count_nonzero(self._in_workspace(p_WO, self.obs_workspace))),
            "objects_held": [names[i] for i in self._held()],
            "object_positions": {names[i]: p_WO[i].tolist() for i in np.flatnonzero(self._in_play)},
        }
        info.update(self._task_info())
        return info

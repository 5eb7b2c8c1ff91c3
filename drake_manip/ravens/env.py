"""The Ravens task environment: a UR5e with a suction cup, one pick-and-place per step, rewards from
object poses.

Observation `Dict(color=uint8 (320, 160, 3), height=float32 (320, 160))`: the fused top-down map
of the three cameras (`drake_manip.ravens.cameras`, grid in `heightmap_spec`), taken with the arm
parked behind its base. Action `Dict(pick=float32 [row, col, theta], place=float32 [row, col,
theta])`: continuous pixel coordinates of the map and the suction tool's yaw θ (rad) about z.

One step: the pick goes down at the pick pixel's (x, y) from above the height the map shows there
until the cup seals (`planning.MotionPlanner`'s suction pick) and lifts. If something is held, the
place carries it to the place pixel with the tool at the place θ (θ held exactly: the object turns
by θ_place - θ_pick) and lets it go with its bottom RELEASE_CLEARANCE above the highest point the
map shows within PLACE_RADIUS of the place pixel (Ravens' place descends until contact; here the
held object's pose under the cup says where its bottom is). The arm then parks and the scene is
observed. A pick where the map shows nothing taller than FREE_HEIGHT within the cup's reach
(cup radius + REACH_MARGIN, as `envs.base` skips them) is not simulated: it reports pick status
"skipped", which is what it would have done (nothing pickable is that flat), minus the motion.

Reward (Ravens): the task's reward runs from 0 to 1 over an episode, in stages with partial
rewards (`RavensEnv.stages`); a stage once complete stays counted. `step` returns the increase
of that total (negative if a partly done stage is undone), info["task_reward"] the total and
info["success"] whether it reached 1. The episode terminates on success and is truncated after
the task's `max_steps`. `oracle()` is the scripted expert's next action from the true poses.
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

from drake_manip import objects
from drake_manip.envs.base import FREE_HEIGHT, REACH_MARGIN
from drake_manip.objects import ObjectSpec
from drake_manip.planning import FINGERTIP_BELOW_TCP, PLACE_FINGERTIP_HEIGHT
from drake_manip.primitives import tool_position
from drake_manip.ravens import cameras
from drake_manip.ravens import heightmap_spec as spec
from drake_manip.recovery import SimulationFailed, run_recoverable
from drake_manip.scenario import load_scenario
from drake_manip.sleeping import PARKED_Y
from drake_manip.snapshot import recovery_records
from drake_manip.station import build_station

SCENARIO = "ravens_cell"
RELEASE_CLEARANCE = 0.01  # m between a placed object's bottom and the surface under it at release
PLACE_RADIUS = 0.015      # m around the place pixel whose highest point the place releases above
SUCCESS_EPS = 0.01        # a task reward this close to 1 is success (Ravens)
SETTLE_TIME = 1.0         # s of simulated time the spawned scene may take to come to rest
POS_EPS = 0.01            # m: Ravens' default position tolerance of a goal pose (xy)
ROT_EPS = np.deg2rad(15)  # rad: Ravens' default yaw tolerance
DROP_TRIES = 20           # draws of an episode's object poses before giving up
FIXTURE_PARK_X = 1.0      # m: unused fixtures park this far along x from the objects' parking row
ZONE_POINT_SPACING = 0.02  # m: Ravens' grid of an object's points for the zone reward


def yaw_of(X: RigidTransform) -> float:
    """The rotation about world z of a pose (its roll and pitch are ~0 for objects at rest)."""
    return float(RollPitchYaw(X.rotation()).yaw_angle())


def wrap(angle: float) -> float:
    """An angle in [-π, π)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def planar(x: float, y: float, z: float, yaw: float) -> RigidTransform:
    """X_WO upright at (x, y, z), turned `yaw` about z."""
    return RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z])


def pose_match(X_WO: RigidTransform, X_WG: RigidTransform, symmetry: float | None,
               pos_eps: float = POS_EPS, rot_eps: float = ROT_EPS) -> bool:
    """Ravens' goal test: the object's (x, y) within `pos_eps` of the goal's and its yaw within
    `rot_eps` of the goal's modulo `symmetry` (rad; 2π for none, None: yaw ignored)."""
    if np.linalg.norm(X_WO.translation()[:2] - X_WG.translation()[:2]) > pos_eps:
        return False
    if symmetry is None:
        return True
    d = (yaw_of(X_WO) - yaw_of(X_WG)) % symmetry
    return min(d, symmetry - d) <= rot_eps


def nearest_turn(X_WO: RigidTransform, X_WG: RigidTransform, symmetry: float) -> RigidTransform:
    """The object's goal pose for a place: at X_WG's (x, y) and X_WO's height, its yaw turned from
    X_WO's the shortest way to one equal to X_WG's modulo `symmetry` (rad)."""
    turn = wrap(yaw_of(X_WG) - yaw_of(X_WO))
    turn -= symmetry * np.round(turn / symmetry)
    return planar(*X_WG.translation()[:2], X_WO.translation()[2], yaw_of(X_WO) + turn)


def box_points(size) -> np.ndarray:
    """p_OQ (3, n): Ravens' sample of a box of `size` (xyz) centred at O for the zone reward, the
    centres of the cells of a grid about ZONE_POINT_SPACING on a side that fills the box."""
    axes = []
    for d in size:
        n = max(1, int(np.ceil(d / ZONE_POINT_SPACING - 1e-9)))
        axes.append((np.arange(n) + 0.5) * d / n - d / 2)
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])


def in_zone(X_WZ: RigidTransform, size_xy, p_WQ: np.ndarray) -> np.ndarray:
    """Which of the points p_WQ (3, n) lie over the zone of `size_xy` centred at frame Z (Ravens'
    zone test: the point's (x, y) in Z within the zone's half sizes, height ignored)."""
    p_ZQ = X_WZ.inverse().multiply(p_WQ)
    return np.all(np.abs(p_ZQ[:2]) < np.asarray(size_xy, float)[:, None] / 2, axis=0)


@dc.dataclass(frozen=True)
class Stage:
    """One stage of a task's reward: worth `weight`; `fraction()` of it is done now, in [0, 1]."""

    weight: float
    fraction: Callable[[], float]


class RavensEnv(gym.Env):
    """A Ravens task in the Drake cell. Subclasses give `models`, `_spawn`, `stages` and `oracle`.

    `models()` -> (objects the cup may pick, fixtures): built once per env; `_spawn(rng)` poses
    them for an episode (`set_pose`, `fix`, `park`); `stages()` the reward's stages for that
    episode; `oracle()` the expert's next action; `_between_steps()` may change the scene after
    a step; `_before_finalize` may add to the plant what loose bodies do not model. See the module
    docstring for the API.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}
    task: str = ""
    max_steps: int = 10
    scenario: str = SCENARIO  # the cell's preset (sweeping-piles': the spatula's)

    def __init__(self, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        object_specs, fixture_specs = self.models()
        self.station = build_station(load_scenario(self.scenario), with_planner=True, object_specs=object_specs,
                                     fixtures=fixture_specs, before_finalize=self._before_finalize)
        self.simulator = self.station.create_simulator()
        station, plant = self.station, self.station.plant
        self.object_specs, self.fixture_specs = object_specs, fixture_specs
        self._bodies = [station.object_body(i) for i in range(len(object_specs))]
        self._fixtures = [objects.object_body(plant, inst) for inst in station.fixture_instances]
        self._body_index = {int(b.index()): i for i, b in enumerate(self._bodies)}
        self._rig = cameras.cameras()
        self._reach = station.scenario.end_effector.cup_radius + REACH_MARGIN
        self._initial_context = self.simulator.get_context().Clone()
        pixel = spaces.Box(np.array([0, 0, -np.pi], np.float32),
                           np.array([spec.HEIGHT - 1, spec.WIDTH - 1, np.pi], np.float32), dtype=np.float32)
        self.action_space = spaces.Dict({"pick": pixel, "place": pixel})
        self.observation_space = spaces.Dict({
            "color": spaces.Box(0, 255, (*spec.SHAPE, 3), np.uint8),
            "height": spaces.Box(0.0, float(spec.BOUNDS[2, 1]), spec.SHAPE, np.float32),
        })
        self._obs: dict | None = None
        self._stages: list[Stage] = []
        self._stage = 0
        self._banked = 0.0
        self._total = 0.0
        self._steps = 0
        self._done = True
        self._recoveries = []

    # ---- task hooks -------------------------------------------------------------------------
    def models(self) -> tuple[list[ObjectSpec], list[ObjectSpec]]:
        """(pickable objects, fixtures) of the task."""
        raise NotImplementedError

    def _spawn(self, rng: np.random.Generator) -> None:
        """Pose every object and fixture for a new episode (unused ones `park`ed)."""
        raise NotImplementedError

    def stages(self) -> list[Stage]:
        """The reward's stages for the episode just spawned, in order; weights sum to 1."""
        raise NotImplementedError

    def oracle(self) -> dict:
        """The scripted expert's next action (same format as `action_space`) from the true poses."""
        raise NotImplementedError

    def _before_finalize(self, plant, object_instances) -> None:
        """Add to the plant, before it is finalized, what the task's loose bodies alone do not
        model (manipulating-rope joins its links); by default nothing."""

    def _between_steps(self) -> None:
        """Change the scene after a step's primitives, before it is observed (palletizing brings
        its next box); by default nothing."""

    # ---- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Restore the initial state, spawn the task from `np_random`, let it settle, observe."""
        super().reset(seed=seed)
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self._initial_context)
        self.station.set_default_commands(context)
        plant_context = self._plant_context()
        for body in self._bodies + self._fixtures:
            if body.is_locked(plant_context):
                body.Unlock(plant_context)
        self.simulator.Initialize()
        if self.station.sleeper is not None:
            self.station.sleeper.resync(context)
        self._recoveries = []
        self._spawn(self.np_random)
        self.settle()
        self._stages = self.stages()
        self._stage, self._banked, self._steps, self._done = 0, 0.0, 0, False
        self._total = self._task_reward()
        obs = self._observe()
        return obs, self._info()

    def step(self, action):
        """One pick and place; returns (obs, reward increase, terminated, truncated, info)."""
        if self._done:
            raise gym.error.ResetNeeded("call reset() before step(): the episode ended or never began")
        pick, place = self._decode(action)
        report = self._act(pick, place)
        self._between_steps()
        obs = self._observe()
        total = self._task_reward()
        reward, self._total = total - self._total, total
        self._steps += 1
        terminated = self._total >= 1.0 - SUCCESS_EPS
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        info = self._info()
        info.update(report)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        """The fused colour map (320×160×3 uint8) in "rgb_array" mode, else None."""
        return None if self.render_mode != "rgb_array" or self._obs is None else self._obs["color"].copy()

    # ---- scene handles for the tasks --------------------------------------------------------
    def pose(self, i: int) -> RigidTransform:
        """X_WO of pickable object i."""
        return self._bodies[i].EvalPoseInWorld(self._plant_context())

    def fixture_pose(self, j: int) -> RigidTransform:
        """X_WF of fixture j."""
        return self._fixtures[j].EvalPoseInWorld(self._plant_context())

    def set_pose(self, i: int, X_WO: RigidTransform) -> None:
        """Put pickable object i at X_WO, at rest."""
        self._put(self._bodies[i], X_WO)

    def fix(self, j: int, X_WF: RigidTransform) -> None:
        """Put fixture j at X_WF and lock it there for the episode."""
        self._put(self._fixtures[j], X_WF)
        self._fixtures[j].Lock(self._plant_context())

    def park(self, i: int) -> None:
        """Take pickable object i out of the episode (parked far away, locked)."""
        objects.park(self.station.plant, self._plant_context(), self._bodies[i], i)

    def unpark(self, i: int, X_WO: RigidTransform) -> None:
        """Bring parked object i into the episode at X_WO, at rest (`settle` lets it come down)."""
        self._bodies[i].Unlock(self._plant_context())
        self.set_pose(i, X_WO)

    def settle(self) -> None:
        """Simulate until the objects rest (SETTLE_TIME at most); those that fell off the table park."""
        objects.settle(self.simulator, self.station.plant, self.station.object_instances, max_time=SETTLE_TIME,
                       table_xy=self.station.scenario.workspace.table_xy(), between=self.station.between_advances)

    def zone_fraction(self, items, X_WZ: RigidTransform, size_xy) -> float:
        """Ravens' zone reward: of the points (`box_points`) of every (object index, box size) in
        `items`, the fraction over the zone of `size_xy` at X_WZ (parked objects count as out)."""
        inside = [in_zone(X_WZ, size_xy, self.pose(i).multiply(box_points(size))) for i, size in items]
        return float(np.concatenate(inside).mean())

    def park_fixture(self, j: int) -> None:
        """Take fixture j out of the episode: locked in a parking row beside the objects' one."""
        p_WPark = objects.p_WPark0 + [FIXTURE_PARK_X, j * objects.PARK_SPACING, 0.0]
        self.fix(j, RigidTransform(p_WPark))

    def in_play(self, i: int) -> bool:
        """Object i is in this episode: not in the parking row (a locked object may be asleep,
        `drake_manip.sleeping`, and still in play)."""
        return bool(self.pose(i).translation()[1] < PARKED_Y)

    def drop_poses(self, specs: list[ObjectSpec], rng: np.random.Generator, margin: float = 0.05, region=None):
        """Non-overlapping upright poses resting on the table, random yaw, inside the reachable
        part of the workspace or of `region` ((x, y) min, max), `margin` in from its bounds, drawn
        again (up to DROP_TRIES times) while some do not fit; ValueError if they never do."""
        lo, hi = (spec.BOUNDS[:2, 0], spec.BOUNDS[:2, 1]) if region is None else np.asarray(region, float)
        lo, hi = lo + margin, hi - margin
        for attempt in range(DROP_TRIES):
            try:
                return objects.sample_drop_poses(specs, lo, hi, 0.0, rng, layers=False, gap=0.0005, candidates=200)
            except ValueError:
                if attempt == DROP_TRIES - 1:
                    raise

    def action(self, X_WO: RigidTransform, X_WG: RigidTransform, p_OP=(0.0, 0.0, 0.0)) -> dict:
        """The pick at point P of an object at X_WO (frame O, P on its top face below p_OP's
        xy) and the place that puts the object at X_WG, as an action: tool yaw = the object's at
        the pick, turned by the object's change of yaw at the place."""
        p_OP = np.asarray(p_OP, float)
        theta_pick = yaw_of(X_WO)
        theta_place = wrap(theta_pick + yaw_of(X_WG) - yaw_of(X_WO))
        pick = spec.xy_to_pixel(X_WO.multiply(p_OP)[:2])
        place = spec.xy_to_pixel(X_WG.multiply(p_OP)[:2])
        return {"pick": np.array([*pick, theta_pick], np.float32), "place": np.array([*place, theta_place], np.float32)}

    # ---- machinery --------------------------------------------------------------------------
    def _put(self, body, X: RigidTransform) -> None:
        plant_context = self._plant_context()
        self.station.plant.SetFreeBodyPose(plant_context, body, X)
        self.station.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())

    def _plant_context(self):
        return self.station.plant.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())

    def _task_reward(self) -> float:
        """Banked stages plus the current stage's partial reward; completes stages as it goes."""
        while self._stage < len(self._stages):
            stage = self._stages[self._stage]
            fraction = float(np.clip(stage.fraction(), 0.0, 1.0))
            if fraction < 1.0:
                return self._banked + stage.weight * fraction
            self._banked += stage.weight
            self._stage += 1
        return self._banked

    def _observe(self) -> dict:
        context = self.simulator.get_context()
        query = self.station.diagram.GetOutputPort("query_object").Eval(context)
        color, height = cameras.observe(query, self.station.scene_graph.world_frame_id(), self._rig)
        self._obs = {"color": color, "height": height}
        return {"color": color.copy(), "height": height.copy()}

    def _decode(self, action) -> tuple[np.ndarray, np.ndarray]:
        """(pick, place) as float arrays [row, col, θ], checked: finite, inside the map."""
        if not isinstance(action, dict) or set(action) != {"pick", "place"}:
            raise ValueError(f"action must be a dict with keys 'pick' and 'place', got {action!r}")
        out = []
        for key in ("pick", "place"):
            a = np.asarray(action[key], dtype=float).ravel()
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"action[{key!r}] must be 3 finite numbers [row, col, theta], got {action[key]!r}")
            if not (0 <= a[0] <= spec.HEIGHT - 1 and 0 <= a[1] <= spec.WIDTH - 1):
                raise ValueError(f"action[{key!r}] pixel ({a[0]}, {a[1]}) is outside the "
                                 f"{spec.HEIGHT}x{spec.WIDTH} heightmap")
            out.append(a)
        return out[0], out[1]

    def _run(self, primitive: str, p_W=(0.0, 0.0, 0.0), theta: float = 0.0, **request):
        """Simulate one primitive (retried once if its simulation fails; `request`: more fields of
        its PrimitiveRequest); its PrimitiveResult, or None when it failed on the retry too (the
        scene back to before it)."""
        request.setdefault("symmetric", False)
        try:
            return run_recoverable(self.station, self.simulator, primitive, p_W, theta,
                                   recoveries=self._recoveries, **request).result
        except SimulationFailed:
            return None

    def _held(self) -> int | None:
        """The pickable object the suction cup holds now, if any."""
        state = self.station.diagram.GetOutputPort("end_effector_state").Eval(self.simulator.get_context())
        return self._body_index.get(int(state[1])) if state[0] > 0.5 else None

    def _max_height_near(self, row: float, col: float, radius: float) -> float:
        """The highest point of the last map within `radius` (m) of (row, col)."""
        rows, cols = np.indices(spec.SHAPE)
        near = np.hypot(rows - row, cols - col) <= radius / spec.PIXEL_SIZE
        near[spec.pixel_index(row, col)] = True
        return float(self._obs["height"][near].max())

    def _place_at(self, held: int, xy, surface_z: float, theta: float):
        """Carry the held object over `xy` and let it go RELEASE_CLEARANCE above `surface_z`."""
        X_WO = self.pose(held)
        p_WT = tool_position(self.station, self.simulator.get_context())
        hang = p_WT[2] - (X_WO.translation()[2] - self.object_specs[held].half_height)
        tip_z = surface_z + hang + RELEASE_CLEARANCE
        return self._run("place", [*xy, tip_z - PLACE_FINGERTIP_HEIGHT - FINGERTIP_BELOW_TCP], theta)

    def _act(self, pick: np.ndarray, place: np.ndarray) -> dict:
        """Run the step's primitives (a pick and a place; sweeping-piles pushes); what they did,
        for `info`."""
        if self._max_height_near(pick[0], pick[1], self._reach) < FREE_HEIGHT:
            return {"pick_status": "skipped", "place_status": "", "picked": ""}
        r, c = spec.pixel_index(pick[0], pick[1])
        xy_pick = spec.pixel_to_xy(pick[0], pick[1])
        bottoms = [X.translation()[2] - s.half_height for X, s in
                   zip(map(self.pose, range(len(self._bodies))), self.object_specs)]
        result = self._run("pick", [*xy_pick, float(self._obs["height"][r, c])], pick[2])
        report = {"pick_status": "simulation_failed" if result is None else result.status, "place_status": "",
                  "picked": ""}
        held = self._held()
        if held is not None:
            report["picked"] = self.object_specs[held].name
            result = self._place_at(held, spec.pixel_to_xy(place[0], place[1]),
                                    self._max_height_near(place[0], place[1], PLACE_RADIUS), place[2])
            report["place_status"] = "simulation_failed" if result is None else result.status
            if self._held() is not None:  # the place never reached its release: put it back where it was
                self._place_at(held, xy_pick, bottoms[held], pick[2])
        if result is None or result.status != "infeasible" or held is not None:
            self._run("home")
        return report

    def _info(self) -> dict:
        return {"task_reward": float(self._total), "success": bool(self._total >= 1.0 - SUCCESS_EPS),
                "steps": self._steps, "stage": self._stage, "recoveries": recovery_records(self._recoveries)}

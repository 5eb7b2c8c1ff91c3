"""The grasp execution protocol of section 5.6: observe, choose a grasp, pick, place in the basket.

An attempt succeeds when an object ends inside the placement basket or, with `perch` (the
real-robot protocol on the Baxter bench), when it is in the air at the perch the pick lifts it to,
15 cm above the grasp, after a short hold there; a perched object is then taken out of the scene,
as the bench's operator took it from the gripper. A run ends when the table
is clear or after `max_failures` failed attempts in a row. Policies map what the camera sees to a
robot-frame grasp: GR-ConvNet through the station's `grasp` port, or a simple baseline (a
top-down grasp across the minor axis of the highest object's depth blob) for comparison.
A grasp that failed is not tried again unchanged while the scene around it stays as it was (the
depth heightmap within CHANGE_RADIUS of it, so a success elsewhere does not make it new): the
attempt takes the best candidate away from the failed ones, then the candidates turned a quarter turn.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import time
from collections import Counter
from typing import Callable

import numpy as np
from scipy import ndimage

from drake_manip.grasp import RobotGrasp
from drake_manip.objects import park
from drake_manip.planning import FINGERTIP_BELOW_TCP, PLACE_FINGERTIP_HEIGHT, PRE_HEIGHT, pick_tcp_height
from drake_manip.recovery import SimulationFailed, recoverable, run_recoverable
from drake_manip.snapshot import Recovery, Snapshot, recovery_records
from drake_manip.success import heightmap_changed, object_in_bin, object_lifted, object_perched

Policy = Callable[[object, object], list[RobotGrasp]]  # candidates, best first
SIMULATION_FAILED = "simulation failed"  # the outcome of an attempt whose simulation failed on its retry too
BASKET_RIM_CLEARANCE = 0.02  # m: the held object's lowest possible point above the rim at release
# Ten objects pile above the basket's 12 cm rim: one resting on the pile inside the basket's
# footprint, up to this far above the rim, is in the basket.
BASKET_PILE_ALLOWANCE = 0.15
PERCH_HOLD = 1.0  # s: the arm holds still at the perch this long before the object is checked
PERCHED = "held at perch"  # the outcome of a perch attempt that succeeded
NO_GRASP = "no grasp"  # the outcome of an attempt whose policy found nothing to grasp
# m: the baseline grasps the highest blob only if it stands this far above the table (a domino
# lying flat is 9 mm, so 1 cm left it ungrasped).
BASELINE_MIN_HEIGHT = 0.005


@dc.dataclass
class Attempt:
    """One pick-and-place attempt: the grasp chosen, how each stage ended, and its timings."""

    run: int
    index: int
    policy: str
    grasp: dict
    pick_status: str
    grasped: bool
    success: bool
    object: str | None
    times: dict
    outcome: str = ""  # in basket, dropped on table, dropped off table, not lifted, or no grasp (NO_GRASP)
    recoveries: list = dc.field(default_factory=list)  # drake_manip.snapshot.Recovery as dicts, one per failed simulation

    def tried(self) -> list[RobotGrasp]:
        """The grasp this attempt executed, as a list (empty when there was none)."""
        g = self.grasp
        return [RobotGrasp(p_RG=g["p_W"], yaw=g["yaw"], width=g["width"], quality=g["quality"])] if g else []


def grconvnet_policy(station, context) -> list[RobotGrasp]:
    """The station's GraspDetectorSystem grasps over the workspace (`over_workspace`), best first
    (build it with a grasp_detector): the camera's crop also sees beyond it, on the Baxter bench
    the arm itself, where GR-ConvNet found its best grasp."""
    grasps = [g for g in station.diagram.GetOutputPort("grasps").Eval(context) if over_workspace(station, g.p_RG)]
    if not grasps:
        raise ValueError("grasp detector: no grasp over the workspace")
    return grasps


def observed_heightmap(station, context) -> np.ndarray:
    """The depth heightmap of the station's heightmap workspace (its `depth_heightmap` port)."""
    return station.diagram.GetOutputPort("depth_heightmap").Eval(context)


def baseline_policy(station, context) -> list[RobotGrasp]:
    """Top-down grasp across the minor axis of the highest object's blob in the depth heightmap."""
    workspace, hm = station.heightmap_workspace(), observed_heightmap(station, context)
    if hm.max() < BASELINE_MIN_HEIGHT:
        raise ValueError(f"baseline policy: nothing higher than {BASELINE_MIN_HEIGHT * 1e3:.0f} mm in the workspace")
    peak = np.unravel_index(np.argmax(hm), hm.shape)
    blobs, _ = ndimage.label(hm > 0.5 * hm[peak])
    rows, cols = np.nonzero(blobs == blobs[peak])
    pts = np.column_stack([cols, rows]).astype(float)  # (x, y) cell coordinates
    center = pts.mean(axis=0)
    evals, evecs = np.linalg.eigh(np.cov((pts - center).T) if len(pts) > 2 else np.eye(2))
    minor = evecs[:, 0]
    p_W = workspace.pixel_to_world(center[1], center[0], float(hm[peak]))
    extent = np.ptp((pts - center) @ minor) * workspace.resolution
    return [RobotGrasp(p_RG=p_W, yaw=float(np.arctan2(minor[1], minor[0])), width=float(extent),
                       quality=1.0)]


#: The chapter-4 predictors (`--policy resnet-uni|resnet-multi`) are read from the same port: the
#: station is then built with their detector (models.resnet_grasp_detector) in GR-ConvNet's place.
POLICIES: dict[str, Policy] = {"grconvnet": grconvnet_policy, "baseline": baseline_policy,
                               "resnet-uni": grconvnet_policy, "resnet-multi": grconvnet_policy}
#: What `--policy both` runs on the same seeds.
BOTH = ("grconvnet", "baseline")


WORKSPACE_MARGIN = 0.01
RETRY_RADIUS = 0.02  # m: a candidate this close to a failed grasp, at about its yaw, is the same grasp
RETRY_YAW = np.deg2rad(20)


def _same_grasp(a: RobotGrasp, b: RobotGrasp) -> bool:
    """Within RETRY_RADIUS and RETRY_YAW of each other (yaw modulo a half turn: the jaws are symmetric)."""
    dyaw = abs((a.yaw - b.yaw + np.pi / 2) % np.pi - np.pi / 2)
    return bool(np.linalg.norm(a.p_RG - b.p_RG) < RETRY_RADIUS and dyaw < RETRY_YAW)


CHANGE_RADIUS = 0.06  # m: the heightmap this close to a failed grasp says whether the scene there changed
CHANGE_CELLS = 25     # cells (1 cm² at 2 mm) that must move by more than 1 cm


def still_failing(failed: list[tuple[RobotGrasp, np.ndarray]], hm: np.ndarray, workspace) -> list[tuple[RobotGrasp, np.ndarray]]:
    """The failed grasps (each with the heightmap seen after it failed) around which `hm` shows
    no change: trying them again would meet the same scene."""
    rows, cols = np.indices(hm.shape)
    kept = []
    for grasp, hm_then in failed:
        row, col = workspace.world_to_pixel(grasp.p_RG)
        near = np.hypot(rows - row, cols - col) <= CHANGE_RADIUS / workspace.resolution
        if not heightmap_changed(hm_then[near], hm[near], min_cells=CHANGE_CELLS):
            kept.append((grasp, hm_then))
    return kept


def untried(candidates: list[RobotGrasp], failed: list[RobotGrasp]) -> list[RobotGrasp]:
    """The candidates, then each turned a quarter turn, less those that repeat a failed grasp;
    all candidates if every one does (nothing new to try)."""
    turned = [dc.replace(g, yaw=g.yaw + np.pi / 2) for g in candidates]
    fresh = [g for g in candidates + turned if not any(_same_grasp(g, f) for f in failed)]
    return fresh or candidates


def objects_on_table(station, context) -> list[str]:
    """Names of the objects still in the workspace (the area the camera crop covers): the
    protocol runs until it is empty; an object pushed or rolled out of it is out of play."""
    table_height = station.scenario.workspace.table_height
    names = []
    for name, X_WO in station.diagram.GetOutputPort("object_poses").Eval(context).items():
        p = X_WO.translation()
        in_bin = any(object_in_bin(p, b, table_height) for b in station.bins.values())
        if over_workspace(station, p) and not in_bin:
            names.append(name)
    return names


def over_workspace(station, p_W) -> bool:
    """World point `p_W` lies over the workspace (its bounds and WORKSPACE_MARGIN), from 2 cm below
    the table to 30 cm above it."""
    ws = station.scenario.workspace
    lo = np.array(ws.bounds_min) - WORKSPACE_MARGIN
    hi = np.array(ws.bounds_max) + WORKSPACE_MARGIN
    p = np.asarray(p_W, dtype=float)
    return bool(np.all(p[:2] >= lo) and np.all(p[:2] <= hi) and ws.table_height - 0.02 < p[2] < ws.table_height + 0.3)


def _positions(station, context) -> dict[str, np.ndarray]:
    return {n: X.translation().copy() for n, X in station.diagram.GetOutputPort("object_poses").Eval(context).items()}


def _in_basket(station, positions: dict[str, np.ndarray]) -> set[str]:
    ws = station.scenario.workspace
    if ws.basket is None:  # the perch protocol's cell
        return set()
    return {n for n, p in positions.items()
            if object_in_bin(p, ws.basket, ws.table_height, above_rim=BASKET_PILE_ALLOWANCE)}


def _outcome(station, p_before: dict, p_lifted: dict, p_after: dict) -> str:
    """Where the object the pick lifted ended up, for the attempt's record."""
    lifted = [n for n in p_lifted if object_lifted(p_before[n][2], p_lifted[n][2])]
    if not lifted:
        return "not lifted"
    ws = station.scenario.workspace
    if lifted[0] in _in_basket(station, p_after):
        return "in basket"
    p = p_after[lifted[0]]
    lo, hi = ws.table_xy()
    on_table = bool(np.all(p[:2] >= lo) and np.all(p[:2] <= hi) and p[2] > ws.table_height - 0.02)
    return "dropped on table" if on_table else "dropped off table"


def _release_height(station, grasp: RobotGrasp) -> float:
    """The place height over the basket for an object picked with `grasp`: it may reach from the
    fingertips down to the table it stood on, and that much is kept BASKET_RIM_CLEARANCE above the
    rim, so the arm never presses it into the pile already in the basket (which blew up the
    contact solve of clutter seed 2012)."""
    ws, ee = station.scenario.workspace, station.scenario.end_effector
    fingertip = float(pick_tcp_height(grasp.p_RG[2], ws.table_height, ee)) - FINGERTIP_BELOW_TCP
    rim = ws.table_height + ws.basket.wall + ws.basket.inner_size[2]
    return rim + BASKET_RIM_CLEARANCE + (fingertip - ws.table_height) - PLACE_FINGERTIP_HEIGHT


def attempt_pick_and_place(station, simulator, policy: Policy, policy_name: str, run: int,
                           index: int, failed: list[RobotGrasp] = (), perch: bool = False) -> Attempt:
    """Observe, detect, pick, and (if something is held) place it in the basket, then go home;
    with `perch`, hold at the perch the pick lifted to and take a perched object out of the scene.
    `failed`: grasps that failed where the scene has not changed since, not to be repeated (`untried`).
    Each primitive is `recoverable`; one whose retry fails too sets the scene back to before the
    attempt, which is recorded as a simulation failure (its recoveries say why)."""
    basket = station.scenario.workspace.basket
    if basket is None and not perch:
        raise ValueError(f"scenario {station.scenario.name!r} has no workspace.basket to place into")
    context = simulator.get_mutable_context()
    start = Snapshot(station, simulator)
    recoveries: list[Recovery] = []
    step = functools.partial(run_recoverable, station, simulator, recoveries=recoveries)
    p_before = _positions(station, context)
    times = {}
    t0 = time.perf_counter()
    try:
        candidates = policy(station, context)
    except ValueError as e:
        times["detect"] = time.perf_counter() - t0
        return Attempt(run, index, policy_name, {}, f"{NO_GRASP}: {e}", False, False, None, times, NO_GRASP)
    times["detect"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    record = {}
    try:
        for grasp in untried(candidates, list(failed)):  # the next one only when the arm cannot reach this one
            record = {"p_W": [round(float(v), 4) for v in grasp.p_RG], "yaw": round(float(grasp.yaw), 4),
                      "width": round(float(grasp.width), 4), "quality": round(float(grasp.quality), 4)}
            pick = step("pick", grasp.p_RG, grasp.yaw).result
            if pick.status != "infeasible":
                break
        times["pick"] = time.perf_counter() - t0
        p_lifted = _positions(station, context)
        perched = []
        if perch:
            t0 = time.perf_counter()
            recoverable(station, simulator, "perch", lambda: station.advance(simulator, context.get_time() + PERCH_HOLD),
                        recoveries)
            perched = _take_perched(station, context, p_before)
            times["perch"] = time.perf_counter() - t0
        elif pick.grasped:
            t0 = time.perf_counter()
            step("place", (*basket.center_xy, _release_height(station, grasp)), 0.0)
            times["place"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        step("home")
        recoverable(station, simulator, "settle", lambda: station.advance(simulator, context.get_time() + 0.3),
                    recoveries)  # let a dropped object come to rest
        times["home"] = time.perf_counter() - t0
    except SimulationFailed as error:
        start.restore()
        return Attempt(run, index, policy_name, record, f"{SIMULATION_FAILED}: {error}", False, False, None,
                       times, SIMULATION_FAILED, recovery_records(recoveries))
    p_after = _positions(station, context)
    placed = perched or sorted(_in_basket(station, p_after) - _in_basket(station, p_before))
    outcome = PERCHED if perched else _outcome(station, p_before, p_lifted, p_after)
    return Attempt(run, index, policy_name, record, pick.status, bool(pick.grasped), bool(placed),
                   placed[0] if placed else None, times, outcome, recovery_records(recoveries))


def _take_perched(station, context, p_before: dict[str, np.ndarray]) -> list[str]:
    """The objects in the air at the perch (`object_perched`), parked out of the scene."""
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    p_now, perched = _positions(station, context), []
    for i, spec in enumerate(station.objects):
        if object_perched(p_before[spec.name][2], p_now[spec.name][2], PRE_HEIGHT):
            park(station.plant, plant_context, station.object_body(i), i)
            perched.append(spec.name)
    return perched



def simulation_failure(run: int, index: int, policy: str, error: Exception) -> Attempt:
    """The record of an attempt whose simulation could not go on (its worker died, or spawning
    failed): kept in the results, with the message, but not counted as an attempt of the policy."""
    return Attempt(run, index, policy, {}, f"{SIMULATION_FAILED}: {error}", False, False, None, {}, SIMULATION_FAILED)


def summarize(attempts: list[Attempt]) -> dict:
    """Attempts, successes, pick success rate (successes / attempts) and how often each outcome
    occurred, per policy; attempts whose simulation failed are counted apart."""
    out = {}
    for policy in sorted({a.policy for a in attempts}):
        failed_sims = sum(a.outcome == SIMULATION_FAILED for a in attempts if a.policy == policy)
        mine = [a for a in attempts if a.policy == policy and a.outcome != SIMULATION_FAILED]
        successes = sum(a.success for a in mine)
        walls = [sum(a.times.values()) for a in mine]
        recoveries = [r for a in attempts if a.policy == policy for r in a.recoveries]
        out[policy] = {"attempts": len(mine), "successes": successes,
                       "pick_success_rate": successes / len(mine) if mine else 0.0,
                       "outcomes": dict(sorted(Counter(a.outcome for a in mine).items())),
                       "wall_s_per_attempt_median": float(np.median(walls)) if walls else 0.0,
                       "simulation_failures": failed_sims,
                       "recoveries": len(recoveries),
                       "recovered": sum(r["recovered"] for r in recoveries)}
    return out

"""Mixed-item bin picking with suction (dissertation, chapter 6): move every object from one bin to the other.

The suction cell's bins[0] starts as the source bin and bins[1] as the destination. There are two
heightmap workspaces, the station's bin heightmaps (`<bin>_depth_heightmap`): each the 0.448 m
square recentred on a bin, heights measured from that bin's floor. The observation, and the (row, col) of push and pick actions, cover the current
source bin; a place action's (row, col) is the same cell of the destination bin's workspace (its z
from that bin's heightmap), so a place always goes into the destination bin.

When no object in play is left in the source bin (and none is held), the bins swap roles and the
observation moves to the new source: `info["bins_swapped"]` marks that step. The task is done
after `transfers` swaps; it ends early ("objects_lost") if both bins are empty. Progress P is the
cleared fraction of the source bin's floor (walls masked out); a place succeeds when the object it
let go lies in the destination bin. An object dropped outside both bins stays where it fell and
is left out of the transfers (`info["objects_outside_bins"]`).

A pick on a tilted face comes in tilted: its request carries the normal of the plane fitted to
the heightmap around the pixel (`surface_normal`) turned towards vertical as far as the cup's seal
cone allows (`approach_normal`), since the cup seals only within that cone (a box lying tilted at
39° against another had been unpickable from above) and an arm reaching in steeply is often
blocked on the way down (CHANGELOG, a8a5e80).

The learner's candidates stay inside the bins (`candidate_region`): picks over a bin's floor, not
on its walls' rims, and places far enough from the walls that the released object lands inside.
"""

from __future__ import annotations

import numpy as np

from drake_manip.camera import Workspace
from drake_manip.envs.base import ACTIONS_PER_OBJECT, PrimitiveEnv, Transition, task_scenario
from drake_manip.scenario import BinConfig, Scenario
from drake_manip.success import object_in_bin

WALL_MARGIN = 0.01  # m: heightmap cells this close to a bin wall are left out of progress and picks
PLACE_MARGIN = 0.04  # m: places keep this far from the walls, about half a household item's footprint
#: rad: an approach stops this far inside the seal cone (the fitted normal is a few degrees off).
SEAL_MARGIN = np.deg2rad(5.0)
#: rad: the steepest approach (beyond it the arm would reach in sideways).
MAX_APPROACH_TILT = np.deg2rad(60.0)
NORMAL_RADIUS = 0.015  # m: the plane is fitted over the cells within the cup's radius
NORMAL_STEP = 0.015    # m: cells this much higher or lower than the pixel's belong to another surface


def surface_normal(depth: np.ndarray, resolution: float, row: int, col: int, *, radius: float = NORMAL_RADIUS,
                   step: float = NORMAL_STEP) -> np.ndarray:
    """Unit normal n_W (z up) of the plane fitted by least squares to the heightmap cells within
    `radius` of (row, col) whose heights lie within `step` of its own; +z where fewer than three
    finite cells qualify. Heightmap rows run along world +y and columns along +x."""
    depth = np.asarray(depth, dtype=float)
    if not (0 <= row < depth.shape[0] and 0 <= col < depth.shape[1]):
        raise ValueError(f"pixel ({row}, {col}) lies outside the {depth.shape} heightmap")
    r = max(1, int(round(radius / resolution)))
    r0, r1, c0, c1 = max(0, row - r), min(depth.shape[0], row + r + 1), max(0, col - r), min(depth.shape[1], col + r + 1)
    d_row, d_col = np.mgrid[r0 - row:r1 - row, c0 - col:c1 - col]
    z = depth[r0:r1, c0:c1]
    use = (d_row**2 + d_col**2 <= r * r) & np.isfinite(z) & (np.abs(z - depth[row, col]) <= step)
    if np.count_nonzero(use) < 3:
        return np.array([0.0, 0.0, 1.0])
    A = np.column_stack((d_col[use] * resolution, d_row[use] * resolution, np.ones(np.count_nonzero(use))))
    (a, b, _), *_ = np.linalg.lstsq(A, z[use], rcond=None)
    n = np.array([-a, -b, 1.0])
    return n / np.linalg.norm(n)


def approach_normal(n_W: np.ndarray, seal_angle: float) -> np.ndarray | None:
    """The direction a suction pick approaches along, for a face of unit normal `n_W` and a cup
    that seals within `seal_angle` (rad) of the normal: None (straight down) where that cone, less
    SEAL_MARGIN, reaches vertical; else tilted towards the normal only as far as the cone needs,
    at most MAX_APPROACH_TILT."""
    tilt = float(np.arccos(np.clip(n_W[2], -1.0, 1.0)))
    needed = min(tilt - (seal_angle - SEAL_MARGIN), MAX_APPROACH_TILT)
    if needed <= 0:
        return None
    horizontal = np.asarray(n_W[:2], dtype=float) / np.linalg.norm(n_W[:2])
    return np.array([*(np.sin(needed) * horizontal), np.cos(needed)])


def interior_mask(workspace: Workspace, bin_cfg: BinConfig, margin: float = WALL_MARGIN) -> np.ndarray:
    """Cells of `workspace` whose centres lie over the bin's floor, at least `margin` from a wall."""
    rows, cols = np.indices(workspace.shape)
    offset = workspace.center_of(rows, cols) - np.asarray(bin_cfg.center_xy, dtype=float)
    half = np.asarray(bin_cfg.inner_size[:2], dtype=float) / 2 - margin
    return np.all(np.abs(offset) <= half, axis=-1)


class SuctionBinPicking(PrimitiveEnv):
    """Pick `num_objects` household objects out of the source bin and place them in the other.

    The objects are fixed per env by `object_seed`; their drop poses over the source bin come from
    the seed given to `reset`. Other keyword arguments go to `PrimitiveEnv`; the action cap
    defaults to ACTIONS_PER_OBJECT per object and transfer.
    """

    def __init__(self, num_objects: int = 10, *, object_set: str = "household", object_seed: int = 0,
                 transfers: int = 2, scenario: str | Scenario = "suction_cell",
                 max_actions: int | None = None, objects_dir: str | None = None, **kwargs):
        if num_objects < 1 or transfers < 1:
            raise ValueError(f"num_objects and transfers must be positive, got {num_objects}, {transfers}")
        self.transfers = transfers
        super().__init__(task_scenario(scenario, object_set, num_objects, object_seed, False, objects_dir),
                         max_actions=max_actions or ACTIONS_PER_OBJECT * num_objects * transfers, **kwargs)
        bins = self.station.scenario.workspace.bins
        if len(bins) < 2:
            raise ValueError(f"bin picking needs a scenario with two bins, got {[b.name for b in bins]}")
        self.bins = list(bins[:2])
        self.bin_workspaces = [self.station.heightmap_workspace(b.name) for b in self.bins]
        self._interiors = [interior_mask(ws, b) for ws, b in zip(self.bin_workspaces, self.bins)]
        self._place_regions = [interior_mask(ws, b, PLACE_MARGIN) for ws, b in zip(self.bin_workspaces, self.bins)]
        self._source = 0
        self._swaps = 0
        self._swapped = False
        self.obs_workspace = self.bin_workspaces[0]

    @property
    def source_bin(self) -> BinConfig:
        return self.bins[self._source]

    @property
    def destination_bin(self) -> BinConfig:
        return self.bins[1 - self._source]

    def _in_bin(self, bin_cfg: BinConfig) -> np.ndarray:
        """Which objects in play, and not held, lie inside `bin_cfg`."""
        table = self.station.scenario.workspace.table_height
        inside = np.array([object_in_bin(p, bin_cfg, table) for p in self._positions()], bool)
        inside[self._held()] = False
        return inside & self._in_play

    def _spawn(self, rng: np.random.Generator, options: dict) -> None:
        self._source, self._swaps, self._swapped = 0, 0, False
        self.obs_workspace = self.bin_workspaces[0]
        super()._spawn(rng, options)

    def _progress_mask(self) -> np.ndarray:
        return self._interiors[self._source]

    def _action_workspace(self, primitive: str) -> Workspace:
        return self.bin_workspaces[1 - self._source] if primitive == "place" else self.obs_workspace

    def _request_options(self, primitive: str, depth: np.ndarray, workspace: Workspace, row: int,
                         col: int) -> dict:
        """A pick approaches along the surface normal where the face is tilted (module docstring)."""
        if primitive != "pick":
            return {}
        seal_angle = np.deg2rad(self.station.scenario.end_effector.seal_angle_deg)
        return {"normal_W": approach_normal(surface_normal(depth, workspace.resolution, row, col), seal_angle)}

    def candidate_region(self, primitive: str) -> np.ndarray:
        """Picks (and pushes) over the source bin's floor, places PLACE_MARGIN inside the
        destination's walls (module docstring)."""
        return self._place_regions[1 - self._source] if primitive == "place" else self._interiors[self._source]

    def _place_success(self, t: Transition, depth_before: np.ndarray, depth_after: np.ndarray) -> bool:
        table = self.station.scenario.workspace.table_height
        released = set(t.held_before) - set(t.held_after)
        return any(object_in_bin(t.p_WO_after[i], self.destination_bin, table) for i in released)

    def _advance_task(self, t: Transition) -> bool:
        self._swapped = (not t.held_after and not np.any(self._in_bin(self.source_bin))
                         and bool(np.any(self._in_bin(self.destination_bin))))
        if self._swapped:
            self._source = 1 - self._source
            self._swaps += 1
            self.obs_workspace = self.bin_workspaces[self._source]
        return self._swapped

    def _task_done_reason(self) -> str:
        if self._swaps >= self.transfers:
            return "task_done"
        if not np.any(self._in_bin(self.source_bin) | self._in_bin(self.destination_bin)) and not self._held():
            return "objects_lost"
        return ""

    def _task_info(self) -> dict:
        """The bins' roles and counts; `objects_outside_bins` are those in play, not held, in neither
        bin (dropped on the way or thrown out), which the transfers leave out."""
        in_source, in_destination = self._in_bin(self.source_bin), self._in_bin(self.destination_bin)
        outside = self._in_play & ~in_source & ~in_destination
        outside[self._held()] = False
        return {"source_bin": self.source_bin.name, "swaps": self._swaps, "bins_swapped": self._swapped,
                "objects_in_source": int(np.count_nonzero(in_source)),
                "objects_in_destination": int(np.count_nonzero(in_destination)),
                "objects_outside_bins": int(np.count_nonzero(outside))}

"""Block stacking (dissertation, chapter 6): build a stack of `goal_height` cubes from 10 on the table.

Cubes (5 cm) are dropped at random over the workspace. Progress P is the stack height measured from
the depth heightmap over the goal height (`stacking_progress`; a level counts only with a flat top
seen at its height, so a cube left leaning on another earns nothing); a place succeeds when that
height grew, and a step that lowers it is flagged as a progress reversal. The
task is done when the ground-truth stack (`stack_height` of the cubes not in the gripper) reaches
the goal; `info` reports both heights. The cell's fingers are coupled (`coupled_fingers`): with
independent fingers a scripted place on ground truth failed 10 of 51 times, the cube pulled
sideways as the grip eased off (`tools/stacking_oracle.py --trace` shows it). The learner's
places go on cubes only (`place_on_objects`), its picks and places keep `candidate_inset`
inside a cube's outline, and its picks turn square to the cube's faces (`align_picks`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from drake_manip.envs.base import FREE_HEIGHT, PrimitiveEnv, Transition, task_scenario
from drake_manip.rl.reward import stacking_progress
from drake_manip.scenario import Scenario
from drake_manip.success import stack_height, stack_height_from_depth

BLOCK_SIZE = 0.05       # m, the edge of the "cubes" object set
ACTIONS_PER_LEVEL = 10  # default action cap: this many primitives per block to add


def face_yaw(depth: np.ndarray, row: int, col: int, tolerance: float = 0.01) -> float | None:
    """Yaw (rad, in [0, π/2), in the heightmap's column-row frame, which is world x-y) of the flat top
    seen at cell (row, col): the turn of the smallest rectangle around the connected cells within
    `tolerance` (m) of its height; None on bare surface."""
    height = depth[row, col]
    if not height > FREE_HEIGHT:
        return None
    patches, _ = ndimage.label(np.abs(depth - height) < tolerance)
    rows, cols = np.nonzero(patches == patches[row, col])
    phi = np.radians(np.arange(0.0, 90.0, 0.5))
    u = np.outer(cols, np.cos(phi)) + np.outer(rows, np.sin(phi))
    v = np.outer(rows, np.cos(phi)) - np.outer(cols, np.sin(phi))
    return float(phi[np.argmin(np.ptp(u, axis=0) * np.ptp(v, axis=0))])


def square_to(theta: float, yaw: float) -> float:
    """The angle nearest θ that is square to a cube of this yaw (yaw + a multiple of π/2)."""
    quarter = np.pi / 2
    return float(yaw + quarter * np.round((theta - yaw) / quarter))


class BlockStacking(PrimitiveEnv):
    """Stack `num_cubes` cubes into a tower `goal_height` (2..5) high, by picking and placing.

    The cube drop poses come from the seed given to `reset`; `coupled_fingers` sets the gripper's
    `end_effector.coupled_fingers` on the cell, `align_picks` overrides the class's; other keyword
    arguments go to `PrimitiveEnv`.
    The action cap defaults to ACTIONS_PER_LEVEL · (goal_height − 1).
    """

    place_on_objects = True  # a cube placed on the table never raises the stack
    #: Picks and places aim at most 5 mm (per axis, on a lone upright cube) off a cube's centre. A
    #: pick anywhere on a cube can hold it off the tool's axis along the jaws, and a place anywhere
    #: on a top can leave it over an edge: with 15 mm (10 mm off centre) a learner's greedy places
    #: failed from about 12 mm off the top cube's centre, and its snapshot 1,000 completed none of
    #: 5 test runs; with 20 mm, 26 of 30 at 70.8 % action efficiency.
    candidate_inset = 0.4 * BLOCK_SIZE
    #: Picks turn to the nearer angle square to the cube's faces seen in depth (`face_yaw`) instead of
    #: taking the learner's. The finger pads do not square a cube gripped askew, and a cube held askew
    #: knocks the column it is released on: a scripted policy picking 22.5° off the yaw failed 3 of 44
    #: places, one square to it 1 of 103, one placing 22.5° off 0 of 33; the shipped stacking weights
    #: went from 81.9 to 87.6 % action efficiency on the 30 test scenes with aligned picks. The
    #: keyword `align_picks` of `__init__` sets it for one env.
    align_picks = True

    def __init__(self, goal_height: int = 4, num_cubes: int = 10, *, scenario: str | Scenario = "rl_cell",
                 max_actions: int | None = None, coupled_fingers: bool = True, align_picks: bool | None = None,
                 **kwargs):
        if not 2 <= goal_height <= num_cubes:
            raise ValueError(f"goal_height must be in 2..num_cubes ({num_cubes}), got {goal_height}")
        self.goal_height = goal_height
        if align_picks is not None:
            self.align_picks = bool(align_picks)
        cell = task_scenario(scenario, "cubes", num_cubes, 0, False)
        cell.end_effector.coupled_fingers = coupled_fingers
        super().__init__(cell, max_actions=max_actions or ACTIONS_PER_LEVEL * (goal_height - 1), **kwargs)

    def _executed_angle(self, primitive, depth, row, col, k) -> float:
        theta = super()._executed_angle(primitive, depth, row, col, k)
        yaw = face_yaw(depth, row, col) if self.align_picks and primitive == "pick" else None
        return theta if yaw is None else square_to(theta, yaw) % np.pi  # a pick's θ repeats every π

    def _height_from_depth(self, depth_hm: np.ndarray) -> int:
        return stack_height_from_depth(depth_hm, BLOCK_SIZE, self.obs_workspace.resolution)

    def _true_height(self) -> int:
        """Ground truth: the tallest column of cubes in play, not counting a cube in the gripper."""
        on_table = self._in_play.copy()
        on_table[self._held()] = False
        p_WO = self._positions()[on_table]
        return stack_height(p_WO, BLOCK_SIZE, self.obs_workspace.z_table) if len(p_WO) else 0

    def _progress(self, depth_hm: np.ndarray) -> float:
        return stacking_progress(depth_hm, BLOCK_SIZE, self.obs_workspace.resolution, self.goal_height)

    def _place_success(self, t: Transition, depth_before: np.ndarray, depth_after: np.ndarray) -> bool:
        return self._height_from_depth(depth_after) > self._height_from_depth(depth_before)

    def _progress_reversal(self, depth_before: np.ndarray, depth_after: np.ndarray) -> bool:
        return self._height_from_depth(depth_after) < self._height_from_depth(depth_before)

    def _task_done_reason(self) -> str:
        return "task_done" if self._true_height() >= self.goal_height else ""

    def _task_info(self) -> dict:
        return {"goal_height": self.goal_height, "stack_height": self._true_height(),
                "stack_height_depth": self._height_from_depth(self._obs[1])}

"""Dense clutter removal (dissertation, chapter 6): pick every object out of the workspace.

Random toy blocks (10 for training, 30 for testing: `num_objects`) are dropped into the drop box in
the middle of the workspace, which is lifted away once they settle. A successful pick removes the
picked object from the scene as soon as the lift has raised it, before the arm goes home (VPG's
simulation does the same): it is parked, locked at rest, far outside the camera view (see
`PrimitiveEnv._park`), the equivalent of dropping it into a bin off the table. The task is done
when no object in play has its origin over the workspace (objects pushed off it count as gone).
Progress P is the fraction of the initially occupied heightmap area that is now clear.
"""

from __future__ import annotations

import numpy as np

from drake_manip.envs.base import ACTIONS_PER_OBJECT, PrimitiveEnv, task_scenario
from drake_manip.scenario import Scenario


class ClutterRemoval(PrimitiveEnv):
    """Clear `num_objects` randomly dropped objects from the workspace by pushing and picking.

    The objects themselves (kinds, sizes) are fixed per env by `object_seed`; their drop poses
    come from the seed given to `reset`; `objects_dir` takes the user's meshes instead of `object_set`. Other keyword arguments go to `PrimitiveEnv`; the action
    cap defaults to ACTIONS_PER_OBJECT per object.
    """

    removes_picked = True

    def __init__(self, num_objects: int = 10, *, object_set: str = "toy_blocks", object_seed: int = 0,
                 drop_box: bool = True, scenario: str | Scenario = "rl_cell",
                 max_actions: int | None = None, objects_dir: str | None = None, **kwargs):
        if num_objects < 1:
            raise ValueError(f"num_objects must be at least 1, got {num_objects}")
        super().__init__(task_scenario(scenario, object_set, num_objects, object_seed, drop_box, objects_dir),
                         max_actions=max_actions or ACTIONS_PER_OBJECT * num_objects, **kwargs)

    def _task_done_reason(self) -> str:
        return "" if np.any(self._in_workspace(self._positions(), self.obs_workspace)) else "task_done"

    def _task_info(self) -> dict:
        return {"objects_removed": self._objects_total - int(np.count_nonzero(self._in_play))}

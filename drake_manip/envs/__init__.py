"""Gymnasium environments of the multi-step manipulation tasks (dissertation, chapter 6), one primitive a step.

Importing this package registers them with gymnasium: `gymnasium.make("drake_manip/ClutterRemoval-v0")`,
`.../ChallengingArrangements-v0`, `.../BlockStacking-v0`, `.../SuctionBinPicking-v0`; keyword
arguments of `make` go to the constructors.
"""

import gymnasium

from drake_manip.envs.arrangements import ChallengingArrangements
from drake_manip.envs.base import PRIMITIVES, PrimitiveEnv, Transition
from drake_manip.envs.clutter import ClutterRemoval
from drake_manip.envs.stacking import BlockStacking
from drake_manip.envs.suction import SuctionBinPicking

__all__ = ["PRIMITIVES", "PrimitiveEnv", "Transition", "ClutterRemoval", "ChallengingArrangements",
           "BlockStacking", "SuctionBinPicking", "TASK_IDS"]

#: The registered gymnasium id of each task, by the task name the training and evaluation CLIs take.
TASK_IDS = {}
for _task, _env in (("clutter", ClutterRemoval), ("arrangements", ChallengingArrangements),
                    ("stacking", BlockStacking), ("suction", SuctionBinPicking)):
    TASK_IDS[_task] = f"drake_manip/{_env.__name__}-v0"
    gymnasium.register(id=TASK_IDS[_task], entry_point=f"{_env.__module__}:{_env.__name__}")

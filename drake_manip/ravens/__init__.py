"""Ravens-10 pick-and-place tasks (Zeng et al., 2020) in a Drake cell, as gymnasium environments.

Importing this package registers each task as `drake_manip/Ravens-<task>-v0`, e.g.
`gymnasium.make("drake_manip/Ravens-place-red-in-green-v0")`. The interface (observation, action,
reward, oracle) is in `drake_manip.ravens.env`, the heightmap grid in `heightmap_spec`, the
demonstration recorder in `drake_manip.ravens.demos`.
"""

import gymnasium

#: Each built task's env class, by its Ravens name (in the order of the benchmark's table).
TASKS = {
    "place-red-in-green": "drake_manip.ravens.tasks.place_red_in_green:PlaceRedInGreen",
    "block-insertion": "drake_manip.ravens.tasks.block_insertion:BlockInsertion",
    "align-box-corner": "drake_manip.ravens.tasks.align_box_corner:AlignBoxCorner",
    "stack-block-pyramid": "drake_manip.ravens.tasks.stack_block_pyramid:StackBlockPyramid",
    "towers-of-hanoi": "drake_manip.ravens.tasks.towers_of_hanoi:TowersOfHanoi",
    "palletizing-boxes": "drake_manip.ravens.tasks.palletizing_boxes:PalletizingBoxes",
    "assembling-kits": "drake_manip.ravens.tasks.assembling_kits:AssemblingKits",
    "packing-boxes": "drake_manip.ravens.tasks.packing_boxes:PackingBoxes",
    "manipulating-rope": "drake_manip.ravens.tasks.manipulating_rope:ManipulatingRope",
    "sweeping-piles": "drake_manip.ravens.tasks.sweeping_piles:SweepingPiles",
}


#: The gymnasium id of a Ravens task (`env_id` checks the task is built).
ENV_ID = "drake_manip/Ravens-{task}-v0"


def env_id(task: str) -> str:
    """The registered gymnasium id of a task; ValueError naming the built tasks if unknown."""
    if task not in TASKS:
        raise ValueError(f"unknown Ravens task {task!r}; built tasks: {', '.join(TASKS)}")
    return ENV_ID.format(task=task)


for _task, _entry in TASKS.items():
    gymnasium.register(id=env_id(_task), entry_point=_entry)

"""The actions RoManNet chooses among, greedy and explored alike, and those a test run leaves out.

Candidates (:func:`candidate_mask`, within the env's `candidate_region` by :func:`env_candidates`): holding
an object, only a place (on an occupied heightmap cell where the env's `place_on_objects` says a
place is useful only on an object, as in stacking); otherwise a pick on an occupied heightmap
cell (at least the env's `candidate_inset` inside an object, for stacking) or a push starting on
free table 2–6 cm from an object (the push starts at the cell's
surface and sweeps 10 cm, so it can only move something it starts beside).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from drake_manip.envs import PrimitiveEnv
from drake_manip.envs.base import FREE_HEIGHT
from drake_manip.models.romannet import PRIMITIVES


#: Push candidates start on free table this far (m) from the nearest occupied cell.
PUSH_MIN_CLEARANCE = 0.02
PUSH_REACH = 0.06
#: Heightmap cells (1 cm at 2 mm a cell) around a failed action that `avoid_repeats` leaves out.
REPEAT_RADIUS = 5


def candidate_mask(depth: np.ndarray, holding: bool, resolution: float, place_on_objects: bool = False,
                   inset: float = 0.0) -> np.ndarray:
    """3×H×W bool (PRIMITIVES order) of the actions worth considering (module docstring).

    With nothing visible, push and pick may go anywhere (the env skips them as failed attempts),
    and so may a place that should go on an object. `inset` (m) keeps picks, and places on
    objects, that far inside the occupied area, where any cell is (else on the occupied area).
    """
    mask = np.zeros((len(PRIMITIVES), *depth.shape), bool)
    occupied = depth > FREE_HEIGHT
    target = occupied
    if inset > 0:
        inside = ndimage.distance_transform_edt(occupied) * resolution >= inset
        target = inside if inside.any() else occupied
    if holding:
        mask[PRIMITIVES.index("place")] = target if place_on_objects and occupied.any() else True
        return mask
    if not occupied.any():
        mask[[PRIMITIVES.index("push"), PRIMITIVES.index("pick")]] = True
        return mask
    clearance = ndimage.distance_transform_edt(~occupied) * resolution
    mask[PRIMITIVES.index("push")] = (clearance >= PUSH_MIN_CLEARANCE) & (clearance <= PUSH_REACH)
    mask[PRIMITIVES.index("pick")] = target
    return mask


def env_candidates(env: PrimitiveEnv, obs: dict, info: dict) -> np.ndarray:
    """:func:`candidate_mask` of an observation of `env` and the info that came with it, within
    the env's `candidate_region` of each primitive (the whole region where that leaves none of a
    primitive the mask allowed: nothing left to pick on the floor, say)."""
    mask = candidate_mask(obs["depth"], bool(info["objects_held"]), env.obs_workspace.resolution, env.place_on_objects,
                          env.candidate_inset)
    for p, primitive in enumerate(PRIMITIVES):
        region = env.candidate_region(primitive)
        if region is not None and mask[p].any():
            inside = mask[p] & region
            mask[p] = inside if inside.any() else region
    return mask


def failed_action_mask(shape: tuple[int, int], failed: list[tuple[int, int, int]], radius: int) -> np.ndarray:
    """3×H×W bool (PRIMITIVES order): True within `radius` cells of each failed (primitive index,
    row, col), the actions a greedy test run with `avoid_repeats` leaves out."""
    mask = np.zeros((len(PRIMITIVES), *shape), bool)
    rows, cols = np.ogrid[:shape[0], :shape[1]]
    for primitive, row, col in failed:
        mask[primitive] |= (rows - row) ** 2 + (cols - col) ** 2 <= radius ** 2
    return mask

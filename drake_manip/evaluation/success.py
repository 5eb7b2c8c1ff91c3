"""Success detection for primitives: ground truth the simulator knows, and what a robot observes.

Ground truth (for evaluation): an object held after lifting, an object inside a bin, the stack
height. Observable (for rewards): the heightmap changed (a push succeeds when more than 300 cells
changed by more than 1 cm, as in the public VPG code), the stack height from a depth heightmap.
The gripper stopping before fully closed is reported by the planner (`PrimitiveResult.grasped`).
"""

from __future__ import annotations

import numpy as np

from drake_manip.scenario import BinConfig

PUSH_MIN_CELLS = 300
PUSH_MIN_DELTA = 0.01


def object_lifted(z_before: float, z_after: float, min_rise: float = 0.05) -> bool:
    """Ground truth: the object rose at least `min_rise` metres (held after the lift)."""
    return bool(z_after - z_before >= min_rise)


def object_in_bin(p_WO, bin_cfg: BinConfig, table_height: float, *, above_rim: float = 0.0) -> bool:
    """Ground truth: the object's origin lies inside the bin's inner volume, or up to `above_rim`
    metres above its rim inside its footprint (on top of a pile of objects in the bin)."""
    p = np.asarray(p_WO, dtype=float)
    half = np.asarray(bin_cfg.inner_size[:2], dtype=float) / 2
    inside_xy = np.all(np.abs(p[:2] - np.asarray(bin_cfg.center_xy, dtype=float)) <= half)
    floor = table_height + bin_cfg.wall
    return bool(inside_xy and floor <= p[2] <= floor + bin_cfg.inner_size[2] + above_rim)


def stack_columns(p_WOs, block_size: float, table_height: float, *, xy_tolerance: float | None = None
                  ) -> list[list[int]]:
    """Ground truth: the columns of stacked blocks, each the indices of its blocks from the table up.

    Blocks belong to one column when their centres are within `xy_tolerance` (default: half a
    block) of the column's lowest block; only blocks resting on the one below count.
    """
    tol = block_size / 2 if xy_tolerance is None else xy_tolerance
    p = np.asarray(p_WOs, dtype=float).reshape(-1, 3)
    levels = np.round((p[:, 2] - table_height - block_size / 2) / block_size).astype(int)
    columns = []
    for base in np.flatnonzero(levels == 0):
        near = np.linalg.norm(p[:, :2] - p[base, :2], axis=1) <= tol
        column = []
        while np.any(near & (levels == len(column))):
            column.append(int(np.flatnonzero(near & (levels == len(column)))[0]))
        columns.append(column)
    return columns


def stack_height(p_WOs, block_size: float, table_height: float, *, xy_tolerance: float | None = None) -> int:
    """Ground truth: the number of blocks in the tallest column (:func:`stack_columns`)."""
    columns = stack_columns(p_WOs, block_size, table_height, xy_tolerance=xy_tolerance)
    return max((len(c) for c in columns), default=0)


def heightmap_changed(before: np.ndarray, after: np.ndarray, *, min_cells: int = PUSH_MIN_CELLS,
                      min_delta: float = PUSH_MIN_DELTA) -> bool:
    """Observable: more than `min_cells` heightmap cells changed by more than `min_delta` metres."""
    if before.shape != after.shape:
        raise ValueError(f"heightmaps differ in shape: {before.shape} vs {after.shape}")
    return bool(np.count_nonzero(np.abs(after - before) > min_delta) > min_cells)


def stack_height_from_depth(depth_heightmap: np.ndarray, block_size: float, cell_size: float, *,
                            face_fraction: float = 0.5) -> int:
    """Observable: blocks in the tallest stack, from the heights of a depth heightmap (metres above
    the table, cells `cell_size` metres square).

    Level k counts when a flat top is seen there: at least `face_fraction` of a block's face in cells
    within a quarter block of k blocks high. A corner reaching that high does not count, so a block
    left leaning against another (a tilted face spans a band of heights) does not add a level.
    """
    if depth_heightmap.ndim != 2:
        raise ValueError(f"expected a 2-D depth heightmap, got shape {depth_heightmap.shape}")
    heights = np.nan_to_num(depth_heightmap, nan=0.0).ravel() / block_size
    levels = np.round(heights)
    flat = np.abs(heights - levels) <= 0.25
    counts = np.bincount(levels[flat & (levels >= 1)].astype(int))
    min_cells = face_fraction * (block_size / cell_size) ** 2
    seen = np.flatnonzero(counts >= min_cells)
    return int(seen[-1]) if seen.size else 0

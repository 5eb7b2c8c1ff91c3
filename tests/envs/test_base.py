"""Tests of the envs' shared pure helpers: clutter progress from the depth heightmap."""

import numpy as np
import pytest

from drake_manip.envs.base import cleared_fraction, occupied_cells

SHAPE = (64, 64)


def test_cleared_fraction_counts_cleared_area_not_moved_objects():
    start = np.zeros(SHAPE, np.float32)
    start[10:20, 10:20] = 0.05  # 100 cells
    start[40:50, 40:50] = 0.03  # 100 cells
    pushed = np.zeros(SHAPE, np.float32)
    pushed[10:20, 25:35] = 0.05  # moved, same area
    pushed[40:50, 40:50] = 0.03
    picked = pushed.copy()
    picked[10:20, 25:35] = 0.0
    at_start = occupied_cells(start)
    assert at_start == 200
    assert cleared_fraction(start, at_start) == 0.0
    assert cleared_fraction(pushed, at_start) == 0.0
    assert cleared_fraction(picked, at_start) == pytest.approx(0.5)
    assert cleared_fraction(np.zeros(SHAPE), at_start) == 1.0


def test_occupied_cells_counts_only_inside_the_mask():
    depth = np.zeros(SHAPE, np.float32)
    depth[10:20, 10:20] = 0.05
    mask = np.zeros(SHAPE, bool)
    mask[:15] = True
    assert occupied_cells(depth, mask) == 50
    assert cleared_fraction(depth, 100, mask) == pytest.approx(0.5)

"""Success detectors on hand-made poses and heightmaps."""

import numpy as np
import pytest

from drake_manip.success import (
    heightmap_changed,
    object_in_bin,
    object_lifted,
    stack_columns,
    stack_height,
    stack_height_from_depth,
)
from drake_manip.scenario import BinConfig

CELL = 0.002  # m, the heightmaps' cell size
B = 0.05


def test_lifted_and_in_bin():
    assert object_lifted(0.025, 0.2) and not object_lifted(0.025, 0.05)
    basket = BinConfig(center_xy=[0.0, -0.5], inner_size=[0.3, 0.3, 0.12], wall=0.01)
    assert object_in_bin([0.1, -0.4, 0.05], basket, 0.0)
    assert not object_in_bin([0.2, -0.4, 0.05], basket, 0.0)
    assert not object_in_bin([0.1, -0.4, 0.5], basket, 0.0)
    on_the_pile = [0.0, -0.5, 0.01 + 0.12 + 0.02]  # above the rim, inside the footprint
    assert not object_in_bin(on_the_pile, basket, 0.0)
    assert object_in_bin(on_the_pile, basket, 0.0, above_rim=0.05)
    assert not object_in_bin([0.2, -0.5, 0.15], basket, 0.0, above_rim=0.05)


def test_stack_height_counts_only_supported_columns():
    column = [[0.5, 0.0, B / 2], [0.51, 0.0, 1.5 * B], [0.5, 0.01, 2.5 * B]]
    floating = [[0.7, 0.0, 2.5 * B]]
    assert stack_height(column + floating, B, 0.0) == 3
    assert stack_height(column[:1] + floating, B, 0.0) == 1
    assert stack_height([], B, 0.0) == 0


def test_stack_columns_list_each_column_from_the_table_up():
    blocks = [[0.51, 0.0, 1.5 * B], [0.7, 0.0, B / 2], [0.5, 0.0, B / 2], [0.7, 0.0, 2.5 * B]]
    assert stack_columns(blocks, B, 0.0) == [[1], [2, 0]]  # the block at 0.7 m, 2.5 B, is unsupported


def test_heightmap_change_threshold_is_300_cells_over_1cm():
    before = np.zeros((224, 224), np.float32)
    after = before.copy()
    after.flat[:300] = 0.02
    assert not heightmap_changed(before, after)
    after.flat[:301] = 0.02
    assert heightmap_changed(before, after)
    after[:] = 0.009
    assert not heightmap_changed(before, after)
    with pytest.raises(ValueError, match="shape"):
        heightmap_changed(before, after[:10])


def test_stack_height_from_depth_ignores_a_few_noisy_cells():
    hm = np.zeros((224, 224), np.float32)
    hm[100:125, 100:125] = 2 * B  # the top face of a second 5 cm block, 2 mm cells
    hm[0, :5] = 0.4
    assert stack_height_from_depth(hm, B, CELL) == 2
    assert stack_height_from_depth(np.zeros((224, 224)), B, CELL) == 0


def test_a_block_leaning_on_another_adds_no_level_but_a_flat_one_offset_by_a_centimetre_does():
    hm = np.zeros((224, 224), np.float32)
    hm[100:125, 100:125] = B  # a block on the table
    # a second one leaning on it, its top face a ramp from the table's block height up to 10.5 cm
    hm[100:125, 125:155] = np.linspace(B, 2.1 * B, 30)[None, :]
    assert stack_height_from_depth(hm, B, CELL) == 1
    hm[100:125, 125:155] = 0
    hm[105:130, 105:130] = 2 * B + 0.003  # resting flat on it, 1 cm off its centre, 3 mm high
    assert stack_height_from_depth(hm, B, CELL) == 2


def test_a_block_bridging_two_others_adds_no_level_but_a_column_beside_one_neighbour_does():
    hm = np.zeros((224, 224), np.float32)
    bases = [[0.0, 0.0, B / 2], [0.06, 0.0, B / 2]]  # two blocks 1 cm apart, a third across the gap
    hm[100:125, 83:108] = B
    hm[100:125, 113:138] = B
    hm[100:125, 98:123] = 2 * B
    assert stack_height(bases + [[0.03, 0.0, 1.5 * B]], B, 0.0) == 1
    assert stack_height_from_depth(hm, B, CELL) == 1
    hm[:] = 0
    hm[100:125, 100:125] = 2 * B  # a column of two, with a block touching it on one side
    hm[100:125, 125:150] = B
    assert stack_height_from_depth(hm, B, CELL) == 2
    hm[75:100, 100:125] = B  # ... and on a second, adjacent side
    assert stack_height_from_depth(hm, B, CELL) == 2
    hm[100:125, 75:100] = B  # ... and on the side opposite the first: no longer told from a bridge's top
    assert stack_height_from_depth(hm, B, CELL) == 1


def test_a_column_by_the_heightmaps_edge_counts_though_a_neighbour_blocks_its_far_side():
    hm = np.zeros((224, 224), np.float32)
    hm[2:27, 100:125] = 3 * B  # a column of three whose band beyond row 0 is off the heightmap
    hm[37:62, 110:135] = B  # a loose block across from it, half in the band beyond its other side
    assert stack_height_from_depth(hm, B, CELL) == 3
    assert stack_height_from_depth(hm, B, CELL, unseen_side_clear=False) == 1

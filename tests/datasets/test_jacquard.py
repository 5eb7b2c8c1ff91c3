"""Jacquard reader and writer: real layout and names, pixel-exact round trips."""

import numpy as np
import pytest

from drake_manip.datasets.base import EmptyDatasetError, MalformedFileError
from drake_manip.datasets.jacquard import (
    JacquardDataset,
    jacquard_to_rectangles,
    read_jacquard_grasps,
    rectangles_to_jacquard,
    write_jacquard_sample,
)

SHAPE = (64, 64)  # the reader takes any size; the real set is 1024x1024


def random_sample(seed):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, size=(*SHAPE, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.5, size=SHAPE).astype(np.float32)
    depth[3, 4] = np.nan
    rows = np.column_stack([
        rng.uniform(0, 64, (6, 2)), rng.uniform(-90, 90, 6), rng.uniform(5, 40, 6), rng.uniform(2, 20, 6)
    ])
    return rgb, depth, rows


def test_corner_convention_of_a_grasp_row():
    corners = jacquard_to_rectangles([[50, 60, 0, 40, 10], [50, 60, 90, 40, 10]])
    np.testing.assert_allclose(corners[0], [[30, 55], [70, 55], [70, 65], [30, 65]], atol=1e-12)
    # θ = 90°: the grasp axis points down the image (+y), the jaw along -x
    np.testing.assert_allclose(corners[1], [[55, 40], [55, 80], [45, 80], [45, 40]], atol=1e-12)


def test_rows_and_corners_convert_both_ways():
    _, _, rows = random_sample(0)
    np.testing.assert_allclose(rectangles_to_jacquard(jacquard_to_rectangles(rows)), rows, atol=1e-9)


@pytest.mark.parametrize("as_corners", [False, True])
def test_written_sample_reads_back_exactly(tmp_path, as_corners):
    rgb, depth, rows = random_sample(1)
    grasps = jacquard_to_rectangles(rows) if as_corners else rows
    folder = tmp_path / "1a2b3c"
    rgb_path, depth_path, grasp_path = write_jacquard_sample(folder, "0_1a2b3c", rgb, depth, grasps)
    assert [p.name for p in (rgb_path, depth_path, grasp_path)] == [
        "0_1a2b3c_RGB.png", "0_1a2b3c_perfect_depth.tiff", "0_1a2b3c_grasps.txt"]
    np.testing.assert_allclose(read_jacquard_grasps(grasp_path), rows, atol=1e-9)
    sample = JacquardDataset(tmp_path)[0]
    np.testing.assert_array_equal(sample.rgb, rgb)
    np.testing.assert_array_equal(sample.depth, depth)  # NaN where NaN, float32 values exact
    assert sample.depth.dtype == np.float32
    np.testing.assert_allclose(sample.rectangles, jacquard_to_rectangles(rows), atol=1e-6)
    assert (sample.image_id, sample.object_id) == ("0_1a2b3c", "1a2b3c")


def test_object_ids_from_real_names_or_folder(tmp_path):
    rgb, depth, rows = random_sample(2)
    for n in (0, 1):
        write_jacquard_sample(tmp_path / "Jacquard_Dataset_0" / "objA", f"{n}_objA", rgb, depth, rows)
    write_jacquard_sample(tmp_path / "Jacquard_Dataset_1" / "objB", "3_objB", rgb, depth, rows)
    write_jacquard_sample(tmp_path / "drake" / "mugs", "render", rgb, depth, rows)
    dataset = JacquardDataset(tmp_path)
    assert dataset.image_ids == ["0_objA", "1_objA", "3_objB", "render"]
    assert dataset.object_ids == ["objA", "objA", "objB", "mugs"]


def test_malformed_grasp_line_names_file_and_line(tmp_path):
    path = tmp_path / "0_x_grasps.txt"
    path.write_text("1;2;3;4;5\n\n1;2;3;4\n")
    message = r"0_x_grasps\.txt:3: expected 5 numbers separated by ';', got '1;2;3;4'"
    with pytest.raises(MalformedFileError, match=message):
        read_jacquard_grasps(path)


def test_missing_root_empty_root_and_missing_depth(tmp_path):
    with pytest.raises(FileNotFoundError, match="Jacquard root"):
        JacquardDataset(tmp_path / "nowhere")
    with pytest.raises(EmptyDatasetError, match="_grasps.txt"):
        JacquardDataset(tmp_path)
    rgb, depth, rows = random_sample(3)
    _, depth_path, _ = write_jacquard_sample(tmp_path / "o", "0_o", rgb, depth, rows)
    depth_path.unlink()
    with pytest.raises(FileNotFoundError, match=r"0_o_perfect_depth\.tiff"):
        JacquardDataset(tmp_path)

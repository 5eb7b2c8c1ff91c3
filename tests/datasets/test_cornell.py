"""Cornell loader on tiny files in the real layout (PCD v0.7 text, PNG, cpos/cneg text)."""

import numpy as np
import pytest

from drake_manip.datasets.base import EmptyDatasetError, MalformedFileError
from drake_manip.datasets.cornell import CornellDataset, read_cornell_rectangles, read_pcd_depth

POINTS = np.array([
    [300.0, 400.0, 1200.0, 641],   # row 1, col 1
    [100.0, -50.0, 900.0, 0],      # row 0, col 0
    [0.0, 0.0, 0.0, 5],            # a point at the origin is no depth reading
    [10.0, 20.0, 30.0, 640 * 480 - 1],
])
RECT_A = np.array([[10.0, 20.0], [50.0, 20.0], [50.0, 30.0], [10.0, 30.0]])
RECT_B = np.array([[100.5, 200.25], [120.0, 240.0], [110.0, 245.0], [90.5, 205.25]])
NAN_RECT = np.array([[1.0, 2.0], [np.nan, np.nan], [3.0, 4.0], [5.0, 6.0]])


@pytest.fixture
def cornell_root(tmp_path, fmt):
    fmt.write_cornell_image(tmp_path / "01", 100, POINTS, np.stack([RECT_A, NAN_RECT, RECT_B]),
                            negatives=np.stack([RECT_B]), seed=1)
    fmt.write_cornell_image(tmp_path / "02", 201, POINTS[:2], np.stack([RECT_B]), seed=2)
    fmt.write_cornell_image(tmp_path / "01", 101, POINTS[:1], np.stack([RECT_A]), seed=3)
    return tmp_path


def test_point_index_maps_to_row_col_with_norm_depth_in_metres(cornell_root):
    depth = read_pcd_depth(cornell_root / "01" / "pcd0100.txt", (480, 640))
    assert depth.dtype == np.float32 and depth.shape == (480, 640)
    assert depth[1, 1] == pytest.approx(np.linalg.norm([300, 400, 1200]) / 1000, rel=1e-6)
    assert depth[0, 0] == pytest.approx(np.linalg.norm([100, -50, 900]) / 1000, rel=1e-6)
    assert depth[479, 639] == pytest.approx(np.linalg.norm([10, 20, 30]) / 1000, rel=1e-6)
    assert np.isnan(depth[0, 5])  # the origin point
    assert np.isfinite(depth).sum() == 3  # pixels without a point are NaN


def test_dataset_finds_images_recursively_in_number_order(cornell_root, fmt):
    dataset = CornellDataset(cornell_root)
    assert dataset.image_ids == ["pcd0100", "pcd0101", "pcd0201"]
    sample = dataset[0]
    assert sample.image_id == "pcd0100"
    np.testing.assert_array_equal(sample.rgb, fmt.random_rgb((480, 640), seed=1))
    np.testing.assert_allclose(sample.rectangles, np.stack([RECT_A, RECT_B]))  # NaN one skipped
    np.testing.assert_allclose(sample.negatives, np.stack([RECT_B]))
    assert dataset[-1].image_id == "pcd0201" and len(dataset[-1].negatives) == 0  # no cneg file
    with pytest.raises(IndexError):
        dataset[3]


def test_object_ids_default_to_one_object_per_image(cornell_root):
    assert CornellDataset(cornell_root).object_ids == ["pcd0100", "pcd0101", "pcd0201"]


def test_object_map_from_file_or_dict(cornell_root):
    mapping = cornell_root / "objects.txt"
    mapping.write_text("pcd0100 mug red mug\n0101 mug\n\n201 bottle\n")
    assert CornellDataset(cornell_root, object_map=mapping).object_ids == ["mug", "mug", "bottle"]
    dataset = CornellDataset(cornell_root, object_map={100: "a", "pcd0101": "a", "0201": "b"})
    assert dataset.object_ids == ["a", "a", "b"] and dataset[2].object_id == "b"
    with pytest.raises(Exception, match=r"no entry for images \[201\]"):
        CornellDataset(cornell_root, object_map={100: "a", 101: "a"})
    mapping.write_text("pcd0100 mug\njunk\n")
    with pytest.raises(MalformedFileError, match=r"objects\.txt:2: "):
        CornellDataset(cornell_root, object_map=mapping)


def test_malformed_rectangle_line_names_file_and_line(tmp_path, fmt):
    path = tmp_path / "pcd0000cpos.txt"
    path.write_text("1 2\n3 4\n5 six\n7 8\n")
    with pytest.raises(MalformedFileError, match=r"pcd0000cpos\.txt:3: expected 2 numbers .* got '5 six'"):
        read_cornell_rectangles(path)
    path.write_text(fmt.rectangles_text(RECT_A) + "1 2\n")
    with pytest.raises(MalformedFileError, match=r"pcd0000cpos\.txt:5: expected a multiple of 4"):
        read_cornell_rectangles(path)


@pytest.mark.parametrize("edit, message", [
    (("4.2108e+06 641", "4.2108e+06"), r":10: expected 5 numbers"),
    ((" 641\n", " 307200\n"), r":10: expected an integer pixel index in \[0, 307200\)"),
    (("POINTS 4", "POINTS 5"), r": expected 5 points \(header POINTS\), got 4 data lines"),
    (("DATA ascii", "DATA binary"), r":9: expected 'DATA ascii'"),
    (("FIELDS x y z rgb index", "FIELDS x y z rgb"), r": expected a FIELDS line naming x y z index"),
    (("DATA ascii\n", ""), r":9: expected a PCD header line or 'DATA ascii'"),
])
def test_malformed_point_cloud_is_reported(tmp_path, fmt, edit, message):
    path = tmp_path / "pcd0000.txt"
    path.write_text(fmt.pcd_text(POINTS).replace(*edit))
    with pytest.raises(MalformedFileError, match=r"pcd0000\.txt" + message):
        read_pcd_depth(path, (480, 640))


def test_point_cloud_without_data_line(tmp_path, fmt):
    path = tmp_path / "pcd0000.txt"
    path.write_text(fmt.pcd_text(np.zeros((0, 4))).replace("DATA ascii\n", ""))
    with pytest.raises(MalformedFileError, match=r"pcd0000\.txt: expected a PCD header ending in 'DATA"):
        read_pcd_depth(path, (480, 640))


def test_missing_root_empty_root_and_missing_companion(tmp_path, cornell_root):
    with pytest.raises(FileNotFoundError, match="Cornell root"):
        CornellDataset(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(EmptyDatasetError, match="pcdNNNNcpos.txt"):
        CornellDataset(tmp_path / "empty")
    (cornell_root / "02" / "pcd0201r.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"pcd0201r\.png"):
        CornellDataset(cornell_root)

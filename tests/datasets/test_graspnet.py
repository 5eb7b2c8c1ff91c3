"""GraspNet rectangle labels: label layout, friction filter, 720x720 crop, scene splits."""

import numpy as np
import pytest

from drake_manip.datasets.base import EmptyDatasetError, MalformedFileError
from drake_manip.datasets.graspnet import (
    SCENE_SPLITS,
    GraspNetDataset,
    crop_origin,
    filter_by_friction,
    rect_labels_to_rectangles,
    scene_ids,
)


def label(cx, cy, score, open_dx=15.0, height=10.0, object_id=3):
    """A row ``center_x, center_y, open_x, open_y, height, score, object_id`` (axis along +x)."""
    return [cx, cy, cx + open_dx, cy, height, score, object_id]


# μ = 1.1 - score: 0.9 -> μ 0.2 and 0.7 -> μ 0.4 are kept; 0.6 -> μ 0.5 and 0.1 -> μ 1.0 are poor
LABELS = np.array([
    label(900, 300, 0.9),
    label(950, 400, 0.7),
    label(1000, 350, 0.9),
    label(230, 360, 0.9),    # kept by quality, but outside the crop
    label(940, 360, 0.6),    # poor
    label(960, 380, 0.1),    # poor
])


@pytest.fixture
def graspnet_root(tmp_path, fmt):
    rng = np.random.default_rng(0)
    depth_mm = rng.integers(300, 1500, size=fmt.GRASPNET_SHAPE).astype(np.uint16)
    depth_mm[10, 700] = 0
    for scene, view in [(0, 0), (0, 1), (5, 0), (100, 0)]:
        rgb = fmt.random_rgb(fmt.GRASPNET_SHAPE, scene + view)
        fmt.write_graspnet_view(tmp_path, scene, "kinect", view, rgb, depth_mm, LABELS)
    rgb = fmt.random_rgb(fmt.GRASPNET_SHAPE)
    fmt.write_graspnet_view(tmp_path, 0, "realsense", 0, rgb, depth_mm, LABELS[:1])
    return tmp_path, depth_mm


def test_label_row_gives_corners_with_twice_the_open_distance_as_width():
    corners = rect_labels_to_rectangles([label(100, 50, 0.9, open_dx=15, height=10)])
    np.testing.assert_allclose(corners[0], [[85, 45], [115, 45], [115, 55], [85, 55]])
    assert np.isnan(rect_labels_to_rectangles([label(1, 2, 0.9, open_dx=0)])).all()


def test_friction_filter_keeps_low_friction_grasps():
    kept = filter_by_friction(LABELS.astype(np.float32))
    np.testing.assert_allclose(kept[:, 5], [0.9, 0.7, 0.9, 0.9], atol=1e-6)
    assert len(filter_by_friction(LABELS, max_friction=0.2)) == 3


def test_crop_drops_labels_outside_and_poor_ones(graspnet_root):
    root, depth_mm = graspnet_root
    sample = GraspNetDataset(root, split="train")[0]
    assert sample.rgb.shape == (720, 720, 3) and sample.depth.shape == (720, 720)
    # mean centre of the four kept labels: x = (900 + 950 + 1000 + 230) / 4 = 770 -> x0 = 770 - 359.5
    x0 = int(np.round(770 - 359.5))
    expected = rect_labels_to_rectangles(LABELS[:3]) - (x0, 0)
    np.testing.assert_allclose(sample.rectangles, expected, atol=1e-4)
    depth_m = np.where(depth_mm == 0, np.nan, depth_mm / 1000.0).astype(np.float32)
    np.testing.assert_array_equal(sample.depth, depth_m[:, x0:x0 + 720])
    assert np.isnan(sample.depth[10, 700 - x0])
    assert (sample.image_id, sample.object_id) == ("scene_0000/kinect/0000", "scene_0000")


def test_crop_stays_inside_the_image():
    assert crop_origin(np.array([[1270.0, 10.0]]), (720, 1280), 720) == (560, 0)
    assert crop_origin(np.array([[5.0, 700.0]]), (720, 1280), 720) == (0, 0)
    assert crop_origin(np.zeros((0, 2)), (720, 1280), 720) == (280, 0)
    with pytest.raises(ValueError):
        crop_origin(np.zeros((0, 2)), (720, 1280), 1000)


def test_splits_select_scenes_and_cameras(graspnet_root):
    root, _ = graspnet_root
    assert scene_ids("train") == list(range(100)) and scene_ids("seen") == list(range(100, 130))
    assert scene_ids("similar")[0] == 130 and scene_ids("novel") == list(range(160, 190))
    assert len(SCENE_SPLITS["all"]) == 190
    train = GraspNetDataset(root, split="train")
    assert train.image_ids == ["scene_0000/kinect/0000", "scene_0000/kinect/0001", "scene_0005/kinect/0000"]
    assert train.object_ids == ["scene_0000", "scene_0000", "scene_0005"]
    assert GraspNetDataset(root, split="seen").image_ids == ["scene_0100/kinect/0000"]
    assert len(GraspNetDataset(root, camera="realsense", split=[0, 1])) == 1
    with pytest.raises(EmptyDatasetError, match="novel"):
        GraspNetDataset(root, split="novel")
    with pytest.raises(ValueError, match="unknown GraspNet split"):
        GraspNetDataset(root, split="val")
    with pytest.raises(ValueError, match="unknown GraspNet camera"):
        GraspNetDataset(root, camera="zed")


def test_malformed_label_array_and_missing_files(graspnet_root):
    root, _ = graspnet_root
    rect = root / "scenes" / "scene_0005" / "kinect" / "rect" / "0000.npy"
    np.save(rect, np.zeros((4, 6), dtype=np.float32))
    with pytest.raises(MalformedFileError, match=r"0000\.npy: expected an \(N, 7\) array"):
        GraspNetDataset(root, split=[5])[0]
    (root / "scenes" / "scene_0005" / "kinect" / "depth" / "0000.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"scene_0005/kinect/depth/0000\.png"):
        GraspNetDataset(root, split=[5])
    with pytest.raises(FileNotFoundError, match="GraspNet root"):
        GraspNetDataset(root / "nowhere")

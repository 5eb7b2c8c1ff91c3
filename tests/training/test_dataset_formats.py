"""train_grconvnet.py and evaluate_grconvnet.py on tiny datasets written here in each real format
(Cornell, Jacquard, GraspNet), with image-wise and object-wise 5-fold splits."""

import json

import cv2
import numpy as np
import pytest

from drake_manip.datasets.base import rectangles_from_grasps
from drake_manip.datasets.jacquard import write_jacquard_sample
from drake_manip.models.weights import read_metadata

IMAGES = 5  # one per fold


def block_scene(shape, depth_m: float, seed: int):
    """RGB and depth (m) of a table with one dark block in the middle, and a grasp across it:
    (centre, unit axis, opening, jaw) in pixels."""
    height, width = shape
    rng = np.random.default_rng(seed)
    rgb = rng.integers(140, 170, size=(height, width, 3), dtype=np.uint8)
    depth = np.full(shape, depth_m, np.float32)
    cy, cx, half = height // 2, width // 2, min(shape) // 10
    rgb[cy - half:cy + half, cx - 2 * half:cx + 2 * half] = (40, 40, 160)
    depth[cy - half:cy + half, cx - 2 * half:cx + 2 * half] = depth_m - 0.04
    return rgb, depth, ((cx, cy), (0.0, 1.0), 3.0 * half, 1.0 * half)


def write_cornell(root):
    folder = root / "01"
    folder.mkdir(parents=True)
    for i in range(IMAGES):
        stem = folder / f"pcd{100 + i:04d}"
        rgb, depth, (c, d, w, j) = block_scene((480, 640), 0.6, i)
        cv2.imwrite(str(stem) + "r.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        n = depth.size  # one point per pixel, on the optical axis at the pixel's depth (mm)
        table = np.column_stack([np.zeros(n), np.zeros(n), depth.ravel() * 1000, np.full(n, 4.2e6), np.arange(n)])
        header = ("# .PCD v.7 - Point Cloud Data file format\nFIELDS x y z rgb index\nSIZE 4 4 4 4 4\n"
                  f"TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii")
        np.savetxt(str(stem) + ".txt", table, fmt="%.1f %.1f %.1f %.4e %d", header=header, comments="")
        corners = rectangles_from_grasps(c, d, [w], [j]).reshape(-1, 2)
        (stem.parent / (stem.name + "cpos.txt")).write_text("".join(f"{x} {y}\n" for x, y in corners))


def write_jacquard(root):
    for i in range(IMAGES):
        rgb, depth, ((cx, cy), _, w, j) = block_scene((256, 256), 0.9, i)
        write_jacquard_sample(root / f"obj{i}", f"0_obj{i}", rgb, depth, np.array([[cx, cy, 90.0, w, j]]))


def write_graspnet(root):
    for scene in range(IMAGES):
        camera = root / "scenes" / f"scene_{scene:04d}" / "kinect"
        for sub in ("rgb", "depth", "rect"):
            (camera / sub).mkdir(parents=True)
        rgb, depth, ((cx, cy), _, w, j) = block_scene((720, 1280), 0.7, scene)
        cv2.imwrite(str(camera / "rgb" / "0000.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(camera / "depth" / "0000.png"), np.round(depth * 1000).astype(np.uint16))
        label = [cx, cy, cx, cy + w / 2, j, 1.0, 3]  # score 1.0: friction 0.1, a good grasp
        np.save(camera / "rect" / "0000.npy", np.array([label], dtype=np.float32))


WRITERS = {"cornell": write_cornell, "jacquard": write_jacquard, "graspnet": write_graspnet}


@pytest.mark.parametrize("fmt, split", [("cornell", "image"), ("jacquard", "object"), ("graspnet", "object")])
def test_train_and_evaluate_a_fold_of_each_format(fmt, split, tmp_path, script, one_torch_thread):
    root = tmp_path / fmt
    WRITERS[fmt](root)
    flags = ["--format", fmt, "--split", split, "--folds", "5", "--fold", "2"]
    export = tmp_path / "w.safetensors"
    crop = ["--crop-preset", "centre"] if fmt == "jacquard" else []  # jacquard's default: the Drake cell's crop
    summary = script("training/train_grconvnet.py").main(
        ["--train", str(root), "--out", str(tmp_path / "run"), "--channels", "4", "--batch-size", "2",
         "--epochs", "1", "--export", str(export), *crop, *flags])
    assert summary["train_images"] == 4 and summary["val_images"] == 1
    assert summary["split"] == {"mode": split, "folds": 5, "fold": 2, "seed": 0}
    metadata = read_metadata(export)
    assert metadata["dataset_format"] == fmt and json.loads(metadata["split"])["fold"] == 2
    crop = json.loads(metadata["input_crop"])
    assert crop[2] == {"cornell": 480, "jacquard": 256, "graspnet": 720}[fmt]  # the largest centred square
    assert f"{split}-wise 5-fold split" in export.with_suffix(".md").read_text()
    metrics = script("training/evaluate_grconvnet.py").main(
        ["--weights", str(export), "--data", str(root), "--out", str(tmp_path / "eval"), "--grid-rows", "1", *flags])
    assert metrics["images"] == 1 and metrics["format"] == fmt and 0.0 <= metrics["iou_0.25"] <= 1.0
    everything = script("training/evaluate_grconvnet.py").main(
        ["--weights", str(export), "--data", str(root), "--out", str(tmp_path / "all"), "--grid-rows", "1",
         "--format", fmt])
    assert everything["images"] == IMAGES


def test_split_flags_are_checked(tmp_path, script):
    write_jacquard(tmp_path / "j")
    train = script("training/train_grconvnet.py")
    with pytest.raises(SystemExit):
        train.main(["--train", str(tmp_path / "j"), "--val", str(tmp_path / "j"), "--split", "image",
                    "--out", str(tmp_path / "r")])
    with pytest.raises(SystemExit):
        train.main(["--train", str(tmp_path / "j"), "--out", str(tmp_path / "r")])  # neither --val nor --split
    with pytest.raises(ValueError, match="--fold 5: folds are numbered 0 to 4"):
        train.main(["--train", str(tmp_path / "j"), "--split", "image", "--fold", "5", "--out", str(tmp_path / "r"),
                    "--epochs", "1"])

"""The GR-ConvNet training and evaluation CLIs on a tiny Drake-rendered dataset: a checkpoint
that resumes, exported weights with a model card, metrics JSON and the PNG grid."""

import json

import pytest

from drake_manip.models.weights import load_grconvnet, read_metadata


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory, script):
    render = script("training/render_grasp_dataset.py")
    root = tmp_path_factory.mktemp("synthetic")
    for split, seed in (("train", 0), ("test", 1)):
        assert render.main(["--out", str(root / split), "--scenes", "2", "--split", split, "--seed",
                            str(seed), "--max-objects", "1", "--check-fraction", "0", "--no-progress"]) == 0
    return root


def test_train_resume_export_and_evaluate(tiny_data, tmp_path, script):
    train = script("training/train_grconvnet.py")
    common = ["--train", str(tiny_data / "train"), "--val", str(tiny_data / "test"), "--out", str(tmp_path / "run"),
              "--channels", "4", "--batch-size", "1"]
    first = train.main(common + ["--epochs", "1"])
    assert len(first["history"]) == 1
    export = tmp_path / "weights" / "tiny.safetensors"
    resumed = train.main(common + ["--epochs", "2", "--resume", "--export", str(export)])
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]
    assert load_grconvnet(export).config["channels"] == 4
    assert json.loads(read_metadata(export)["input_crop"])[2] > 100
    card = export.with_suffix(".md").read_text()
    assert "train_grconvnet.py" in card and "IoU 0.25" in card and "held-out" in card
    metrics = script("training/evaluate_grconvnet.py").main(
        ["--weights", str(export), "--data", str(tiny_data / "test"), "--out", str(tmp_path / "eval"), "--grid-rows", "2"])
    assert metrics["images"] == 2 and 0.0 <= metrics["iou_0.25"] <= 1.0
    assert (tmp_path / "eval" / "grid.png").stat().st_size > 1000


def test_several_training_roots_are_concatenated(tiny_data, tmp_path, script):
    roots = [str(tiny_data / "train"), str(tiny_data / "test")]
    summary = script("training/train_grconvnet.py").main(
        ["--train", *roots, "--val", str(tiny_data / "test"), "--out", str(tmp_path / "run"),
         "--channels", "4", "--batch-size", "2", "--epochs", "1", "--export", str(tmp_path / "w.safetensors")])
    assert summary["train_images"] == 4
    card = (tmp_path / "w.md").read_text()
    assert all(f"`{root}`" in card for root in roots)

"""The chapter-4 training and evaluation CLIs on a tiny Drake-rendered set: an object-wise fold,
both stages, the SVM baselines, a checkpoint that resumes, and metrics of the held-out fold."""

import json

import pytest

from drake_manip.models.resnet_grasp import load_grasp_model


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory, script):
    render = script("training/render_grasp_dataset.py")
    root = tmp_path_factory.mktemp("single")
    for split, seed, scenes in (("test", 40, 4), ("val", 41, 2)):
        assert render.main(["--out", str(root / split), "--scenes", str(scenes), "--split", split, "--seed",
                            str(seed), "--max-objects", "1", "--check-fraction", "0", "--no-progress"]) == 0
    return root


@pytest.mark.slow
def test_train_resume_and_evaluate_a_fold(tiny_data, tmp_path, script, one_torch_thread):
    train = script("training/train_resnet_grasp.py")
    common = ["--model", "uni-rgd", "--train", str(tiny_data / "test"), "--split", "object", "--folds", "2",
              "--val", str(tiny_data / "val"), "--out", str(tmp_path / "run"), "--size", "64", "--stage2-lr", "1e-4",
              "--stage1-epochs", "2", "--views", "1", "--batch-size", "2", "--stage2-batch-size", "2",
              "--svm-c", "1.0"]
    first = train.main(common + ["--stage2-epochs", "1"])
    assert first["train_images"] == 2 and first["test_images"] == 2 and len(first["stage1"]["train_loss"]) == 2
    assert first["stage1_settings"] == {"lr": 1e-3, "epochs": 2, "output_bias": "mean"}  # the uni default
    for svm in (first["svm_untrained"], first["svm_trained"]):
        assert svm["C"] == 1.0 and 0.0 <= svm["test"]["iou_0.25"] <= 1.0
    with pytest.raises(SystemExit, match="summary.json exists"):
        train.main(common + ["--stage2-epochs", "2"])
    resumed = train.main(common + ["--stage2-epochs", "2", "--resume"])
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]
    model, metadata = load_grasp_model(tmp_path / "run" / "best.safetensors")
    assert model.config["modality"] == "rgd" and model.config["feature_norm"] == "l2" and metadata["input_size"] == "64"
    assert json.loads(metadata["split"]) == {"mode": "object", "folds": 2, "fold": 0, "seed": 0}
    out = tmp_path / "eval"
    metrics = script("training/evaluate_resnet_grasp.py").main(
        ["--weights", str(tmp_path / "run" / "best.safetensors"), "--data", str(tiny_data / "test"),
         "--split", "object", "--folds", "2", "--out", str(out)])
    assert metrics["images"] == 2 and metrics == {**json.loads((out / "metrics.json").read_text())}
    assert metrics["iou_0.25"] == resumed["test"]["iou_0.25"]  # the fold training held out, the same epoch


@pytest.mark.slow
def test_graspability_training_scores_both_classes_on_the_held_out_fold(tiny_data, tmp_path, script, one_torch_thread):
    summary = script("training/train_graspability.py").main(
        ["--train", str(tiny_data / "test"), "--split", "object", "--folds", "2", "--val", str(tiny_data / "val"),
         "--out", str(tmp_path / "g"), "--size", "32", "--epochs", "2", "--views", "1", "--batch-size", "4"])
    assert summary["train_draws"] == 4 and summary["test"]["draws"] == 4
    assert 0.0 <= summary["test"]["positives"] <= 1.0 and 0.0 <= summary["test"]["negatives"] <= 1.0
    model, metadata = load_grasp_model(tmp_path / "g" / "graspability.safetensors")
    assert model.config["kind"] == "graspability" and metadata["trained_by"] == "training/train_graspability.py"

"""The two-stage schedule, the SVM baseline and the rectangle metric on a tiny set of labelled images."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from drake_manip.datasets.base import GraspSample
from drake_manip.grasp import GraspRectangle
from drake_manip.models.resnet_grasp import MultiModalGraspNet, UniModalGraspNet, encode_grasp
from drake_manip.models.resnet_grasp_training import (
    GraspImageSet,
    accuracy,
    calibrate_batch_norm,
    collate,
    evaluate,
    extract_features,
    fit_svm,
    sgd,
    start_at_mean,
    train_epoch,
    train_head,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")
WINDOW = (0, 20, 120)  # (top, left, size) of the 120 x 160 images searched for the object


def box_image(k: int) -> GraspSample:
    """A raised box on a flat table, grasped across its short side, at a place and angle set by k."""
    rng = np.random.default_rng(k)
    depth = np.full((120, 160), 0.9, dtype=np.float32)
    rgb = np.full((120, 160, 3), 120, dtype=np.uint8)
    cx, cy = rng.uniform(50, 110), rng.uniform(40, 80)
    angle = rng.uniform(-1.2, 1.2)
    body = GraspRectangle.from_grasp((cx, cy), angle, 14.0, 30.0)  # 14 px across, 30 px long
    import skimage.draw

    rows, cols = skimage.draw.polygon(body.corners[:, 1], body.corners[:, 0], depth.shape)
    depth[rows, cols] = 0.85
    rgb[rows, cols] = (200, 60, 40)
    grasps = [GraspRectangle.from_grasp((cx + s * np.sin(angle), cy + s * np.cos(angle)), angle, 22.0, 6.0).corners
              for s in (-6.0, 0.0, 6.0)]
    return GraspSample(rgb=rgb, depth=depth, rectangles=np.array(grasps), object_id=f"box{k}", image_id=str(k))


@pytest.fixture(scope="module")
def images():
    return [box_image(k) for k in range(6)]


def test_samples_are_centred_on_the_object_with_labels_in_network_pixels(images):
    data = GraspImageSet(images, WINDOW, size=32, crop_size=64)
    views, target, corners = data[0]
    assert set(views) == {"rgb", "rgd", "depth"} and all(v.shape == (3, 32, 32) for v in views.values())
    centre = images[0].rectangles.reshape(-1, 2).mean(axis=0)
    expected = (centre - images[0].rectangles.reshape(-1, 2).mean(axis=0)) / 2 + 15.5  # the box is the object
    np.testing.assert_allclose(corners.reshape(-1, 2).mean(axis=0), expected, atol=1.0)
    assert target.shape == (6,) and any(np.allclose(target, encode_grasp(GraspRectangle(c), 32), atol=1e-5)
                                        for c in corners)
    augmented = GraspImageSet(images, WINDOW, size=32, crop_size=64, augment=True, seed=1)
    first = augmented[0][0]["rgb"]
    torch.testing.assert_close(augmented[0][0]["rgb"], first)  # same (seed, epoch, index), same draw
    augmented.epoch = 1
    assert not torch.equal(augmented[0][0]["rgb"], first)


def test_the_true_grasp_scores_and_a_turned_one_does_not(images):
    data = GraspImageSet(images, WINDOW, size=32, crop_size=64)
    truths = [data[i][2] for i in range(len(data))]
    right = np.stack([encode_grasp(GraspRectangle(t[0]), 32) for t in truths])
    assert accuracy(right, truths, 32)["iou_0.25"] == 1.0
    turned = right.copy()
    turned[:, 2:4] *= -1  # 2θ turned by a half turn: the axis turned by 90°
    assert accuracy(turned, truths, 32)["iou_0.25"] == 0.0
    right[0, 0] = np.nan  # a diverged model's output is a miss, not an error
    assert accuracy(right, truths, 32)["iou_0.25"] == pytest.approx(5 / 6)


@pytest.mark.parametrize("make", [pytest.param(lambda: UniModalGraspNet(modality="rgd", hidden=32), id="uni",
                                               marks=pytest.mark.slow),
                                  pytest.param(lambda: MultiModalGraspNet(hidden=(32, 16)), id="multi",
                                               marks=pytest.mark.slow)])
def test_two_stage_training_lowers_the_loss(images, make):
    torch.manual_seed(0)
    model = make()
    train = GraspImageSet(images, WINDOW, size=32, crop_size=64, augment=True)
    frozen = {k: v.clone() for k, v in model.state_dict().items() if not k.startswith("head.")}
    calibrate_batch_norm(model, DataLoader(train, batch_size=6, collate_fn=collate))
    means = [m.running_mean.clone() for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert any(m.abs().sum() > 0 for m in means)  # statistics set from the images
    features, targets = extract_features(model, train, views=2, batch_size=6)
    assert features.shape == (12, model.head[0].in_features) and targets.shape == (12, 6)
    losses = train_head(model, features, targets, epochs=40, lr=1e-2, batch_size=4)
    assert losses[-1] < 0.75 * losses[0]
    for name, value in model.state_dict().items():  # stage 1 moved only the head's parameters
        if not name.startswith("head.") and "running" not in name and "num_batches" not in name:
            torch.testing.assert_close(value, frozen[name])
    fixed = GraspImageSet(images, WINDOW, size=32, crop_size=64)
    batch = next(iter(DataLoader(fixed, batch_size=6, collate_fn=collate)))
    for module in model.modules():  # no dropout: the loss of one repeated batch then falls step by step
        if isinstance(module, torch.nn.Dropout):
            module.p = 0.0
    optimizer = sgd(model.parameters(), 1e-3)
    epoch_losses = [train_epoch(model, [batch], optimizer) for _ in range(5)]
    assert epoch_losses[-1] < epoch_losses[0]
    changed = [name for name, value in model.state_dict().items()
               if name.startswith("rgb_backbone.") or name.startswith("backbone.")
               if value.dtype.is_floating_point and not torch.equal(value, frozen[name])]
    assert changed  # stage 2 trains the backbone too
    metrics = evaluate(model, DataLoader(fixed, batch_size=6, collate_fn=collate))
    assert metrics["images"] == 6 and np.isfinite(metrics["loss"]) and 0.0 <= metrics["iou_0.25"] <= 1.0


@pytest.mark.parametrize("feature_norm", ["l2", pytest.param("none", marks=pytest.mark.xfail(
    strict=True, reason="raw features: the head starts and ends far from the mean grasp"))])
def test_uni_head_starts_at_the_mean_grasp_and_does_no_worse_on_new_objects(images, feature_norm):
    torch.manual_seed(0)
    model = UniModalGraspNet(modality="rgd", hidden=64, feature_norm=feature_norm)
    train = GraspImageSet(images, WINDOW, size=32, crop_size=64, augment=True)
    held_out = GraspImageSet([box_image(k) for k in range(6, 12)], WINDOW, size=32, crop_size=64, augment=True)
    calibrate_batch_norm(model, DataLoader(train, batch_size=6, collate_fn=collate))
    features, targets = extract_features(model, train, views=2, batch_size=6)
    new_features, new_targets = extract_features(model, held_out, views=2, batch_size=6)
    start_at_mean(model, targets)
    mean = targets.mean(axis=0)
    torch.testing.assert_close(model.head[-1].bias, torch.from_numpy(mean))

    def loss(x, y):
        with torch.no_grad():
            return float(F.mse_loss(model.eval().head(torch.from_numpy(x)), torch.from_numpy(y)))

    assert loss(features, targets) < 1.05 * np.mean((targets - mean) ** 2)
    train_head(model, features, targets, epochs=30, lr=1e-3, batch_size=4)  # the dissertation's stage-1 rate
    assert loss(new_features, new_targets) < 1.1 * np.mean((new_targets - mean) ** 2)


def test_start_at_mean_refuses_targets_of_another_width():
    with pytest.raises(ValueError, match="rows of 6 numbers"):
        start_at_mean(UniModalGraspNet(hidden=8), np.zeros((4, 5)))


def test_svm_baseline_regresses_every_output(images):
    features = np.random.default_rng(0).normal(size=(30, 16))
    targets = features[:, :6] * 0.5 + 0.1
    svm = fit_svm(features, targets, C=1.0)
    assert np.abs(svm.predict(features) - targets).max() < 0.05


def test_graspability_draws_pair_labelled_rectangles_with_ones_off_the_labels(images):
    from drake_manip.grasp import rectangle_metric
    from drake_manip.models.resnet_grasp_training import GraspabilitySet

    data = GraspabilitySet(images, size=32, seed=0)
    assert len(data) == 12
    rng = np.random.default_rng(0)
    for sample in images:
        truths = [GraspRectangle(r) for r in sample.rectangles]
        assert not rectangle_metric(data.rectangle(sample, False, rng), truths)
        positive = data.rectangle(sample, True, rng)
        assert any(np.allclose(positive.corners, t.corners) for t in truths)
    views, label, _ = data[0]
    assert label == 1.0 and data[1][1] == 0.0 and views["rgb"].shape == (3, 32, 32)
    # a labelled grasp across the box, turned along x: the raised box fills the patch's middle column
    depth = views["depth"][0].numpy()
    assert depth[12:20, 14:18].mean() > depth[12:20, :3].mean()


def test_graspability_head_learns_from_cached_features(images):
    from drake_manip.models.resnet_grasp import GraspabilityNet
    from drake_manip.models.resnet_grasp_training import (
        GraspabilitySet,
        classification_accuracy,
        classification_loss,
    )

    torch.manual_seed(0)
    model = GraspabilityNet(hidden=(32, 16))
    data = GraspabilitySet(images, size=32)
    calibrate_batch_norm(model, DataLoader(data, batch_size=12, collate_fn=collate))
    features, labels = extract_features(model, data, views=1, batch_size=12)
    assert sorted(set(labels.tolist())) == [0.0, 1.0]
    losses = train_head(model, features, labels, epochs=60, lr=1e-2, batch_size=4, loss_fn=classification_loss)
    assert losses[-1] < losses[0]
    metrics = classification_accuracy(model, DataLoader(data, batch_size=12, collate_fn=collate))
    assert metrics["draws"] == 12 and 0.0 <= metrics["accuracy"] <= 1.0

"""Tests of the Drake-free grasp detector: preprocessing, post-processing and a tiny overfit."""

import numpy as np
import pytest
import skimage.draw
import skimage.measure
import torch

from drake_manip.grasp import GraspRectangle, ImageGrasp, angle_difference, label_maps
from drake_manip.models.grconvnet import GRConvNet, compute_loss, encode_targets
from drake_manip.models.inference import (
    CropWindow,
    GraspDetector,
    GraspPrediction,
    decode_maps,
    encode_input,
    inpaint_depth,
    normalise_depth,
    normalise_rgb,
)

H, W = 480, 640
CROP = (16, 96, 448)  # network pixels are 2×2 original pixels here


@pytest.fixture(scope="module")
def detector():
    torch.manual_seed(0)
    return GraspDetector(GRConvNet(channels=4), device="cpu")


def scene(center=(330.0, 250.0), angle=np.deg2rad(30), opening=120.0, jaw=40.0):
    """A table at 0.70 m with a red box 5 cm tall under a grasp rectangle that straddles it.

    The box is 60 % of the grasp opening along the grasp axis and as long as the jaw across it.
    Returns rgb, depth and the grasp rectangle, all in original image pixels.
    """
    rgb = np.full((H, W, 3), 120, np.uint8)
    depth = np.full((H, W), 0.70, np.float32)
    box = GraspRectangle.from_grasp(center, angle, 0.6 * opening, jaw).corners
    rows, cols = skimage.draw.polygon(box[:, 1], box[:, 0], (H, W))
    rgb[rows, cols] = (200, 40, 40)
    depth[rows, cols] = 0.65
    return rgb, depth, GraspRectangle.from_grasp(center, angle, opening, jaw)


def test_crop_window_maps_network_pixels_to_original_pixels():
    window = CropWindow(top=16, left=96, size=448)
    assert window.scale == 2.0
    assert window.to_image(0, 0) == (96.5, 16.5)  # centre of the first 2×2 block
    assert window.to_image(223, 223) == (96 + 447 - 0.5, 16 + 447 - 0.5)
    assert CropWindow(0, 0, 224).to_image(10, 20) == (20.0, 10.0)


def test_inpaint_fills_holes_and_refuses_mostly_invalid_depth():
    depth = np.full((60, 80), 0.7, np.float32)
    depth[:, 40:] = 0.8
    holes = depth.copy()
    holes[5:10, 5:10] = np.nan
    holes[0:4, 60:80] = 0.0  # touching the border, Drake's "too close" value
    holes[30, 30] = np.inf
    filled = inpaint_depth(holes)
    assert np.all(np.isfinite(filled)) and filled.dtype == np.float32
    np.testing.assert_allclose(filled, depth, atol=1e-3)
    assert np.isnan(holes[5, 5])  # the caller's array is untouched
    mostly_nan = np.full((10, 10), np.nan, np.float32)
    mostly_nan[0, :4] = 0.7
    with pytest.raises(ValueError, match="96% of the depth crop is invalid"):
        inpaint_depth(mostly_nan)


def test_normalisation_is_zero_mean_and_clipped():
    depth = np.linspace(0.5, 3.0, 100, dtype=np.float32).reshape(10, 10)
    normalised = normalise_depth(depth)
    assert normalised.min() == -1.0 and normalised.max() == 1.0
    np.testing.assert_allclose(normalise_depth(depth[:2]), depth[:2] - depth[:2].mean(), atol=1e-6)
    rgb = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    assert normalise_rgb(rgb).dtype == np.float32
    assert abs(normalise_rgb(rgb).mean()) < 1e-6
    np.testing.assert_allclose(normalise_rgb(rgb), rgb / 255.0 - (rgb / 255.0).mean(), atol=1e-6)


def test_encode_input_channel_order_and_hole_check():
    rgb = np.zeros((4, 6, 3), np.uint8)
    rgb[..., 0] = 255
    depth = np.linspace(0.5, 0.9, 24, dtype=np.float32).reshape(4, 6)
    x = encode_input(rgb, depth, 4)
    assert x.shape == (4, 4, 6) and x.dtype == np.float32
    np.testing.assert_allclose(x[0], normalise_depth(depth))
    np.testing.assert_allclose(x[1:], normalise_rgb(rgb).transpose(2, 0, 1))
    assert encode_input(None, depth, 1).shape == (1, 4, 6) and encode_input(rgb, None, 3).shape == (3, 4, 6)
    depth[0, 0] = np.nan
    with pytest.raises(ValueError, match="inpaint_depth"):
        encode_input(rgb, depth, 4)
    with pytest.raises(ValueError, match="got 2"):
        encode_input(rgb, depth, 2)


def test_decode_maps_recovers_angle_and_width():
    angle = np.deg2rad(-75.0)
    maps = np.zeros((4, 32, 32), np.float32)
    maps[1], maps[2], maps[3] = np.cos(2 * angle), np.sin(2 * angle), 0.2
    maps[0, 10, 12] = 1.0
    q, decoded, width = decode_maps(maps)
    assert np.unravel_index(np.argmax(q), q.shape) == (10, 12) and q.max() < 1.0  # smoothed
    np.testing.assert_allclose(decoded, angle, atol=1e-5)
    np.testing.assert_allclose(width, 0.2 * 150.0, rtol=1e-5)
    with pytest.raises(ValueError, match=r"4×H×W.*\(3, 32, 32\)"):
        decode_maps(maps[:3])


def test_preprocess_stacks_depth_then_rgb_at_224(detector):
    rgb, depth, _ = scene()
    x = detector.preprocess(rgb, depth, CROP)
    assert x.shape == (1, 4, 224, 224) and x.dtype == torch.float32
    box = x[0, 0] < 0  # the box is nearer than the mean depth
    assert box.any() and torch.all(x[0, 1][box] > x[0, 2][box])  # and it is red
    assert abs(x[0, 1:].mean().item()) < 1e-5 and abs(x[0, 0].mean().item()) < 1e-5
    assert detector.preprocess(rgb, depth).shape == (1, 4, 224, 224)  # centred square crop


def test_depth_only_and_rgb_only_models():
    rgb, depth, _ = scene()
    depth_only = GraspDetector(GRConvNet(in_channels=1, channels=4), device="cpu")
    assert depth_only.preprocess(None, depth, CROP).shape == (1, 1, 224, 224)
    rgb_only = GraspDetector(GRConvNet(in_channels=3, channels=4), device="cpu")
    assert rgb_only.best_grasp(rgb, None, CROP).depth is None


def test_nan_holes_are_inpainted_and_all_nan_raises(detector):
    rgb, depth, _ = scene()
    depth[100:140, 200:300] = np.nan
    depth[:, :5] = 0.0
    g = detector.best_grasp(rgb, depth, CROP)
    assert isinstance(g, ImageGrasp) and np.isfinite(g.depth) and 0.6 < g.depth < 0.75
    assert 96 <= g.u < 96 + 448 and 16 <= g.v < 16 + 448
    with pytest.raises(ValueError, match="invalid"):
        detector.best_grasp(rgb, np.full((H, W), np.nan, np.float32), CROP)


def test_bad_inputs_raise_clear_errors(detector):
    rgb, depth, _ = scene()
    with pytest.raises(ValueError, match="rgb must be an H×W×3 uint8 array, got float32"):
        detector.preprocess(rgb.astype(np.float32), depth)
    with pytest.raises(ValueError, match="depth must be an H×W float array"):
        detector.preprocess(rgb, depth[..., None])
    with pytest.raises(ValueError, match="depth must be an H×W float array"):
        detector.preprocess(rgb, (depth * 1000).astype(np.uint16))
    with pytest.raises(ValueError, match="rgb is 480×640 but depth is 240×320"):
        detector.preprocess(rgb, depth[::2, ::2])
    with pytest.raises(ValueError, match="does not fit in the 480×640 image"):
        detector.preprocess(rgb, depth, (100, 0, 448))
    with pytest.raises(ValueError, match="rgb must be"):
        detector.preprocess(None, depth)


def test_depth_not_in_metres_and_images_too_small_to_read_are_refused(detector):
    rgb, depth, _ = scene()
    with pytest.raises(ValueError, match=r"in metres: the crop's median depth is 700.*millimetres\? divide by 1000"):
        detector.best_grasp(rgb, depth * 1000)  # float millimetres: the table at 700 "m"
    with pytest.raises(ValueError, match="median depth is 0.0007"):
        detector.best_grasp(rgb, depth / 1000)
    for side in (1, 0):
        with pytest.raises(ValueError, match=f"the image is {side}×{side}: grasps are read from at least 32×32"):
            detector.best_grasp(rgb[:side, :side], depth[:side, :side])
    with pytest.raises(ValueError, match="size must be at least 32"):
        detector.best_grasp(rgb, depth, (0, 0, 8))


def test_grasps_are_local_peaks_above_threshold_best_first():
    q = np.zeros((224, 224), np.float32)
    for (r, c), value in {(50, 50): 0.9, (60, 60): 0.5, (150, 100): 0.7, (200, 200): 0.1}.items():
        q[r, c] = value
    zeros = np.zeros_like(q)
    prediction = GraspPrediction(q=q, angle=zeros, width=zeros + 10, depth=None, crop=CropWindow(0, 0, 448))
    grasps = prediction.grasps(max_grasps=5, min_distance=20, threshold_abs=0.2)
    # (60, 60) is within 20 px of the better (50, 50); (200, 200) is below the threshold.
    expected = [(100.5, 100.5, pytest.approx(0.9)), (300.5, 200.5, pytest.approx(0.7))]
    assert [(g.v, g.u, g.quality) for g in grasps] == expected
    assert grasps[0].width == 20.0
    assert len(prediction.grasps(max_grasps=1)) == 1
    assert prediction.best_grasp().quality == pytest.approx(0.9)


@pytest.mark.slow
def test_overfit_one_sample_finds_the_grasp():
    """GR-ConvNet (k = 8) fitted to one scene puts its best grasp on the labelled rectangle."""
    torch.manual_seed(0)
    rgb, depth, truth = scene()
    model = GRConvNet(channels=8, version=2, dropout=0.0)
    detector = GraspDetector(model, device="cpu")
    window = CropWindow(*CROP)
    label = GraspRectangle((truth.corners - [window.left, window.top] + 0.5) / window.scale - 0.5)
    target = encode_targets(*(torch.from_numpy(m)[None, None] for m in label_maps([label], (224, 224))))
    x = detector.preprocess(rgb, depth, CROP)

    model.train()
    optimiser = torch.optim.Adam(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(100):
        loss, _ = compute_loss(model(x), target)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 20
    # With a batch of one the BatchNorm running statistics lag the weights; refresh them so that
    # eval mode normalises like the last training step did.
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.momentum = 1.0
    with torch.no_grad():
        model(x)

    g = detector.best_grasp(rgb, depth, CROP)
    # Q = 1 was taught over the middle third of the rectangle (a 40 px square here): the peak is in it.
    assert skimage.measure.points_in_poly([[g.u, g.v]], truth.middle_third().corners)[0]
    assert angle_difference(g.angle, truth.angle) < np.deg2rad(10)
    assert g.width == pytest.approx(truth.width, rel=0.3)
    assert g.depth == pytest.approx(0.65) and g.quality > 0.7


def test_half_turn_averaging_makes_the_maps_turn_with_the_scene():
    """With average_half_turn the maps of a scene turned 180° are the maps of the scene turned 180°
    (a grasp and its half turn are one grasp), which a plain network does not guarantee."""
    torch.manual_seed(0)
    model = GRConvNet(channels=4)
    rgb, depth, _ = scene()
    crop = (16, 96, 448)  # turning the image turns this crop onto (H - 16 - 448, W - 96 - 448, 448)
    turned_crop = (H - crop[0] - crop[2], W - crop[1] - crop[2], crop[2])
    turned_rgb, turned_depth = np.ascontiguousarray(rgb[::-1, ::-1]), np.ascontiguousarray(depth[::-1, ::-1])
    for average in (True, False):
        detector = GraspDetector(model, device="cpu", optimize=False, average_half_turn=average)
        a = detector.predict(rgb, depth, crop)
        b = detector.predict(turned_rgb, turned_depth, turned_crop)
        same = np.allclose(a.q, b.q[::-1, ::-1], atol=1e-5) and np.allclose(a.width, b.width[::-1, ::-1], atol=1e-4)
        assert same == average
        if average:  # Θ is defined modulo π, so a half turn leaves it as it is
            assert np.max(angle_difference(a.angle, b.angle[::-1, ::-1])) < 1e-3

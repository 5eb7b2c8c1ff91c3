"""Grasp detection with a GR-ConvNet on raw RGB-D images, independent of Drake.

Pipeline: square crop -> depth inpainting -> resize to 224 -> normalisation -> network ->
smoothing -> grasps in the original image's pixels. Input channels are stacked depth first, then
R, G, B (as GR-ConvNet's public code); a 1-channel model takes depth only, a 3-channel one RGB only.
Training code shares the same steps: :func:`inpaint_depth`, :func:`encode_input` (normalisation and
channel order) and :func:`decode_maps` (smoothing and angle decoding), so that the network sees the
same statistics in training and at run time.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch
from skimage.feature import peak_local_max

from drake_manip.grasp import WIDTH_SCALE, ImageGrasp, wrap_angle
from drake_manip.models.grconvnet import INPUT_SIZE, GRConvNet
from drake_manip.models.optimize import BACKENDS, InferenceModel, optimize_for_inference

#: Gaussian σ (pixels of the network grid) applied to Q and the angle (via cos 2Θ, sin 2Θ), and to W.
SIGMA_Q_ANGLE = 2.0
SIGMA_WIDTH = 1.0
#: A crop (top, left, size) in original pixels, or None for the largest centred square.
Crop = tuple[int, int, int] | None
#: The smallest crop side (pixels) read: a smaller one is blown up over 7× to 224, and a grasp read
#: from its few pixels (on a 1×1 image, at u = -0.3) means nothing.
MIN_CROP = 32
#: Median depth (m) of a crop a tabletop camera can see; outside it the depth is not in metres
#: (millimetres read as metres put the table at 650 m, and the network still finds "grasps").
DEPTH_RANGE_M = (0.1, 3.0)


def inpaint_depth(depth: np.ndarray, max_invalid_fraction: float = 0.5) -> np.ndarray:
    """Depth (metres, float32) with NaN, infinite and non-positive pixels filled by cv2.inpaint;
    a float32 image without holes is returned as is (no copy).

    Raises ValueError when more than ``max_invalid_fraction`` of the pixels are invalid: there is
    then too little depth to trust a grasp.
    """
    invalid = ~np.isfinite(depth) | (depth <= 0)
    fraction = float(invalid.mean())
    if fraction > max_invalid_fraction:
        raise ValueError(
            f"{fraction:.0%} of the depth crop is invalid (NaN, inf or <= 0); "
            f"at most {max_invalid_fraction:.0%} can be inpainted"
        )
    if fraction == 0:
        return depth.astype(np.float32, copy=False)
    depth = depth.astype(np.float32)  # a copy: the caller's image is left untouched
    depth[invalid] = 0.0
    return cv2.inpaint(depth, invalid.astype(np.uint8), 3, cv2.INPAINT_NS)


def check_depth_in_metres(depth: np.ndarray) -> None:
    """ValueError unless the median of the valid (finite, positive) pixels is in DEPTH_RANGE_M."""
    valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size and not DEPTH_RANGE_M[0] <= (median := float(np.median(valid))) <= DEPTH_RANGE_M[1]:
        unit = " (millimetres? divide by 1000)" if median > 100 else ""
        raise ValueError(f"depth must be in metres: the crop's median depth is {median:.4g}, a tabletop camera "
                         f"sees {DEPTH_RANGE_M[0]}-{DEPTH_RANGE_M[1]} m{unit}")


def normalise_depth(depth: np.ndarray) -> np.ndarray:
    """Zero-mean depth clipped to ±1 m (GR-ConvNet's public normalisation)."""
    return np.clip(depth - depth.mean(), -1.0, 1.0)


def normalise_rgb(rgb: np.ndarray) -> np.ndarray:
    """uint8 RGB H×W×3 -> float32 in [0, 1] minus its mean over all pixels and channels."""
    rgb = rgb.astype(np.float32)
    rgb *= 1.0 / 255.0
    rgb -= rgb.mean()
    return rgb


def _describe(image) -> str:
    """'dtype array of shape (...)' or the type name, for error messages."""
    return f"{image.dtype} array of shape {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__


def _channels(in_channels: int) -> tuple[bool, bool]:
    """(uses RGB, uses depth) for a model with ``in_channels`` inputs."""
    if in_channels not in (1, 3, 4):
        raise ValueError(f"supported inputs are 1 (depth), 3 (RGB) or 4 (RGB-D) channels, got {in_channels}")
    return in_channels != 1, in_channels != 3


def _check_images(rgb: np.ndarray | None, depth: np.ndarray | None, in_channels: int) -> tuple[int, int]:
    """Validate the images a model with ``in_channels`` inputs needs and return their (height, width)."""
    uses_rgb, uses_depth = _channels(in_channels)
    shape = None
    if uses_rgb:
        if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be an H×W×3 uint8 array, got {_describe(rgb)}")
        shape = rgb.shape[:2]
    if uses_depth:
        if not isinstance(depth, np.ndarray) or depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth must be an H×W float array in metres, got {_describe(depth)}")
        if shape is not None and depth.shape != shape:
            raise ValueError(
                f"rgb is {shape[0]}×{shape[1]} but depth is {depth.shape[0]}×{depth.shape[1]}; they must match"
            )
        shape = depth.shape
    return shape


def encode_input(rgb: np.ndarray | None, depth: np.ndarray | None, in_channels: int) -> np.ndarray:
    """Network input C×H×W float32 from images already at network size: normalised depth first,
    then normalised R, G, B (a 1-channel model takes depth only, a 3-channel one RGB only).

    ``depth`` (metres) must be hole-free: run :func:`inpaint_depth` first.
    """
    height, width = _check_images(rgb, depth, in_channels)
    uses_rgb, uses_depth = _channels(in_channels)
    x = np.empty((in_channels, height, width), dtype=np.float32)
    if uses_depth:
        if not np.all(np.isfinite(depth)):
            raise ValueError("depth has NaN or infinite pixels; fill them with inpaint_depth first")
        x[0] = normalise_depth(depth)
    if uses_rgb:
        x[-3:] = normalise_rgb(rgb).transpose(2, 0, 1)
    return x


def decode_maps(maps: np.ndarray, width_scale: float = WIDTH_SCALE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, angle, width) from raw network maps 4×H×W (Q, cos 2Θ, sin 2Θ, W): Q and the angle
    smoothed with σ = 2 px, W with σ = 1 px; angle in [-π/2, π/2), width in pixels."""
    maps = np.asarray(maps, dtype=np.float32)
    if maps.ndim != 3 or maps.shape[0] != 4:
        raise ValueError(f"expected raw network maps 4×H×W (Q, cos, sin, width), got shape {maps.shape}")
    q, cos, sin = (cv2.GaussianBlur(m, (0, 0), SIGMA_Q_ANGLE) for m in maps[:3])
    # Smoothing cos 2Θ and sin 2Θ rather than Θ avoids artefacts at the ±90° wrap.
    angle = wrap_angle(0.5 * np.arctan2(sin, cos))
    width = cv2.GaussianBlur(maps[3], (0, 0), SIGMA_WIDTH) * width_scale
    return q, angle, width


def half_turn_average(network, x: torch.Tensor, maps: np.ndarray) -> np.ndarray:
    """``maps`` (B×4×H×W, ``network``'s raw maps of ``x``) averaged with its maps of ``x`` turned 180°,
    mapped back. A grasp and its half turn are the same grasp (Θ is defined modulo π), so Q, cos 2Θ,
    sin 2Θ and W compare cell for cell; the average cancels a network's one-sided bias, as a long
    box's grasp drifting towards one end."""
    turned = torch.cat(network(torch.flip(x, (2, 3))), dim=1).float().cpu().numpy()
    return 0.5 * (maps + turned[..., ::-1, ::-1])


def _resize(image: np.ndarray, size: int) -> np.ndarray:
    """Square image resized to size × size (area averaging when shrinking); unchanged if already so."""
    if image.shape[0] == size:
        return image
    interpolation = cv2.INTER_AREA if image.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(image, (size, size), interpolation=interpolation)


@dataclass(frozen=True)
class CropWindow:
    """Square crop ``[top, top + size) × [left, left + size)`` of the original image, resized to 224."""

    top: int
    left: int
    size: int

    @property
    def scale(self) -> float:
        """Original pixels per network pixel."""
        return self.size / INPUT_SIZE

    def to_image(self, row: float, col: float) -> tuple[float, float]:
        """(u, v) in the original image of the network pixel (row, col); pixel centres are integers."""
        return self.left + (col + 0.5) * self.scale - 0.5, self.top + (row + 0.5) * self.scale - 0.5


@dataclass(frozen=True, eq=False)
class GraspPrediction:
    """Smoothed network maps on the 224×224 grid of one crop, and the grasps read from them.

    ``q`` is the quality, ``angle`` Θ in [-π/2, π/2), ``width`` the opening in network pixels,
    ``depth`` the inpainted depth of the crop at original resolution (None without depth input).
    """

    q: np.ndarray
    angle: np.ndarray
    width: np.ndarray
    depth: np.ndarray | None
    crop: CropWindow

    def _grasp_at(self, row: int, col: int) -> ImageGrasp:
        u, v = self.crop.to_image(row, col)
        depth = None
        if self.depth is not None:
            r = min(max(round(v) - self.crop.top, 0), self.crop.size - 1)
            c = min(max(round(u) - self.crop.left, 0), self.crop.size - 1)
            depth = float(self.depth[r, c])
        return ImageGrasp(
            u=u,
            v=v,
            depth=depth,
            angle=float(self.angle[row, col]),
            width=float(max(self.width[row, col], 0.0) * self.crop.scale),
            quality=float(self.q[row, col]),
        )

    def best_grasp(self) -> ImageGrasp:
        """The grasp at the maximum of Q."""
        row, col = np.unravel_index(np.argmax(self.q), self.q.shape)
        return self._grasp_at(int(row), int(col))

    def grasps(self, max_grasps: int = 5, min_distance: int = 20, threshold_abs: float = 0.2) -> list[ImageGrasp]:
        """Up to ``max_grasps`` grasps at local maxima of Q above ``threshold_abs``, at least
        ``min_distance`` network pixels apart (and as far from the crop border), best first."""
        peaks = peak_local_max(self.q, min_distance=min_distance, threshold_abs=threshold_abs, num_peaks=max_grasps)
        return [self._grasp_at(int(row), int(col)) for row, col in peaks]


class GraspDetector:
    """Runs a GRConvNet on RGB-D images and returns grasps in original image pixels.

    ``device`` None picks CUDA when available, else CPU; the model is moved there and put in eval
    mode. ``width_scale`` must be the value the training labels used (see ``label_maps``).
    ``optimize`` is a backend of :func:`~drake_manip.models.optimize.optimize_for_inference` (True
    means "auto", False "eager"); it is built on the first prediction and again whenever the
    model's weights have changed since, e.g. by further training. ``average_half_turn`` runs the
    network on the crop and on the crop turned 180° and averages the maps (:func:`half_turn_average`),
    at twice the inference time.
    """

    def __init__(
        self,
        model: GRConvNet,
        device: str | torch.device | None = None,
        width_scale: float = WIDTH_SCALE,
        max_invalid_fraction: float = 0.5,
        optimize: bool | str = "auto",
        average_half_turn: bool = False,
    ):
        _channels(model.in_channels)
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.model = model.to(self.device).eval()
        self.width_scale = width_scale
        self.max_invalid_fraction = max_invalid_fraction
        self.average_half_turn = average_half_turn
        self.backend = {True: "auto", False: "eager"}.get(optimize, optimize)
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown optimize {optimize!r}; choose True, False or one of {', '.join(BACKENDS)}")
        self._inference, self._weights_seen = None, None

    def _optimized(self) -> InferenceModel:
        """The optimised network, rebuilt when a parameter or buffer was replaced or changed in
        place (torch's version counters) since it was built."""
        weights = [(id(t), t._version) for t in (*self.model.parameters(), *self.model.buffers())]
        if weights != self._weights_seen:
            self._inference, self._weights_seen = optimize_for_inference(self.model, self.backend), weights
        return self._inference

    @staticmethod
    def _crop_window(shape: tuple[int, int], crop: Crop) -> CropWindow:
        """The requested crop, validated; None is the largest centred square."""
        height, width = shape
        if crop is None:
            size = min(height, width)
            if size < MIN_CROP:
                raise ValueError(f"the image is {height}×{width}: grasps are read from at least "
                                 f"{MIN_CROP}×{MIN_CROP} pixels")
            return CropWindow((height - size) // 2, (width - size) // 2, size)
        top, left, size = (int(x) for x in crop)
        if size < MIN_CROP or top < 0 or left < 0 or top + size > height or left + size > width:
            raise ValueError(
                f"crop (top={top}, left={left}, size={size}) does not fit in the {height}×{width} image"
                + (f" (its size must be at least {MIN_CROP})" if size < MIN_CROP else "")
            )
        return CropWindow(top, left, size)

    def _prepare(self, rgb, depth, crop) -> tuple[torch.Tensor, CropWindow, np.ndarray | None]:
        """Network input 1×C×224×224, the crop window and the inpainted depth crop."""
        in_channels = self.model.in_channels
        window = self._crop_window(_check_images(rgb, depth, in_channels), crop)
        uses_rgb, uses_depth = _channels(in_channels)
        rows = slice(window.top, window.top + window.size)
        cols = slice(window.left, window.left + window.size)
        if uses_depth:
            check_depth_in_metres(depth[rows, cols])
        depth_crop = inpaint_depth(depth[rows, cols], self.max_invalid_fraction) if uses_depth else None
        x = encode_input(
            _resize(rgb[rows, cols], INPUT_SIZE) if uses_rgb else None,
            _resize(depth_crop, INPUT_SIZE) if uses_depth else None,
            in_channels,
        )
        return torch.from_numpy(x).unsqueeze(0).to(self.device), window, depth_crop

    def preprocess(self, rgb: np.ndarray | None, depth: np.ndarray | None, crop: Crop = None) -> torch.Tensor:
        """Network input (1×C×224×224 on the detector's device) for an RGB H×W×3 uint8 image and
        a depth H×W float image in metres (checked: :data:`DEPTH_RANGE_M`); ``crop`` is (top, left,
        size) in pixels, at least :data:`MIN_CROP` of them."""
        return self._prepare(rgb, depth, crop)[0]

    def predict(self, rgb: np.ndarray | None, depth: np.ndarray | None, crop: Crop = None) -> GraspPrediction:
        """Run the network and post-process its maps (Gaussian smoothing, angle decoding)."""
        x, window, depth_crop = self._prepare(rgb, depth, crop)
        network = self._optimized()
        maps = torch.cat(network(x), dim=1).float().cpu().numpy()
        if self.average_half_turn:
            maps = half_turn_average(network, x, maps)
        q, angle, width = decode_maps(maps[0], self.width_scale)
        return GraspPrediction(q=q, angle=angle, width=width, depth=depth_crop, crop=window)

    def best_grasp(self, rgb: np.ndarray | None, depth: np.ndarray | None, crop: Crop = None) -> ImageGrasp:
        """The single best grasp (argmax of Q) in original image pixels."""
        return self.predict(rgb, depth, crop).best_grasp()

    def grasps(
        self,
        rgb: np.ndarray | None,
        depth: np.ndarray | None,
        crop: Crop = None,
        max_grasps: int = 5,
        min_distance: int = 20,
        threshold_abs: float = 0.2,
    ) -> list[ImageGrasp]:
        """Grasps at local maxima of Q (see :meth:`GraspPrediction.grasps`), best first."""
        return self.predict(rgb, depth, crop).grasps(max_grasps, min_distance, threshold_abs)

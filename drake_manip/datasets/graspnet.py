"""GraspNet-1Billion rectangle labels (190 scenes x 256 views, 1280x720, Kinect or RealSense).

Layout: ``<root>/scenes/scene_XXXX/<camera>/{rgb,depth,rect}/NNNN.{png,png,npy}``; depth is a
uint16 PNG in millimetres (0 = no reading).

Label layout, from graspnetAPI (github.com/graspnet/graspnetAPI, ``graspnetAPI/grasp.py``
``RectGrasp`` / ``RectGraspGroup`` and ``docs/source/grasp_format.rst``): each row of
``rect/NNNN.npy`` is ``center_x, center_y, open_x, open_y, height, score, object_id`` in pixels.
The open point is where one finger sits: the opening width is twice the centre-to-open-point
distance (``RectGrasp.to_opencv_image`` draws the rectangle ``center ± (open - center)``), and
``height`` is the jaw size.

Quality filter: the raw GraspNet label of a grasp is the lowest friction coefficient μ at which
it holds, and the **lower** μ, the better the grasp (``grasp_format.rst``: "the lower score the
grasp has, the better it is"; ``GraspNet.loadGrasp``: "the LOWER the friction coefficient is, the
better the grasp is"). The loaded and rectangle labels store ``score = 1.1 - μ`` (higher is
better): ``grasp_format.rst`` says so and ``GraspNet.loadGrasp`` computes it, and the rectangle
labels are converted from those 6-D labels (``examples/exam_generate_rectangle_grasp.py``).
Before commit 335617e (May 2021) ``loadGrasp(format='rect')`` kept rows with
``score >= 1.1 - fric_coef_thresh``, default threshold 0.4. The dissertation's "poor grasp quality
(μ < 0.4)" is therefore read as the GraspNet friction threshold: a label is kept when
``μ = 1.1 - score <= 0.4`` (score >= 0.7) and dropped as poor otherwise.

Crop (dissertation): a ``crop_size`` square (720) around the mean centre of the kept labels,
shifted to stay inside the image; labels with a corner outside the crop are dropped (a corner is
inside when it lies within the crop's pixel extent [-0.5, crop_size - 0.5]). Without any kept
label the crop is centred on the image.

Object ids are scene ids (``scene_XXXX``): the views of one scene show the same objects, so
grouping by scene keeps them on one side of an object-wise split.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from drake_manip.datasets.base import (
    GraspDataset,
    GraspSample,
    MalformedFileError,
    clean_depth,
    finite_rectangles,
    progress,
    read_rgb,
    read_uint16_png,
    rectangles_from_grasps,
    require_dir,
    require_file,
    require_nonempty,
)

CAMERAS = ("kinect", "realsense")
#: Scene ids of the GraspNet splits (dissertation and graspnetAPI).
SCENE_SPLITS = {
    "train": range(0, 100),
    "seen": range(100, 130),
    "similar": range(130, 160),
    "novel": range(160, 190),
    "test": range(100, 190),
    "all": range(0, 190),
}
#: Friction coefficient above which a label counts as poor (graspnetAPI's default threshold).
MAX_FRICTION = 0.4
#: ``score = SCORE_OFFSET - μ`` in graspnetAPI's loaded and rectangle labels.
SCORE_OFFSET = 1.1
_VIEW = re.compile(r"^(\d{4})\.npy$")


def rect_labels_to_rectangles(labels: np.ndarray) -> np.ndarray:
    """Label rows (N, 7) -> corners (N, 4, 2); a row whose open point is its centre gives NaN."""
    labels = np.asarray(labels, dtype=np.float64).reshape(-1, 7)
    half_axes = labels[:, 2:4] - labels[:, 0:2]
    half_widths = np.linalg.norm(half_axes, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        directions = half_axes / half_widths[:, None]
    return rectangles_from_grasps(labels[:, 0:2], directions, 2 * half_widths, labels[:, 4])


def friction_coefficients(labels: np.ndarray) -> np.ndarray:
    """μ of each label row, from its score column (``μ = 1.1 - score``)."""
    return SCORE_OFFSET - np.asarray(labels, dtype=np.float64).reshape(-1, 7)[:, 5]


def filter_by_friction(labels: np.ndarray, max_friction: float = MAX_FRICTION) -> np.ndarray:
    """Keep the label rows with μ <= max_friction, the robust grasps (a 1e-6 tolerance absorbs
    the float32 rounding of stored scores such as 0.7)."""
    labels = np.asarray(labels).reshape(-1, 7)
    return labels[friction_coefficients(labels) <= max_friction + 1e-6]


def crop_origin(centres: np.ndarray, image_shape: tuple[int, int], crop_size: int) -> tuple[int, int]:
    """Top-left (x0, y0) of the ``crop_size`` square around the mean of ``centres`` (N, 2),
    kept inside an image of (height, width); the image centre when there is no centre."""
    height, width = image_shape
    if crop_size > min(height, width):
        raise ValueError(f"crop size {crop_size} exceeds the image size {width}x{height}")
    centre = np.mean(centres, axis=0) if len(centres) else np.array([(width - 1) / 2, (height - 1) / 2])
    x0 = int(np.clip(np.round(centre[0] - (crop_size - 1) / 2), 0, width - crop_size))
    y0 = int(np.clip(np.round(centre[1] - (crop_size - 1) / 2), 0, height - crop_size))
    return x0, y0


def scene_ids(split: str | Iterable[int]) -> list[int]:
    """Scene ids of a split name (see SCENE_SPLITS) or of an explicit list of ids."""
    if isinstance(split, str):
        if split not in SCENE_SPLITS:
            raise ValueError(f"unknown GraspNet split {split!r}; choose from {sorted(SCENE_SPLITS)}")
        return list(SCENE_SPLITS[split])
    return sorted(int(s) for s in split)


class GraspNetDataset(GraspDataset):
    """Views of the chosen scenes and camera that have a ``rect`` label file, cropped and filtered."""

    def __init__(
        self,
        root: Path | str,
        camera: str = "kinect",
        split: str | Iterable[int] = "train",
        crop_size: int = 720,
        max_friction: float = MAX_FRICTION,
    ):
        root = require_dir(root, "GraspNet")
        if camera not in CAMERAS:
            raise ValueError(f"unknown GraspNet camera {camera!r}; choose from {CAMERAS}")
        self.crop_size, self.max_friction = crop_size, max_friction
        label_files = []
        for scene in scene_ids(split):
            rect_dir = root / "scenes" / f"scene_{scene:04d}" / camera / "rect"
            if rect_dir.is_dir():
                label_files += sorted(p for p in rect_dir.iterdir() if _VIEW.match(p.name))
        require_nonempty(
            label_files, root, f"scenes/scene_XXXX/{camera}/rect/NNNN.npy for scenes of split {split!r}"
        )
        self._views = []
        for path in progress(label_files, len(label_files), "Indexing GraspNet"):
            camera_dir, view = path.parent.parent, path.stem
            require_file(camera_dir / "rgb" / f"{view}.png", "GraspNet image")
            require_file(camera_dir / "depth" / f"{view}.png", "GraspNet depth")
            self._views.append(path)
        scenes = [path.parent.parent.parent.name for path in self._views]
        self._image_ids = [f"{scene}/{camera}/{path.stem}" for scene, path in zip(scenes, self._views)]
        self._object_ids = scenes

    def load(self, index: int) -> GraspSample:
        path = self._views[index]
        camera_dir, view = path.parent.parent, path.stem
        labels = np.load(path, allow_pickle=False)
        if labels.ndim != 2 or labels.shape[1] != 7:
            expected, got = "an (N, 7) array of rectangle labels", f"shape {labels.shape}"
            raise MalformedFileError(path, None, expected, got)
        labels = filter_by_friction(labels, self.max_friction)
        rgb = read_rgb(camera_dir / "rgb" / f"{view}.png")
        depth = clean_depth(read_uint16_png(camera_dir / "depth" / f"{view}.png") / 1000.0)
        rectangles = finite_rectangles(rect_labels_to_rectangles(labels))
        x0, y0 = crop_origin(rectangles.mean(axis=1), depth.shape, self.crop_size)
        rectangles = rectangles - (x0, y0)
        inside = ((rectangles >= -0.5) & (rectangles <= self.crop_size - 0.5)).all(axis=(1, 2))
        window = np.s_[y0:y0 + self.crop_size, x0:x0 + self.crop_size]
        return GraspSample(
            rgb=np.ascontiguousarray(rgb[window]),
            depth=np.ascontiguousarray(depth[window]),
            rectangles=rectangles[inside],
            object_id=self._object_ids[index],
            image_id=self._image_ids[index],
        )

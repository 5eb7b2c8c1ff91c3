"""Geometric augmentation of GraspSamples (crop, zoom, rotation) with labels kept aligned.

Every geometric operation is one 2x3 affine matrix from source pixel coordinates (x, y) to output
pixel coordinates, pixel centres at integers (OpenCV's convention). The same matrix warps the
images and maps the rectangle corners, so labels stay aligned with pixels; crop, zoom and
rotation compose into one matrix and the images are resampled once. Angles are in radians and
positive turns counter-clockwise as seen on screen (x right, y down), like
``cv2.getRotationMatrix2D``. RGB is interpolated bilinearly; depth with nearest neighbour, which
neither blends object and background depths nor spreads NaN. Area outside the source is black
in RGB and NaN in depth.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from drake_manip.datasets.base import GraspSample

ZOOM_RANGE = (0.5, 1.0)


def transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Apply a 2x3 affine matrix to points of shape (..., 2)."""
    matrix = np.asarray(matrix, dtype=np.float64)
    return points @ matrix[:, :2].T + matrix[:, 2]


def affine_warp(sample: GraspSample, matrix: np.ndarray, size: tuple[int, int]) -> GraspSample:
    """Warp images and rectangles of ``sample`` by ``matrix`` into an output of (width, height)."""
    matrix = np.asarray(matrix, dtype=np.float64)
    size = (int(size[0]), int(size[1]))
    rgb = cv2.warpAffine(sample.rgb, matrix, size, flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    depth = cv2.warpAffine(sample.depth, matrix, size, flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
    return dataclasses.replace(
        sample, rgb=rgb, depth=depth,
        rectangles=transform_points(sample.rectangles, matrix),
        negatives=transform_points(sample.negatives, matrix),
    )


def image_centre(sample: GraspSample) -> np.ndarray:
    """(x, y) of the centre of the image, between pixels for even sizes."""
    height, width = sample.shape
    return np.array([(width - 1) / 2, (height - 1) / 2])


def grasp_centre(sample: GraspSample) -> np.ndarray:
    """Mean of all positive rectangle corners, or the image centre when there is none."""
    return sample.rectangles.reshape(-1, 2).mean(axis=0) if len(sample.rectangles) else image_centre(sample)


def crop(sample: GraspSample, centre: tuple[float, float], size: int) -> GraspSample:
    """The ``size`` x ``size`` window whose centre is ``centre`` rounded to whole pixels."""
    x0, y0 = np.round(np.asarray(centre, dtype=np.float64) - (size - 1) / 2)
    return affine_warp(sample, [[1, 0, -x0], [0, 1, -y0]], (size, size))


def zoom(sample: GraspSample, factor: float) -> GraspSample:
    """Show the central ``factor`` fraction of the image at full size (factor < 1 magnifies)."""
    matrix = cv2.getRotationMatrix2D(tuple(image_centre(sample)), 0.0, 1.0 / factor)
    return affine_warp(sample, matrix, sample.shape[::-1])


def rotate(sample: GraspSample, angle: float) -> GraspSample:
    """Rotate by ``angle`` (radians, counter-clockwise on screen) about the image centre."""
    matrix = cv2.getRotationMatrix2D(tuple(image_centre(sample)), np.degrees(angle), 1.0)
    return affine_warp(sample, matrix, sample.shape[::-1])


def augment_matrix(centre: np.ndarray, size: int, angle: float, factor: float) -> np.ndarray:
    """Matrix taking the ``factor * size`` square around ``centre``, turned by ``angle``, to a
    ``size`` x ``size`` output: crop, zoom and rotation in one."""
    matrix = cv2.getRotationMatrix2D(tuple(map(float, centre)), np.degrees(angle), 1.0 / factor)
    matrix[:, 2] += (size - 1) / 2 - np.asarray(centre, dtype=np.float64)
    return matrix


def random_augment(
    sample: GraspSample,
    rng: np.random.Generator,
    size: int | None = None,
    max_shift: float = 50.0,
    zoom_range: tuple[float, float] = ZOOM_RANGE,
    max_angle: float = np.pi,
) -> GraspSample:
    """Random crop, zoom and rotation, all drawn from ``rng`` (so reproducible from its seed).

    The crop is a ``size`` square (default: the shorter image side) around the grasp centre moved
    by up to ``max_shift`` pixels in x and y; the zoom factor is uniform in ``zoom_range`` and the
    angle uniform in [-max_angle, max_angle] (the default allows any angle).
    """
    size = min(sample.shape) if size is None else size
    centre = grasp_centre(sample) + rng.uniform(-max_shift, max_shift, size=2)
    factor = rng.uniform(*zoom_range)
    angle = rng.uniform(-max_angle, max_angle)
    return affine_warp(sample, augment_matrix(centre, size, angle, factor), (size, size))

"""Jacquard dataset (54k rendered images of 11k objects), and its writer for Drake-rendered data.

Per image ``<id>`` (real names are ``<n>_<objectid>``, inside an ``<objectid>/`` folder), found
anywhere under the root:

- ``<id>_RGB.png``: the RGB image (1024x1024 in the real set);
- ``<id>_perfect_depth.tiff``: float32 depth in metres (read and written with tifffile);
- ``<id>_grasps.txt``: one grasp per line ``x;y;θ;w;h``: centre (x, y) in pixels, θ in degrees,
  w the opening width, h the jaw size, in pixels.

Angle convention (the one GG-CNN's Jacquard loader implies): the grasp axis points along
``(cos θ, sin θ)`` in image coordinates (x right, y down), i.e. θ turns clockwise on screen.
Corners follow ``base.rectangles_from_grasps``: p0→p1 along the axis (length w), p1→p2 along
``(-sin θ, cos θ)`` (length h).

Object id: ``<objectid>`` when the image id has the form ``<n>_<objectid>``, else the name of the
folder holding the files. The writer below produces exactly what the reader reads, so the
Drake-rendered set should be written as ``<root>/<objectid>/<n>_<objectid>_*``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import tifffile

from drake_manip.datasets.base import (
    GraspDataset,
    GraspSample,
    MalformedFileError,
    clean_depth,
    finite_rectangles,
    parse_floats,
    progress,
    read_lines,
    read_rgb,
    rectangles_from_grasps,
    require_dir,
    require_file,
    require_nonempty,
    sibling,
    write_rgb,
)

RGB_SUFFIX = "_RGB.png"
DEPTH_SUFFIX = "_perfect_depth.tiff"
GRASPS_SUFFIX = "_grasps.txt"
_REAL_NAME = re.compile(r"^\d+_(.+)$")


def jacquard_to_rectangles(grasps: np.ndarray) -> np.ndarray:
    """Rows (N, 5) ``x, y, θ[deg], w, h`` -> corners (N, 4, 2)."""
    grasps = np.asarray(grasps, dtype=np.float64).reshape(-1, 5)
    theta = np.deg2rad(grasps[:, 2])
    directions = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return rectangles_from_grasps(grasps[:, :2], directions, grasps[:, 3], grasps[:, 4])


def rectangles_to_jacquard(rectangles: np.ndarray) -> np.ndarray:
    """Corners (N, 4, 2) -> rows (N, 5) ``x, y, θ[deg], w, h``; θ is the p0→p1 direction.

    Inverse of :func:`jacquard_to_rectangles` for rectangles whose p1→p2 edge turns +90° from
    p0→p1 in (x, y), as that function produces; for the mirrored corner order the same rectangle
    comes back with its corners relabelled.
    """
    rectangles = np.asarray(rectangles, dtype=np.float64).reshape(-1, 4, 2)
    axis = rectangles[:, 1] - rectangles[:, 0]
    jaw = rectangles[:, 2] - rectangles[:, 1]
    return np.column_stack([
        rectangles.mean(axis=1),
        np.rad2deg(np.arctan2(axis[:, 1], axis[:, 0])),
        np.linalg.norm(axis, axis=1),
        np.linalg.norm(jaw, axis=1),
    ])


def read_jacquard_grasps(path: Path) -> np.ndarray:
    """Rows (N, 5) of a ``_grasps.txt`` file."""
    rows = [parse_floats(path, number, text, 5, sep=";") for number, text in read_lines(path)]
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


def read_depth_tiff(path: Path) -> np.ndarray:
    """Single-channel float TIFF depth in metres; non-positive or non-finite values become NaN."""
    depth = np.squeeze(tifffile.imread(require_file(path, "depth image")))
    if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
        got = f"{depth.dtype} of shape {depth.shape}"
        raise MalformedFileError(path, None, "a single-channel float TIFF", got)
    return clean_depth(depth)


def write_jacquard_sample(
    directory: Path | str, image_id: str, rgb: np.ndarray, depth: np.ndarray, grasps: np.ndarray
) -> tuple[Path, Path, Path]:
    """Write one sample in the Jacquard format; returns the RGB, depth and grasp file paths.

    ``grasps`` is either corners (N, 4, 2) or Jacquard rows (N, 5). Depth is stored as float32
    metres (NaN kept); numbers are written with Python's shortest exact repr, so reading the
    files back gives the same rows and corners to floating-point precision.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    grasps = np.asarray(grasps, dtype=np.float64)
    if grasps.ndim == 3 and grasps.shape[1:] == (4, 2):
        rows = rectangles_to_jacquard(grasps)
    elif (grasps.ndim == 2 and grasps.shape[1] == 5) or grasps.size == 0:
        rows = grasps.reshape(-1, 5)
    else:
        raise ValueError(f"grasps must be corners (N, 4, 2) or rows (N, 5), got shape {grasps.shape}")
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth shape {depth.shape} does not match rgb shape {rgb.shape[:2]}")
    paths = tuple(directory / f"{image_id}{s}" for s in (RGB_SUFFIX, DEPTH_SUFFIX, GRASPS_SUFFIX))
    write_rgb(paths[0], rgb)
    tifffile.imwrite(paths[1], depth)
    paths[2].write_text("".join(";".join(repr(float(v)) for v in row) + "\n" for row in rows))
    return paths


class JacquardDataset(GraspDataset):
    """The Jacquard layout under ``root``, one sample per ``<id>_grasps.txt``, sorted by path."""

    def __init__(self, root: Path | str):
        root = require_dir(root, "Jacquard")
        grasp_files = sorted(require_nonempty(
            list(root.rglob(f"*{GRASPS_SUFFIX}")), root, f"<id>{GRASPS_SUFFIX} files with "
            f"<id>{RGB_SUFFIX} and <id>{DEPTH_SUFFIX} beside them",
        ))
        self._prefixes = []
        for path in progress(grasp_files, len(grasp_files), "Indexing Jacquard"):
            prefix = path.with_name(path.name[: -len(GRASPS_SUFFIX)])
            require_file(sibling(prefix, RGB_SUFFIX), "Jacquard image")
            require_file(sibling(prefix, DEPTH_SUFFIX), "Jacquard depth")
            self._prefixes.append(prefix)
        self._image_ids = [prefix.name for prefix in self._prefixes]
        self._object_ids = [_object_id(prefix) for prefix in self._prefixes]

    def load(self, index: int) -> GraspSample:
        prefix = self._prefixes[index]
        rows = read_jacquard_grasps(sibling(prefix, GRASPS_SUFFIX))
        return GraspSample(
            rgb=read_rgb(sibling(prefix, RGB_SUFFIX)),
            depth=read_depth_tiff(sibling(prefix, DEPTH_SUFFIX)),
            rectangles=finite_rectangles(jacquard_to_rectangles(rows)),
            object_id=self._object_ids[index],
            image_id=self._image_ids[index],
        )


def _object_id(prefix: Path) -> str:
    """``<n>_<objectid>`` -> ``<objectid>``; any other name -> its folder's name."""
    match = _REAL_NAME.match(prefix.name)
    return match.group(1) if match else prefix.parent.name

"""Cornell grasping dataset (885 images of 240 objects, folders ``01`` .. ``10``).

Per image, found anywhere under the root:

- ``pcdNNNNr.png``: the 640x480 RGB image;
- ``pcdNNNN.txt``: the point cloud in PCD v0.7 ASCII form, header lines then one line
  ``x y z rgb index`` per point (millimetres); the point belongs to pixel
  ``row = index // W, col = index % W`` with W the image width, 640 (Cornell's readme gives the
  same map 1-based);
- ``pcdNNNNcpos.txt`` / ``pcdNNNNcneg.txt``: positive / negative rectangles, four lines ``x y``
  per rectangle, kept in the file's corner order. Cornell's readme says "the first two
  coordinates of a rectangle define the line representing the orientation of the gripper
  plate"; like the GG-CNN / GR-ConvNet loaders we take p0→p1 as the grasp axis (the direction
  the plates close along, its length the opening width), as in ``base.py``. Rectangles with a
  NaN coordinate occur in the real files and are skipped. A missing ``cneg`` file means no
  negatives.

Depth: the Euclidean norm of each point's (x, y, z), converted from millimetres to metres, as in
the public GG-CNN / GR-ConvNet Cornell pipelines. Cornell's points are expressed in the robot's
base frame, so neither z nor the norm is the camera distance; the norm varies smoothly over the
scene, and the network only sees depth with its mean removed. Pixels without a point, and points
at the origin, are NaN.

Object ids: Cornell's readme defines no image-to-object file; pass ``object_map`` (a dict, or a
text file of lines ``<image> <object> [ignored ...]`` where ``<image>`` is ``pcd0100``, ``0100``
or ``100``) for true object-wise splits. Without it every image is its own object, which makes an
object-wise split degenerate into an image-wise one.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from drake_manip.datasets.base import (
    DatasetError,
    GraspDataset,
    GraspSample,
    MalformedFileError,
    clean_depth,
    empty_rectangles,
    finite_rectangles,
    numbered_lines,
    parse_floats,
    parse_table,
    progress,
    read_lines,
    read_rgb,
    require_dir,
    require_file,
    require_nonempty,
    sibling,
)

_CPOS = re.compile(r"^pcd(\d+)cpos\.txt$")
_IMAGE_NUMBER = re.compile(r"^(?:pcd)?(\d+)$")
_PCD_HEADER_KEYS = {"VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS"}
_LAYOUT = "pcdNNNNcpos.txt files (with pcdNNNNr.png and pcdNNNN.txt beside them)"


def read_cornell_rectangles(path: Path) -> np.ndarray:
    """Rectangles (N, 4, 2) of a ``cpos`` / ``cneg`` file; those with a NaN corner are skipped."""
    lines = read_lines(path)
    if not lines:
        return empty_rectangles()
    if len(lines) % 4:
        got = f"{len(lines)} lines"
        raise MalformedFileError(path, lines[-1][0], "a multiple of 4 corner lines 'x y'", got)
    corners = np.array([parse_floats(path, number, text, 2) for number, text in lines])
    return finite_rectangles(corners.reshape(-1, 4, 2))


def read_pcd_depth(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """Depth image (metres, NaN where no point) of the given (height, width) from a PCD file."""
    fields: list[str] | None = None
    points: int | None = None
    with open(require_file(path, "Cornell point cloud"), encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(iter(f.readline, ""), 1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            key, _, value = text.partition(" ")
            key = key.upper()
            if key == "DATA":
                if value.strip().lower() != "ascii":
                    raise MalformedFileError(path, number, "'DATA ascii'", repr(text))
                break
            if key not in _PCD_HEADER_KEYS:
                raise MalformedFileError(path, number, "a PCD header line or 'DATA ascii'", repr(text))
            if key == "FIELDS":
                fields = value.split()
            elif key == "POINTS":
                points = int(parse_floats(path, number, value, 1)[0])
        else:
            raise MalformedFileError(path, None, "a PCD header ending in 'DATA ascii'", "no DATA line")
        data = f.read()
    if fields is None or not {"x", "y", "z", "index"} <= set(fields):
        raise MalformedFileError(path, None, "a FIELDS line naming x y z index", f"FIELDS {fields}")

    table = parse_table(path, data, number + 1, len(fields))
    if points is not None and points != len(table):
        raise MalformedFileError(path, None, f"{points} points (header POINTS)", f"{len(table)} data lines")
    xyz = table[:, [fields.index(name) for name in ("x", "y", "z")]]
    index = table[:, fields.index("index")]
    height, width = shape
    bad = (index != np.round(index)) | (index < 0) | (index >= height * width)
    if bad.any():
        line, text = numbered_lines(data, number + 1)[int(np.argmax(bad))]
        raise MalformedFileError(path, line, f"an integer pixel index in [0, {height * width})", repr(text))
    depth = np.full(height * width, np.nan, dtype=np.float32)
    depth[index.astype(np.int64)] = np.linalg.norm(xyz, axis=1) / 1000.0
    return clean_depth(depth.reshape(height, width))


def read_object_map(source: Mapping[str | int, str] | Path | str) -> dict[int, str]:
    """Image number -> object id, from a mapping or a text file of lines ``<image> <object> ...``."""
    if isinstance(source, Mapping):
        mapping = {}
        for image, obj in source.items():
            match = _IMAGE_NUMBER.match(str(image))
            if match is None:
                raise ValueError(f"object map key {image!r} is not an image name like pcd0100 or 100")
            mapping[int(match.group(1))] = str(obj)
        return mapping
    path = Path(source)
    mapping = {}
    for number, text in read_lines(path):
        fields = text.split()
        match = _IMAGE_NUMBER.match(fields[0])
        if len(fields) < 2 or match is None:
            expected = "'<image> <object> ...' with <image> like pcd0100"
            raise MalformedFileError(path, number, expected, repr(text))
        mapping[int(match.group(1))] = fields[1]
    return mapping


class CornellDataset(GraspDataset):
    """The Cornell layout under ``root``, one sample per ``pcdNNNNcpos.txt``, in image order."""

    def __init__(
        self, root: Path | str, object_map: Mapping[str | int, str] | Path | str | None = None
    ):
        root = require_dir(root, "Cornell")
        found: dict[int, Path] = {}
        for path in root.rglob("pcd*cpos.txt"):
            match = _CPOS.match(path.name)
            if match is None:
                continue
            number = int(match.group(1))
            if number in found:
                raise DatasetError(f"image {number} appears twice: {found[number]} and {path}")
            found[number] = path
        numbers = sorted(require_nonempty(list(found), root, _LAYOUT))
        self._stems = []
        for number in progress(numbers, len(numbers), "Indexing Cornell"):
            stem = found[number].with_name(found[number].name[: -len("cpos.txt")])
            require_file(sibling(stem, "r.png"), "Cornell image")
            require_file(sibling(stem, ".txt"), "Cornell point cloud")
            self._stems.append(stem)
        self._image_ids = [stem.name for stem in self._stems]
        if object_map is None:
            self._object_ids = list(self._image_ids)
        else:
            mapping = read_object_map(object_map)
            missing = [n for n in numbers if n not in mapping]
            if missing:
                raise DatasetError(f"object map has no entry for images {missing[:10]}")
            self._object_ids = [mapping[n] for n in numbers]

    def load(self, index: int) -> GraspSample:
        stem = self._stems[index]
        rgb = read_rgb(sibling(stem, "r.png"))
        negatives = sibling(stem, "cneg.txt")
        return GraspSample(
            rgb=rgb,
            depth=read_pcd_depth(sibling(stem, ".txt"), rgb.shape[:2]),
            rectangles=read_cornell_rectangles(sibling(stem, "cpos.txt")),
            negatives=read_cornell_rectangles(negatives) if negatives.is_file() else empty_rectangles(),
            object_id=self._object_ids[index],
            image_id=self._image_ids[index],
        )

"""Common types and file-reading helpers for the grasp datasets.

Every loader yields a :class:`GraspSample`: an RGB image, a depth image in metres and grasp
rectangles as corners. The corner convention is shared by the whole package (see ``grasp.py``):
a rectangle is a ``(4, 2)`` float array of ``(x, y)`` pixel coordinates (x = column, y = row,
pixel centres at integers); the edge p0→p1 runs along the grasp axis (its length is the gripper
opening width) and the edge p1→p2 along the jaw. Loaders only produce corners; angles and widths
are derived in ``grasp.py``.
"""

from __future__ import annotations

import abc
import dataclasses
import io
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np
import torch.utils.data
from tqdm import tqdm

T = TypeVar("T")

#: Indexing at least this many samples shows a progress bar.
PROGRESS_THRESHOLD = 1000


class DatasetError(Exception):
    """Base class of the dataset errors raised by this package."""


class EmptyDatasetError(DatasetError):
    """The dataset root exists but holds no sample of the expected layout."""


class MalformedFileError(DatasetError, ValueError):
    """A dataset file does not follow its format; names the file, the line and the mismatch."""

    def __init__(self, path: Path | str, line: int | None, expected: str, got: str):
        self.path, self.line, self.expected, self.got = Path(path), line, expected, got
        where = f"{self.path}:{line}" if line is not None else str(self.path)
        super().__init__(f"{where}: expected {expected}, got {got}")


def empty_rectangles() -> np.ndarray:
    """An empty ``(0, 4, 2)`` rectangle array."""
    return np.zeros((0, 4, 2), dtype=np.float64)


@dataclasses.dataclass
class GraspSample:
    """One labelled RGB-D image.

    ``rgb`` is HxWx3 uint8, ``depth`` HxW float32 in metres with NaN where invalid,
    ``rectangles`` (N, 4, 2) float64 positive grasps, ``negatives`` (M, 4, 2) float64 labelled
    bad grasps (only Cornell has them), ``object_id`` groups images of one object (or scene) for
    object-wise splits, ``image_id`` names the image within its dataset.
    """

    rgb: np.ndarray
    depth: np.ndarray
    rectangles: np.ndarray
    object_id: str
    image_id: str
    negatives: np.ndarray = dataclasses.field(default_factory=empty_rectangles)

    def __post_init__(self):
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be HxWx3 uint8, got {self.rgb.shape} {self.rgb.dtype}")
        if self.depth.shape != self.rgb.shape[:2] or self.depth.dtype != np.float32:
            raise ValueError(
                f"depth must be float32 of shape {self.rgb.shape[:2]}, "
                f"got {self.depth.shape} {self.depth.dtype}"
            )
        for name in ("rectangles", "negatives"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.ndim != 3 or value.shape[1:] != (4, 2):
                raise ValueError(f"{name} must have shape (N, 4, 2), got {value.shape}")
            setattr(self, name, value)

    @property
    def shape(self) -> tuple[int, int]:
        """Image height and width."""
        return self.depth.shape


class GraspDataset(torch.utils.data.Dataset, abc.ABC):
    """A list of grasp samples loaded lazily, with the image and object id of each known up front.

    Subclasses index their files in ``__init__`` (paths only, no image is read), fill
    ``self._image_ids`` and ``self._object_ids`` and implement :meth:`load`. Indexing accepts
    negative indices like a list.
    """

    _image_ids: list[str]
    _object_ids: list[str]

    @abc.abstractmethod
    def load(self, index: int) -> GraspSample:
        """Read sample ``index`` (0 <= index < len) from disk."""

    def __len__(self) -> int:
        return len(self._image_ids)

    def __getitem__(self, index: int) -> GraspSample:
        n = len(self)
        if not -n <= index < n:
            raise IndexError(f"index {index} out of range for {type(self).__name__} of length {n}")
        return self.load(index % n)

    def __iter__(self) -> Iterator[GraspSample]:
        return (self.load(i) for i in range(len(self)))

    @property
    def image_ids(self) -> list[str]:
        """Id of each sample within the dataset."""
        return list(self._image_ids)

    @property
    def object_ids(self) -> list[str]:
        """Object (or scene) id of each sample, for object-wise splits."""
        return list(self._object_ids)


# --- checks shared by the loaders -----------------------------------------------------------


def require_dir(root: Path | str, what: str) -> Path:
    """Return ``root`` as a Path, or raise FileNotFoundError naming the dataset."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{what} root {root} does not exist or is not a directory")
    return root


def require_file(path: Path, what: str) -> Path:
    """Return ``path``, or raise FileNotFoundError saying which companion file is missing."""
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} is missing")
    return path


def require_nonempty(items: Sequence[T], root: Path, layout: str) -> Sequence[T]:
    """Raise EmptyDatasetError when indexing found nothing, describing the layout searched."""
    if not items:
        raise EmptyDatasetError(f"no samples found under {root}: expected {layout}")
    return items


def progress(items: Iterable[T], total: int, desc: str) -> Iterable[T]:
    """Wrap ``items`` in a tqdm bar when there are many of them."""
    return tqdm(items, total=total, desc=desc, disable=total < PROGRESS_THRESHOLD, leave=False)


# --- readers and writers shared by the loaders ----------------------------------------------


def read_rgb(path: Path) -> np.ndarray:
    """Read a colour image file as HxWx3 uint8 RGB (grey images are expanded, alpha dropped)."""
    image = cv2.imread(str(require_file(path, "image")), cv2.IMREAD_COLOR)
    if image is None:
        raise MalformedFileError(path, None, "a readable image", "a file OpenCV cannot decode")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    """Write an HxWx3 uint8 RGB image losslessly (the format follows the suffix, e.g. PNG)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be HxWx3 uint8, got {rgb.shape} {rgb.dtype}")
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write image {path}")


def read_uint16_png(path: Path) -> np.ndarray:
    """Read a single-channel 16-bit PNG (e.g. depth in millimetres) unchanged."""
    image = cv2.imread(str(require_file(path, "depth image")), cv2.IMREAD_UNCHANGED)
    if image is None or image.ndim != 2 or image.dtype != np.uint16:
        got = "an undecodable file" if image is None else f"{image.dtype} of shape {image.shape}"
        raise MalformedFileError(path, None, "a single-channel uint16 PNG", got)
    return image


def clean_depth(depth: np.ndarray) -> np.ndarray:
    """Depth as float32 metres with NaN wherever the value is not finite or not positive."""
    depth = np.asarray(depth, dtype=np.float32).copy()
    with np.errstate(invalid="ignore"):
        depth[~(depth > 0)] = np.nan  # NaN compares False, so it stays NaN
    return depth


def numbered_lines(text: str, first: int = 1) -> list[tuple[int, str]]:
    """Non-blank lines of ``text``, whitespace stripped, numbered from ``first``."""
    return [(number, line.strip()) for number, line in enumerate(text.splitlines(), first) if line.strip()]


def read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-blank lines of a text file with their 1-based line numbers, whitespace stripped."""
    return numbered_lines(require_file(path, "text file").read_text(encoding="utf-8", errors="replace"))


def parse_floats(path: Path, line: int, text: str, count: int, sep: str | None = None) -> list[float]:
    """Parse exactly ``count`` numbers from one line, else raise MalformedFileError."""
    fields = text.split(sep)
    try:
        if len(fields) != count:
            raise ValueError
        return [float(field) for field in fields]
    except ValueError:
        separator = "whitespace" if sep is None else repr(sep)
        raise MalformedFileError(
            path, line, f"{count} numbers separated by {separator}", repr(text)
        ) from None


def parse_table(path: Path, text: str, first: int, columns: int) -> np.ndarray:
    """Parse whitespace-separated rows (``text`` starts at line ``first`` of ``path``) into a
    (rows, columns) float64 array; blank lines are skipped.

    Fast path for large files (numpy's C parser); when it refuses, the lines are parsed one by one
    so that an error names the first bad line of the file.
    """
    if not text.strip():
        return np.zeros((0, columns), dtype=np.float64)
    try:
        table = np.loadtxt(io.StringIO(text), dtype=np.float64, comments=None, ndmin=2)
        if table.shape[1] == columns:
            return table
    except ValueError:
        pass
    rows = [parse_floats(path, number, line, columns) for number, line in numbered_lines(text, first)]
    return np.array(rows, dtype=np.float64)


def rectangles_from_grasps(
    centres: np.ndarray, directions: np.ndarray, widths: np.ndarray, jaws: np.ndarray
) -> np.ndarray:
    """Corners (N, 4, 2) from centres (N, 2), unit grasp-axis directions (N, 2), opening widths
    (N,) and jaw sizes (N,).

    With the half axis ``a = d * width / 2`` and the half jaw ``n = (-d_y, d_x) * jaw / 2`` (the
    direction d turned by +90° in (x, y)): p0 = c - a - n, p1 = c + a - n, p2 = c + a + n,
    p3 = c - a + n, so p0→p1 runs along the axis and p1→p2 along the jaw.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    widths = np.asarray(widths, dtype=np.float64).reshape(-1, 1)
    jaws = np.asarray(jaws, dtype=np.float64).reshape(-1, 1)
    axes = directions * widths / 2
    normals = np.stack([-directions[:, 1], directions[:, 0]], axis=1) * jaws / 2
    return np.stack(
        [centres - axes - normals, centres + axes - normals,
         centres + axes + normals, centres - axes + normals],
        axis=1,
    )


def sibling(prefix: Path, suffix: str) -> Path:
    """The file named ``prefix.name + suffix`` beside ``prefix`` (``pcd0100`` -> ``pcd0100r.png``)."""
    return prefix.with_name(prefix.name + suffix)


def finite_rectangles(rectangles: np.ndarray) -> np.ndarray:
    """Keep the rectangles whose eight coordinates are all finite."""
    rectangles = np.asarray(rectangles, dtype=np.float64).reshape(-1, 4, 2)
    return rectangles[np.isfinite(rectangles).all(axis=(1, 2))]

"""Writers of tiny dataset files in the exact on-disk formats (test fixtures only).

Tests get them through the ``fmt`` fixture rather than by importing this module, so that the
name ``conftest`` never clashes with other test folders.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

CORNELL_SHAPE = (480, 640)
GRASPNET_SHAPE = (720, 1280)


def write_png(path: Path, rgb: np.ndarray) -> None:
    """RGB uint8 image -> PNG file (OpenCV stores BGR)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def random_rgb(shape: tuple[int, int], seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=(*shape, 3), dtype=np.uint8)


def pcd_text(points: np.ndarray, header_points: int | None = None) -> str:
    """Cornell's PCD v0.7 ASCII header and one ``x y z rgb index`` line per row (x, y, z, index)."""
    n = len(points) if header_points is None else header_points
    header = (
        "# .PCD v.7 - Point Cloud Data file format\n"
        "FIELDS x y z rgb index\n"
        "SIZE 4 4 4 4 4\n"
        "TYPE F F F F U\n"
        "COUNT 1 1 1 1 1\n"
        f"WIDTH {n}\n"
        "HEIGHT 1\n"
        f"POINTS {n}\n"
        "DATA ascii\n"
    )
    rows = "".join(f"{x:.4f} {y:.4f} {z:.4f} 4.2108e+06 {int(i)}\n" for x, y, z, i in points)
    return header + rows


def rectangles_text(rectangles: np.ndarray) -> str:
    """Cornell cpos / cneg text: four ``x y`` lines per rectangle (NaN written as Cornell does)."""
    return "".join(f"{x} {y}\n".replace("nan", "NaN") for x, y in np.asarray(rectangles).reshape(-1, 2))


def write_cornell_image(
    folder: Path,
    number: int,
    points: np.ndarray,
    positives: np.ndarray,
    negatives: np.ndarray | None = None,
    seed: int = 0,
) -> Path:
    """One Cornell image (pcdNNNN*) in ``folder``; returns the stem path."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"pcd{number:04d}"
    write_png(stem.with_name(stem.name + "r.png"), random_rgb(CORNELL_SHAPE, seed))
    stem.with_name(stem.name + ".txt").write_text(pcd_text(points))
    stem.with_name(stem.name + "cpos.txt").write_text(rectangles_text(positives))
    if negatives is not None:
        stem.with_name(stem.name + "cneg.txt").write_text(rectangles_text(negatives))
    return stem


def write_graspnet_view(
    root: Path, scene: int, camera: str, view: int, rgb: np.ndarray, depth_mm: np.ndarray, labels: np.ndarray
) -> Path:
    """One GraspNet view: rgb/NNNN.png, depth/NNNN.png (uint16 mm) and rect/NNNN.npy (float32)."""
    camera_dir = root / "scenes" / f"scene_{scene:04d}" / camera
    for sub in ("rgb", "depth", "rect"):
        (camera_dir / sub).mkdir(parents=True, exist_ok=True)
    write_png(camera_dir / "rgb" / f"{view:04d}.png", rgb)
    assert cv2.imwrite(str(camera_dir / "depth" / f"{view:04d}.png"), depth_mm.astype(np.uint16))
    np.save(camera_dir / "rect" / f"{view:04d}.npy", np.asarray(labels, dtype=np.float32).reshape(-1, 7))
    return camera_dir


@pytest.fixture
def fmt():
    """This module's writers and constants."""
    return sys.modules[__name__]

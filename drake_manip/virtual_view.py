"""An RGB-D image seen again from a virtual pinhole camera, in plain numpy.

GR-ConvNet's shipped weights were trained on the grasping cell's camera, straight above the
table at TOP_DOWN_HEIGHT. A camera elsewhere (the Baxter bench's, over the shoulder, 0.9-1.4 m
from the table at a slant) shows the objects smaller and foreshortened, and the network finds
no grasp on the far side. Re-rendering its points from a virtual camera straight above the
workspace gives the network the view it knows; its grasps map back through the virtual camera.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from drake_manip.camera import back_project, project, transform_points

#: Height (m) of the virtual top-down camera above the table: the grasping cell's camera, whose
#: images the shipped GR-ConvNet weights were trained on.
TOP_DOWN_HEIGHT = 0.75
#: Rounds of gap filling (a pixel no point lands on takes the mean of its filled neighbours):
#: two close gaps up to 4 pixels wide. The Baxter camera's samples at the far corner of its
#: workspace (1.4 m away, seen at 39 degrees to the table) land about 3 virtual pixels apart.
FILL_ROUNDS = 2


@dataclasses.dataclass(frozen=True)
class VirtualCamera:
    """A pinhole camera (intrinsics K, pose X_WV, image `shape` (height, width)) that re-renders
    what a real camera saw. `unseen_depth` (m) goes where no point landed, e.g. the table's depth
    for a camera looking straight down at it; None leaves those pixels NaN."""

    K: np.ndarray
    X_WV: np.ndarray
    shape: tuple[int, int]
    unseen_depth: float | None = None

    def render(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, X_WC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The colour (H×W×3 uint8) and z-depth (H×W float32) images this camera would take of the
        points that (rgb, depth) show from the camera (K, X_WC). The nearest point wins each pixel
        and gaps between samples are filled over FILL_ROUNDS; what the real camera could not see
        (behind objects) gets `unseen_depth` and the median colour of what it saw."""
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"colour image {rgb.shape[:2]} and depth image {depth.shape} differ in size")
        height, width = self.shape
        p_W = transform_points(np.asarray(X_WC, dtype=float), back_project(depth, K)).reshape(-1, 3)
        p_V = transform_points(np.linalg.inv(np.asarray(self.X_WV, dtype=float)), p_W)
        colour = rgb[..., :3].reshape(-1, 3)
        z = p_V[:, 2]
        u, v = np.rint(project(p_V, self.K)).T  # NaN for invalid depth and points behind the camera
        with np.errstate(invalid="ignore"):
            seen = (u >= 0) & (u < width) & (v >= 0) & (v < height)
        pixel = v[seen].astype(np.int64) * width + u[seen].astype(np.int64)
        z, colour = z[seen], colour[seen]
        order = np.lexsort((z, pixel))  # by pixel, nearest first: a deterministic z-buffer
        nearest = order[np.unique(pixel[order], return_index=True)[1]]
        depth_V = np.full(height * width, np.nan, dtype=np.float32)
        rgb_V = np.zeros((height * width, 3), dtype=np.float32)
        depth_V[pixel[nearest]] = z[nearest]
        rgb_V[pixel[nearest]] = colour[nearest]
        depth_V, rgb_V = _fill_gaps(depth_V.reshape(height, width), rgb_V.reshape(height, width, 3))
        if self.unseen_depth is not None and len(nearest):
            unseen = np.isnan(depth_V)
            depth_V[unseen] = self.unseen_depth
            rgb_V[unseen] = np.median(colour[nearest], axis=0)
        return np.clip(np.rint(rgb_V), 0, 255).astype(np.uint8), depth_V


def _fill_gaps(depth: np.ndarray, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give each empty pixel next to filled ones the mean of those (depth and colour), FILL_ROUNDS
    times: closes the sampling gaps without growing a surface over its own seen pixels."""
    for _ in range(FILL_ROUNDS):
        empty = np.isnan(depth)
        if not empty.any():
            break
        weight = (~empty).astype(np.float32)
        count = cv2.boxFilter(weight, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        total = cv2.boxFilter(np.where(empty, 0.0, depth).astype(np.float32), -1, (3, 3), normalize=False,
                              borderType=cv2.BORDER_CONSTANT)
        colour = cv2.boxFilter(rgb * weight[..., None], -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        fill = empty & (count > 0)
        depth = np.where(fill, total / np.maximum(count, 1), depth).astype(np.float32)
        rgb = np.where(fill[..., None], colour / np.maximum(count, 1)[..., None], rgb)
    return depth, rgb

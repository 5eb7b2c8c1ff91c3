"""Grasp types, grasp rectangles, the rectangle metric and image <-> robot frame conversions.

Pure numpy (plus scikit-image for polygon filling); nothing here depends on Drake.

Conventions (shared by datasets, the network targets, inference and the robot side):

- Pixels: ``u`` is the column, ``v`` the row, pixel centres at integer coordinates. Rectangle
  corners are ``(x, y) = (column, row)``.
- Image angle ``Θ_i``: direction of the grasp axis (the line joining the two fingers, i.e. the
  opening direction) measured from the image +u axis, positive counter-clockwise *as seen on the
  screen* (towards -v, "up"). The axis direction in pixel coordinates is ``(cos Θ, -sin Θ)``.
  A parallel-jaw grasp is symmetric under a half turn, so angles live in [-π/2, π/2].
- Rectangle corners (as in the Cornell files): an array (4, 2) of corners in order; the first edge
  ``p0 -> p1`` runs along the grasp axis, so its length is the opening ``width``; the second edge
  ``p1 -> p2`` runs along the jaw, its length is the jaw ``length``.
- Camera frame C (Drake's RgbdSensor): +x right, +y down, +z forward; depth is the z coordinate.
- Robot yaw ``Θ_r``: direction of the grasp axis in the horizontal plane of the robot/world frame
  (z up), measured from +x towards +y, wrapped to [-π/2, π/2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import skimage.draw

#: Opening width (pixels) that maps to 1.0 in the normalised width map (public GR-ConvNet value).
WIDTH_SCALE = 150.0
#: IoU thresholds of the rectangle metric reported in the dissertation (table 5.4).
IOU_THRESHOLDS = (0.25, 0.30, 0.35, 0.40)
#: Jaw length / opening width used for predicted grasps that carry no jaw size (public code).
DEFAULT_JAW_RATIO = 0.5


def wrap_angle(angle):
    """Wrap an angle (or array of angles) in radians to [-π/2, π/2): grasps repeat every π."""
    return (np.asarray(angle, dtype=float) + np.pi / 2) % np.pi - np.pi / 2


def angle_difference(a, b):
    """Smallest difference in [0, π/2] between two grasp angles, compared modulo π (180°)."""
    return np.abs(wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)))


def _require_finite(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


@dataclass(frozen=True, kw_only=True)
class ImageGrasp:
    """A grasp in the image frame, ``G_i = (u, v, d, Θ_i, W_i, Q)``.

    ``u``/``v`` are column/row pixels, ``depth`` the camera z in metres (None if unknown), ``angle``
    the image angle Θ_i in [-π/2, π/2], ``width`` the opening in pixels, ``length`` the jaw size in
    pixels if known.
    """

    u: float
    v: float
    depth: float | None = None
    angle: float
    width: float
    quality: float = 1.0
    length: float | None = None

    def __post_init__(self):
        _require_finite("u", self.u)
        _require_finite("v", self.v)
        angle = _require_finite("angle", self.angle)
        if abs(angle) > np.pi / 2 + 1e-9:
            raise ValueError(f"angle must be in [-pi/2, pi/2], got {angle}")
        if _require_finite("width", self.width) < 0:
            raise ValueError(f"width must be >= 0 pixels, got {self.width}")
        if self.depth is not None and not _require_finite("depth", self.depth) > 0:
            raise ValueError(f"depth must be > 0 metres or None, got {self.depth}")
        if self.length is not None and _require_finite("length", self.length) < 0:
            raise ValueError(f"length must be >= 0 pixels or None, got {self.length}")

    def rectangle(self) -> GraspRectangle:
        """The grasp as a rectangle; without a known jaw length it uses width·DEFAULT_JAW_RATIO."""
        length = self.width * DEFAULT_JAW_RATIO if self.length is None else self.length
        return GraspRectangle.from_grasp((self.u, self.v), self.angle, self.width, length)


@dataclass(frozen=True, eq=False)
class RobotGrasp:
    """A grasp in the robot frame R, ``G_r = (P, Θ_r, W_r, Q)``.

    ``p_RG`` is the tool-centre position (x, y, z) in metres, ``yaw`` the grasp-axis direction Θ_r
    about the frame's z axis, ``width`` the opening W_r in metres, ``quality`` Q.
    """

    p_RG: np.ndarray
    yaw: float
    width: float
    quality: float = 1.0

    def __post_init__(self):
        p = np.array(self.p_RG, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"p_RG must be 3 finite numbers, got {self.p_RG!r}")
        p.setflags(write=False)
        object.__setattr__(self, "p_RG", p)
        _require_finite("yaw", self.yaw)
        if _require_finite("width", self.width) < 0:
            raise ValueError(f"width must be >= 0 metres, got {self.width}")


def _signed_area(polygon: np.ndarray) -> float:
    """Shoelace area of a polygon (N, 2); positive for one winding, negative for the other."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass(frozen=True, eq=False)
class GraspRectangle:
    """A grasp rectangle: corners (4, 2) in (x = column, y = row) order as in the module docstring."""

    corners: np.ndarray

    def __post_init__(self):
        corners = np.array(self.corners, dtype=float)
        if corners.shape != (4, 2):
            raise ValueError(f"rectangle corners must have shape (4, 2), got {corners.shape}")
        if not np.all(np.isfinite(corners)):
            raise ValueError(f"rectangle corners must be finite, got {corners.tolist()}")
        corners.setflags(write=False)
        object.__setattr__(self, "corners", corners)

    @classmethod
    def from_grasp(cls, center, angle: float, width: float, length: float) -> GraspRectangle:
        """Rectangle centred on ``center`` (x, y) with the grasp axis at ``angle``, opening
        ``width`` along the axis and jaw ``length`` across it."""
        cx, cy = center
        axis = np.array([np.cos(angle), -np.sin(angle)]) * (width / 2)
        jaw = np.array([np.sin(angle), np.cos(angle)]) * (length / 2)
        c = np.array([cx, cy], dtype=float)
        return cls(np.stack([c - axis - jaw, c + axis - jaw, c + axis + jaw, c - axis + jaw]))

    @property
    def center(self) -> np.ndarray:
        """Mean of the corners, (x, y)."""
        return self.corners.mean(axis=0)

    @property
    def angle(self) -> float:
        """Image angle of the first edge (the grasp axis), wrapped to [-π/2, π/2)."""
        dx, dy = self.corners[1] - self.corners[0]
        return float(wrap_angle(np.arctan2(-dy, dx)))

    @property
    def width(self) -> float:
        """Opening width in pixels: length of the first edge (distance between the jaw sides)."""
        return float(np.linalg.norm(self.corners[1] - self.corners[0]))

    @property
    def length(self) -> float:
        """Jaw size in pixels: length of the second edge."""
        return float(np.linalg.norm(self.corners[2] - self.corners[1]))

    @property
    def polygon(self) -> np.ndarray:
        """Corners reordered, if needed, to a positive shoelace area (the winding clipping needs)."""
        return self.corners if _signed_area(self.corners) >= 0 else self.corners[::-1]

    def middle_third(self) -> GraspRectangle:
        """The middle third of the rectangle along its grasp axis (full jaw length kept)."""
        p0, p1, p2, p3 = self.corners
        return GraspRectangle(
            np.stack(
                [p0 + (p1 - p0) / 3, p0 + 2 * (p1 - p0) / 3, p3 + 2 * (p2 - p3) / 3, p3 + (p2 - p3) / 3]
            )
        )


def label_maps(
    rectangles: Sequence[GraspRectangle], shape: tuple[int, int], width_scale: float = WIDTH_SCALE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training maps (q, angle, width), float32 of ``shape`` (rows, cols), from labelled rectangles.

    The middle third of each rectangle along its grasp axis gets Q = 1, the rectangle's angle and its
    opening width divided by ``width_scale`` (clipped to [0, 1]); everything else is 0. Where
    rectangles overlap the narrowest opening wins (ties: the later one), so a pixel with grasps
    across both sides of a box learns the one across the short side, not whichever came last:
    the angle map regresses one angle per pixel, and a mix of crossed targets averages to none.
    """
    if width_scale <= 0:
        raise ValueError(f"width_scale must be > 0, got {width_scale}")
    q = np.zeros(shape, dtype=np.float32)
    angle = np.zeros(shape, dtype=np.float32)
    width = np.zeros(shape, dtype=np.float32)
    for rect in sorted(rectangles, key=lambda r: -r.width):  # stable: equal widths keep their order
        inner = rect.middle_third().corners
        rows, cols = skimage.draw.polygon(inner[:, 1], inner[:, 0], shape)
        q[rows, cols] = 1.0
        angle[rows, cols] = rect.angle
        width[rows, cols] = min(rect.width, width_scale) / width_scale
    return q, angle, width


def _clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman: the part of polygon ``subject`` inside convex ``clip`` (positive winding)."""
    output = subject
    for a, b in zip(clip, np.roll(clip, -1, axis=0)):
        if len(output) == 0:
            break
        edge = b - a
        side = edge[0] * (output[:, 1] - a[1]) - edge[1] * (output[:, 0] - a[0])
        kept = []
        for i in range(len(output)):
            j = i - 1  # previous vertex; wraps to the last one for i = 0
            if (side[i] >= 0) != (side[j] >= 0):
                t = side[j] / (side[j] - side[i])
                kept.append(output[j] + t * (output[i] - output[j]))
            if side[i] >= 0:
                kept.append(output[i])
        output = np.array(kept).reshape(-1, 2)
    return output


def iou(rect_a: GraspRectangle, rect_b: GraspRectangle) -> float:
    """Exact intersection over union (Jaccard index) of two convex grasp rectangles."""
    poly_a, poly_b = rect_a.polygon, rect_b.polygon
    area_a, area_b = _signed_area(poly_a), _signed_area(poly_b)
    if area_a <= 0 or area_b <= 0:
        return 0.0
    overlap = _clip_convex(poly_a, poly_b)
    inter = abs(_signed_area(overlap)) if len(overlap) >= 3 else 0.0
    return inter / (area_a + area_b - inter)


def rectangle_metric(
    pred: GraspRectangle,
    truths: Sequence[GraspRectangle],
    iou_threshold: float = 0.25,
    angle_threshold: float = np.deg2rad(30),
) -> bool:
    """True if ``pred`` is within ``angle_threshold`` (modulo 180°) of some ground-truth rectangle
    and their IoU exceeds ``iou_threshold`` (the Cornell/Jacquard rectangle metric)."""
    return any(
        angle_difference(pred.angle, truth.angle) < angle_threshold and iou(pred, truth) > iou_threshold
        for truth in truths
    )


def _pose_matrix(X_WC) -> np.ndarray:
    """Camera pose as a validated 4×4 homogeneous matrix (accepts a RigidTransform-like object)."""
    X = np.asarray(X_WC.GetAsMatrix4() if hasattr(X_WC, "GetAsMatrix4") else X_WC, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"X_WC must be a 4x4 homogeneous transform, got shape {X.shape}")
    R = X[:3, :3]
    if not np.allclose(X[3], [0, 0, 0, 1]) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        raise ValueError(f"X_WC must be a rigid transform (orthonormal rotation, last row 0 0 0 1), got\n{X}")
    return X


def _intrinsics(K) -> np.ndarray:
    """Validated pinhole intrinsic matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]."""
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 intrinsic matrix, got shape {K.shape}")
    if not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got\n{K}")
    return K


def _horizontal_jacobian(K: np.ndarray, R_CW: np.ndarray, p_C: np.ndarray) -> np.ndarray:
    """2×2 derivative of the pixel of a point at ``p_C`` with respect to moving it along the world
    x and y axes (the horizontal plane through the grasp)."""
    h = K @ p_C
    pixel = h[:2] / h[2]
    d_pixel_d_pC = (K[:2] - np.outer(pixel, K[2])) / h[2]
    J = d_pixel_d_pC @ R_CW[:, :2]
    if np.linalg.cond(J) > 1e8:
        raise ValueError("the camera sees the horizontal plane through the grasp edge-on; yaw is undefined")
    return J


def image_to_robot(g: ImageGrasp, K: np.ndarray, X_WC) -> RobotGrasp:
    """Map an image grasp to the frame X_WC is expressed in (world = robot base in our cells).

    The pixel is back-projected with its depth (pinhole, camera frame C of Drake's RgbdSensor) and
    moved by X_WC. The grasp axis is mapped through the local projection of the world horizontal
    plane at the grasp point (the limit of projecting two points along the axis): its direction
    gives the yaw, its length the opening in metres (width·depth/fx for a top-down camera). This
    is the exact inverse of :func:`robot_to_image`.
    """
    if g.depth is None:
        raise ValueError("image_to_robot needs the grasp depth; got ImageGrasp.depth=None")
    K, X = _intrinsics(K), _pose_matrix(X_WC)
    R_WC = X[:3, :3]
    p_C = g.depth * np.linalg.solve(K, [g.u, g.v, 1.0])
    axis_pixels = g.width * np.array([np.cos(g.angle), -np.sin(g.angle)])
    axis_W = np.linalg.solve(_horizontal_jacobian(K, R_WC.T, p_C), axis_pixels)
    return RobotGrasp(
        p_RG=R_WC @ p_C + X[:3, 3],
        yaw=float(wrap_angle(np.arctan2(axis_W[1], axis_W[0]))),
        width=float(np.linalg.norm(axis_W)),
        quality=g.quality,
    )


def robot_to_image(g: RobotGrasp, K: np.ndarray, X_WC) -> ImageGrasp:
    """Project a robot-frame grasp into the image of the camera at X_WC (inverse of image_to_robot)."""
    K, X = _intrinsics(K), _pose_matrix(X_WC)
    R_CW = X[:3, :3].T
    p_C = R_CW @ (g.p_RG - X[:3, 3])
    if p_C[2] <= 0:
        raise ValueError(f"grasp is behind the camera: camera-frame z = {p_C[2]:.4f} m, expected > 0")
    h = K @ p_C
    axis_W = g.width * np.array([np.cos(g.yaw), np.sin(g.yaw)])
    du, dv = _horizontal_jacobian(K, R_CW, p_C) @ axis_W
    return ImageGrasp(
        u=float(h[0] / h[2]),
        v=float(h[1] / h[2]),
        depth=float(p_C[2]),
        angle=float(wrap_angle(np.arctan2(-dv, du))),
        width=float(np.hypot(du, dv)),
        quality=g.quality,
    )

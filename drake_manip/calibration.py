"""Hand-eye calibration math (dissertation, section 5.6.3): find a checkerboard's corners in an image, read their
camera-frame points from the depth image, and fit the camera pose X_WC (and a depth scale) that
maps them onto the corners' world positions, known from forward kinematics.

Frames: W world; C camera (Drake's: +z out of the lens, +x right, +y down in the image); B board
(centre of the printed face, x_B along a row of inner corners, y_B along a column, z_B out of the
face). Two estimators, both free of any prior camera pose: `fit_pose` (Kabsch's SVD with
Umeyama's scale, on depth points) and `refine_pnp` (reprojection error of the pixels, started
from the first); `calibrate_camera` chains them.
"""

from __future__ import annotations

import dataclasses as dc

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_manip.camera import back_project, project


@dc.dataclass(frozen=True)
class Checkerboard:
    """A printed checkerboard: `rows` × `cols` inner corners `square` m apart inside a white
    `margin` (in squares), which findChessboardCorners needs around the pattern.

    Squares (a, b), counted from the pattern's −x_B/−y_B corner, are black where a + b is even,
    so the square between inner corners (0, 0) and (1, 1) is black. rows + cols must be odd: then a
    half-turned board shows that square white, which tells the two readings apart.
    """

    rows: int = 6
    cols: int = 7
    square: float = 0.015
    margin: int = 1

    def __post_init__(self) -> None:
        if min(self.rows, self.cols) < 2 or (self.rows + self.cols) % 2 == 0:
            raise ValueError(f"checkerboard needs >= 2 inner corners each way and rows + cols odd, "
                             f"got {self.rows} x {self.cols}")
        if not self.square > 0 or self.margin < 1:
            raise ValueError(f"checkerboard square must be > 0 and margin >= 1, got {self.square}, "
                             f"{self.margin}")

    @property
    def size(self) -> tuple[float, float]:
        """Width (along x_B) and height (along y_B) of the printed face, margin included."""
        return ((self.cols + 1 + 2 * self.margin) * self.square,
                (self.rows + 1 + 2 * self.margin) * self.square)

    def corners_B(self) -> np.ndarray:
        """p_BQ of the inner corners (rows·cols × 3), row-major: corner (r, c) is row r·cols + c."""
        r, c = np.mgrid[: self.rows, : self.cols]
        x = (c.ravel() - (self.cols - 1) / 2) * self.square
        y = (r.ravel() - (self.rows - 1) / 2) * self.square
        return np.column_stack([x, y, np.zeros_like(x)])

    def is_dark(self, x_B: np.ndarray, y_B: np.ndarray) -> np.ndarray:
        """Whether the face is black at (x_B, y_B) (broadcast arrays)."""
        a = np.floor(np.asarray(x_B) / self.square + (self.cols + 1) / 2)
        b = np.floor(np.asarray(y_B) / self.square + (self.rows + 1) / 2)
        inside = (a >= 0) & (a <= self.cols) & (b >= 0) & (b <= self.rows)
        return inside & ((a + b) % 2 == 0)

    def texture(self, px_per_square: int = 32) -> np.ndarray:
        """The face as an RGB image, sampled at pixel centres: row 0 is the +y_B edge and column 0
        the −x_B edge (texture coordinates u along x_B, v along y_B, v = 0 at the image bottom)."""
        w, h = self.size
        nx, ny = round(w / self.square * px_per_square), round(h / self.square * px_per_square)
        x = (np.arange(nx) + 0.5) / nx * w - w / 2
        y = h / 2 - (np.arange(ny) + 0.5) / ny * h
        gray = np.where(self.is_dark(x[None, :], y[:, None]), 0, 255).astype(np.uint8)
        return np.repeat(gray[:, :, None], 3, axis=2)


def detect_corners(rgb: np.ndarray, board: Checkerboard, max_planar_px: float = 1.0) -> np.ndarray | None:
    """Sub-pixel image positions uv (N×2, ordered like `board.corners_B()`) of the board's inner
    corners in an RGB(A) image, or None when the whole pattern is not found or its corners stray
    more than `max_planar_px` from the best homography of the board plane (part of it hidden,
    corners caught on something else)."""
    gray = cv2.cvtColor(np.ascontiguousarray(rgb[:, :, :3]), cv2.COLOR_RGB2GRAY)
    found, corners = cv2.findChessboardCorners(
        gray, (board.cols, board.rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    grid = corners.reshape(board.rows, board.cols, 2)
    spacing = float(np.min(np.linalg.norm(np.diff(grid, axis=1), axis=-1)))
    half = int(np.clip(spacing / 3, 2, 10))  # search window well inside one square
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    corners = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    uv = _board_order(corners.reshape(board.rows, board.cols, 2), gray).reshape(-1, 2).astype(float)
    xy_B = board.corners_B()[:, :2]
    H, _ = cv2.findHomography(xy_B, uv)
    uv_plane = cv2.perspectiveTransform(xy_B.reshape(-1, 1, 2), H).reshape(-1, 2)
    return uv if np.max(np.linalg.norm(uv_plane - uv, axis=1)) <= max_planar_px else None


def _board_order(grid: np.ndarray, gray: np.ndarray) -> np.ndarray:
    """OpenCV's corner grid reordered so that grid[r, c] is board corner (r, c).

    OpenCV may start from any end of the pattern. The printed face looks at the camera, so
    x_B × y_B points at it, which in the image makes the turn from +c to +r
    counter-clockwise as displayed (v down); a mirrored grid is flipped along its rows. What is left is a half turn,
    which shows the first square white instead of black (see Checkerboard).
    """
    d_c = grid[:, -1].mean(axis=0) - grid[:, 0].mean(axis=0)
    d_r = grid[-1].mean(axis=0) - grid[0].mean(axis=0)
    if d_c[0] * d_r[1] - d_c[1] * d_r[0] > 0:
        grid = grid[:, ::-1]
    if _square_gray(gray, grid, 0, 0) > _square_gray(gray, grid, 0, 1):
        grid = grid[::-1, ::-1]
    return grid


def _square_gray(gray: np.ndarray, grid: np.ndarray, r: int, c: int) -> float:
    """Mean gray level of a 3×3 patch at the centre of the square between corners (r, c), (r+1, c+1)."""
    u, v = np.rint(grid[r : r + 2, c : c + 2].reshape(-1, 2).mean(axis=0)).astype(int)
    return float(gray[v - 1 : v + 2, u - 1 : u + 2].mean())


def points_at(depth: np.ndarray, uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points q_C (N×3) at sub-pixel positions uv, bilinearly interpolated from the
    back-projected depth image; NaN where a neighbouring pixel has no valid depth or uv is off
    the image."""
    p_C = np.asarray(back_project(depth, K), dtype=float)
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    height, width = depth.shape
    u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    inside = (u0 >= 0) & (v0 >= 0) & (u0 < width - 1) & (v0 < height - 1)
    u0, v0 = np.where(inside, u0, 0), np.where(inside, v0, 0)
    fu, fv = (uv[:, 0] - u0)[:, None], (uv[:, 1] - v0)[:, None]
    q_C = ((1 - fu) * (1 - fv) * p_C[v0, u0] + fu * (1 - fv) * p_C[v0, u0 + 1]
           + (1 - fu) * fv * p_C[v0 + 1, u0] + fu * fv * p_C[v0 + 1, u0 + 1])
    q_C[~inside] = np.nan
    return q_C


def _points(name: str, p: np.ndarray, n: int | None = None) -> np.ndarray:
    """p as a float N×3 array (N = n when given), or ValueError naming it."""
    p = np.asarray(p, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or (n is not None and len(p) != n):
        raise ValueError(f"{name} must be an Nx3 array{'' if n is None else f' with N={n}'}, got shape {p.shape}")
    return p


def fit_pose(p_W: np.ndarray, q_C: np.ndarray, *, scale: bool = True) -> tuple[RigidTransform, float]:
    """X_WC and depth scale s minimizing Σ|p_W − X_WC·(s q_C)|², in closed form: Kabsch's SVD for
    the rotation, Umeyama's formula for s (s = 1 with scale=False). Needs 3 non-collinear points."""
    p_W = _points("p_W", p_W)
    q_C = _points("q_C", q_C, len(p_W))
    error = ValueError(f"fit_pose needs at least 3 non-collinear points, got {len(p_W)}")
    if len(p_W) < 3:
        raise error
    mean_p, mean_q = p_W.mean(axis=0), q_C.mean(axis=0)
    P, Q = p_W - mean_p, q_C - mean_q
    U, S, Vt = np.linalg.svd(P.T @ Q)
    if not S[1] > 1e-9 * S[0]:
        raise error
    D = np.diag([1.0, 1.0, 1.0 if np.linalg.det(U @ Vt) >= 0 else -1.0])  # a rotation, not a mirror
    R = U @ D @ Vt
    s = float(np.sum(S * np.diag(D)) / np.sum(Q**2)) if scale else 1.0
    return RigidTransform(RotationMatrix(R), mean_p - s * R @ mean_q), s


def refine_pnp(p_W: np.ndarray, uv: np.ndarray, K: np.ndarray, X_WC_guess: RigidTransform) -> RigidTransform:
    """X_WC minimizing the reprojection error of world points p_W seen at pixels uv (cv2.solvePnP,
    Levenberg–Marquardt from the guess); it does not use depth."""
    p_W = _points("p_W", p_W)
    X_CW = X_WC_guess.inverse()
    rvec, _ = cv2.Rodrigues(X_CW.rotation().matrix())
    ok, rvec, tvec = cv2.solvePnP(p_W, np.asarray(uv, dtype=float).reshape(-1, 1, 2), np.asarray(K, float),
                                  None, rvec, X_CW.translation().reshape(3, 1).copy(),
                                  useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise RuntimeError("cv2.solvePnP failed to refine the camera pose")
    R_CW, _ = cv2.Rodrigues(rvec)
    return RigidTransform(RotationMatrix.ProjectToRotationMatrix(R_CW), tvec.ravel()).inverse()


def depth_scale(X_WC: RigidTransform, p_W: np.ndarray, q_C: np.ndarray) -> float:
    """The s minimizing Σ|X_CW·p_W − s q_C|² for a known camera pose: how much the depth image
    under-states distance (s > 1) or over-states it (s < 1)."""
    p_C = X_WC.inverse().multiply(_points("p_W", p_W).T).T
    q_C = _points("q_C", q_C, len(p_C))
    return float(np.sum(p_C * q_C) / np.sum(q_C**2))


def reprojection_rms(X_WC: RigidTransform, p_W: np.ndarray, uv: np.ndarray, K: np.ndarray) -> float:
    """RMS distance (pixels) between the projections of p_W from X_WC and the pixels uv."""
    uv_hat = project(X_WC.inverse().multiply(_points("p_W", p_W).T).T, K)
    return float(np.sqrt(np.mean(np.sum((uv_hat - uv) ** 2, axis=1))))


def pose_error(X_est: RigidTransform, X_true: RigidTransform) -> tuple[float, float]:
    """Translation error (m) and rotation error (rad, the angle of R_est·R_trueᵀ) of a pose."""
    translation = float(np.linalg.norm(X_est.translation() - X_true.translation()))
    rotation = X_est.rotation().multiply(X_true.rotation().inverse()).ToAngleAxis().angle()
    return translation, float(rotation)


@dc.dataclass(frozen=True)
class CameraFit:
    """A fitted camera: the result (PnP-refined pose, depth scale for it) and the closed-form
    Kabsch + scale fit it started from, with residuals of the result."""

    X_WC: RigidTransform
    depth_scale: float
    X_WC_kabsch: RigidTransform
    depth_scale_kabsch: float
    rms_px: float
    rms_depth_m: float


def calibrate_camera(p_W: np.ndarray, uv: np.ndarray, q_C: np.ndarray, K: np.ndarray) -> CameraFit:
    """Fit X_WC to board corners seen in any number of views (the camera is fixed, so all views'
    corners form one point set): Kabsch + scale on the depth points q_C, then PnP on the pixels uv
    from there, then the depth scale for the refined pose."""
    X_kabsch, s_kabsch = fit_pose(p_W, q_C)
    X_WC = refine_pnp(p_W, uv, K, X_kabsch)
    s = depth_scale(X_WC, p_W, q_C)
    residual = X_WC.inverse().multiply(np.asarray(p_W, float).T).T - s * np.asarray(q_C, float)
    return CameraFit(X_WC, s, X_kabsch, s_kabsch, reprojection_rms(X_WC, p_W, uv, K),
                     float(np.sqrt(np.mean(np.sum(residual**2, axis=1)))))

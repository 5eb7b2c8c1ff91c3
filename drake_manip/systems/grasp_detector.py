"""GR-ConvNet grasp detection as a LeafSystem: RGB-D images and camera pose in, robot-frame grasps out."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_manip.camera import table_mask
from drake_manip.grasp import RobotGrasp, image_to_robot
from drake_manip.models.inference import GraspDetector
from drake_manip.virtual_view import VirtualCamera


class GraspDetectorSystem(LeafSystem):
    """Runs GR-ConvNet on the camera's images and maps its grasps into the world frame (eq. 5.3).

    Inputs `color_image`, `depth_image`, `camera_pose` (X_WC). Outputs `grasp` (the best
    RobotGrasp) and `grasps` (up to `top_k` at local peaks of Q, best first). The grasp depth is
    the depth image's value at the grasp pixel, so p_WG lies on the surface seen there. The
    network runs in a cache entry that depends only on the inputs: when a grasp is asked for,
    once per new image, never on simulator steps alone. With `table` ((min xy, max xy), z) the
    network sees only the table and what stands on it (`camera.table_mask`): elsewhere the depth
    is inpainted and the colour is the median of the table's. With a `view` (VirtualCamera) it
    sees the images re-rendered from that camera, `crop` is a crop of those, and its grasps map
    back through it.
    """

    def __init__(self, detector: GraspDetector, K: np.ndarray, *, crop: tuple[int, int, int] | None = None,
                 top_k: int = 5, min_distance: int = 20, threshold: float = 0.2, table=None,
                 view: VirtualCamera | None = None):
        super().__init__()
        self._detector = detector
        self._table = table
        self._view = view
        self._K = np.asarray(K, dtype=float)
        self._crop = crop
        self._peaks = dict(max_grasps=top_k, min_distance=min_distance, threshold_abs=threshold)
        self._color = self.DeclareAbstractInputPort("color_image", Value[ImageRgba8U]())
        self._depth = self.DeclareAbstractInputPort("depth_image", Value[ImageDepth32F]())
        self._X_WC = self.DeclareAbstractInputPort("camera_pose", Value[RigidTransform]())
        self._grasps = self.DeclareCacheEntry(
            "robot-frame grasps, best first",
            ValueProducer(allocate=lambda: Value[object]([]), calc=self._calc_grasps),
            {port.ticket() for port in (self._color, self._depth, self._X_WC)},
        )
        self.DeclareAbstractOutputPort(
            "grasp", alloc=lambda: Value[object](None),
            calc=lambda context, output: output.set_value(self._grasps.Eval(context)[0]),
            prerequisites_of_calc={self._grasps.ticket()})
        self.DeclareAbstractOutputPort(
            "grasps", alloc=lambda: Value[object]([]),
            calc=lambda context, output: output.set_value(self._grasps.Eval(context)),
            prerequisites_of_calc={self._grasps.ticket()})

    def _calc_grasps(self, context, value) -> None:
        rgb = np.ascontiguousarray(self._color.Eval(context).data[:, :, :3])
        depth = self._depth.Eval(context).data[:, :, 0].astype(np.float32)
        depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
        X_WC = self._X_WC.Eval(context)
        if self._table is not None:
            (lo, hi), z_table = self._table
            keep = table_mask(depth, self._K, X_WC.GetAsMatrix4(), lo, hi, z_table)
            depth = np.where(keep, depth, np.nan)
            rgb = np.where(keep[..., None], rgb, np.median(rgb[keep], axis=0).astype(np.uint8))
        K = self._K
        if self._view is not None:
            rgb, depth = self._view.render(rgb, depth, K, X_WC.GetAsMatrix4())
            K, X_WC = self._view.K, RigidTransform(self._view.X_WV)
        prediction = self._detector.predict(rgb, depth, self._crop)
        image_grasps = [prediction.best_grasp()] + prediction.grasps(**self._peaks)
        grasps: list[RobotGrasp] = []
        for g in image_grasps:
            if g.depth is None or not np.isfinite(g.depth):
                continue
            robot = image_to_robot(g, K, X_WC)
            if not any(np.linalg.norm(robot.p_RG - other.p_RG) < 1e-6 for other in grasps):
                grasps.append(robot)
        if not grasps:
            raise ValueError("grasp detector: no grasp with a valid depth in the crop")
        value.set_value(grasps)

"""Drake system that turns an RGB-D frame into top-down colour and height maps of the workspace."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_manip.camera import Intrinsics, Workspace, heightmap


class HeightmapSystem(LeafSystem):
    """Colour and height maps of a `Workspace` built from one camera's images (see `camera.heightmap`).

    Input ports:
      - ``color_image``: ``ImageRgba8U`` (alpha is ignored).
      - ``depth_image``: ``ImageDepth32F``, z-depth in metres (RgbdSensor's ``depth_image_32f``).
      - ``X_WC``: ``RigidTransform``, pose in the world of the camera frame C (+z forward, +x right,
        +y down). For an RgbdSensor that is ``X_WB · X_BC``: its ``body_pose_in_world`` output X_WB
        composed with the depth camera core's ``sensor_pose_in_camera_body()`` X_BC (identity by
        default). The two images must be registered: one RenderCameraCore for colour and depth.

    Output ports, each a ``Value[object]`` holding a read-only numpy array (consumers must copy
    before modifying):
      - ``color_heightmap``: rows×cols×3 uint8, colour of the highest point per cell.
      - ``depth_heightmap``: rows×cols float32, height in metres above ``workspace.z_table``.

    Both maps come from one cache entry that depends only on the three inputs: they are built when
    an output is evaluated, once per change of the inputs, never on simulator steps alone.
    """

    def __init__(self, intrinsics: Intrinsics, workspace: Workspace):
        super().__init__()
        workspace.validate()
        self.intrinsics = intrinsics
        self.workspace = workspace
        self._color = self.DeclareAbstractInputPort("color_image", Value[ImageRgba8U]())
        self._depth = self.DeclareAbstractInputPort("depth_image", Value[ImageDepth32F]())
        self._X_WC = self.DeclareAbstractInputPort("X_WC", Value[RigidTransform]())

        rows, cols = workspace.shape
        empty = (np.zeros((rows, cols, 3), np.uint8), np.zeros((rows, cols), np.float32))
        self._maps = self.DeclareCacheEntry(
            "color and depth heightmaps",
            ValueProducer(allocate=lambda: Value[object](empty), calc=self._calc_maps),
            {port.ticket() for port in (self._color, self._depth, self._X_WC)},
        )
        for index, name in enumerate(("color_heightmap", "depth_heightmap")):
            self.DeclareAbstractOutputPort(
                name,
                alloc=lambda index=index: Value[object](empty[index]),
                calc=lambda context, output, index=index: output.set_value(self._maps.Eval(context)[index]),
                prerequisites_of_calc={self._maps.ticket()},
            )

    def _calc_maps(self, context, value) -> None:
        """Build both maps from the current inputs into the cache entry's value."""
        color = self._color.Eval(context)
        depth = self._depth.Eval(context)
        expected = (self.intrinsics.width, self.intrinsics.height)
        for label, image in (("color_image", color), ("depth_image", depth)):
            if (image.width(), image.height()) != expected:
                raise ValueError(f"{label} must be {expected[0]}x{expected[1]} (the intrinsics), "
                                 f"got {image.width()}x{image.height()}")
        color_hm, depth_hm = heightmap(
            color.data[..., :3],
            depth.data[..., 0],
            self.intrinsics.K,
            self._X_WC.Eval(context).GetAsMatrix4(),
            self.workspace,
        )
        color_hm.flags.writeable = False
        depth_hm.flags.writeable = False
        value.set_value((color_hm, depth_hm))

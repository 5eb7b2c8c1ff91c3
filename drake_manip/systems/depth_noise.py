"""Depth noise like an active-stereo RealSense D415: range-dependent Gaussian error and dropouts."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F


class DepthNoise(LeafSystem):
    """Adds z-dependent noise (sigma = a + b z^2) and random invalid pixels to a depth image.

    The noise is a deterministic function of (seed, simulation time), so a rerun with the same
    seed sees the same frames. Invalid pixels become 0, Drake's "too close" value, as the sensor
    reports holes. Ports: `depth_image` in, `noisy_depth_image` out.
    """

    def __init__(self, width: int, height: int, seed: int = 0, sigma_base: float = 0.001,
                 sigma_quadratic: float = 0.002, dropout: float = 0.005):
        super().__init__()
        self._seed = seed
        self._a, self._b, self._dropout = sigma_base, sigma_quadratic, dropout
        model = AbstractValue.Make(ImageDepth32F(width, height))
        self.DeclareAbstractInputPort("depth_image", model)
        self.DeclareAbstractOutputPort("noisy_depth_image", lambda: model.Clone(), self._calc)

    def _calc(self, context, output) -> None:
        depth = self.get_input_port(0).Eval(context).data[:, :, 0]
        rng = np.random.default_rng([self._seed, int(round(context.get_time() * 1e6))])
        sigma = self._a + self._b * np.square(np.nan_to_num(depth, posinf=0.0))
        noisy = depth + sigma * rng.standard_normal(depth.shape).astype(np.float32)
        noisy[rng.random(depth.shape) < self._dropout] = 0.0
        noisy[~np.isfinite(depth)] = depth[~np.isfinite(depth)]
        output.get_mutable_value().mutable_data[:, :, 0] = noisy

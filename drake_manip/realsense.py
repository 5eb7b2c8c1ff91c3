"""RGB-D frames from an Intel RealSense camera, live or replayed from a recorded .bag file, for the
grasp detector (`python -m drake_manip.detect --realsense`). Needs `pyrealsense2` (the
`realsense` extra); depth comes aligned to the colour image, in metres, with the colour intrinsics.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

INSTALL_HINT = "pip install 'drake-manip[realsense]' (pyrealsense2)"


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame: H×W×3 uint8 RGB, H×W float32 depth in metres (0: no reading) and the
    3×3 pinhole intrinsics K of both (depth aligned to colour)."""

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray


class RealSenseSource:
    """Colour and depth streams of a RealSense (`serial`, or the first one found), or the replay of
    a recording (`playback`, a .bag file written by the RealSense Viewer or `rs-record`).

    `rs` is the pyrealsense2 module (tests pass a stand-in); the pipeline starts on construction
    and stops on `close()` or at the end of a `with` block."""

    def __init__(self, *, serial: str | None = None, playback: Path | None = None, width: int = 640,
                 height: int = 480, fps: int = 30, rs=None):
        if rs is None:
            try:
                import pyrealsense2 as rs
            except ImportError:
                raise ImportError(f"a RealSense source needs pyrealsense2: {INSTALL_HINT}") from None
        if playback is not None and not Path(playback).is_file():
            raise FileNotFoundError(f"{playback}: RealSense recording not found")
        self._rs = rs
        config = rs.config()
        if playback is not None:
            config.enable_device_from_file(str(playback), repeat_playback=False)
        else:
            if serial is not None:
                config.enable_device(serial)
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
            config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as e:
            where = f"recording {playback}" if playback is not None else "camera (is one plugged in?)"
            raise RuntimeError(f"cannot start the RealSense {where}: {e}") from None
        self._depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)

    def frames(self, count: int | None = None, timeout_ms: int = 5000) -> Iterator[Frame]:
        """Up to `count` frames (None: until a recording ends or forever live)."""
        taken = 0
        while count is None or taken < count:
            ok, frames = self._pipeline.try_wait_for_frames(timeout_ms)
            if not ok:
                return  # a recording's end, or a camera that stopped sending
            aligned = self._align.process(frames)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if not color or not depth:
                continue
            yield Frame(rgb=self._rgb(color), depth=np.asarray(depth.get_data(), dtype=np.float32) * self._depth_scale,
                        K=_K(color.profile.as_video_stream_profile().get_intrinsics()))
            taken += 1

    def _rgb(self, color) -> np.ndarray:
        """The colour frame as RGB (recordings may hold BGR)."""
        image = np.asarray(color.get_data())
        if color.profile.format() == self._rs.format.bgr8:
            image = image[:, :, ::-1]
        return np.ascontiguousarray(image, dtype=np.uint8)

    def close(self) -> None:
        self._pipeline.stop()

    def __enter__(self) -> RealSenseSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _K(intrinsics) -> np.ndarray:
    """The 3×3 pinhole matrix of pyrealsense2 intrinsics (fx, fy, ppx, ppy)."""
    return np.array([[intrinsics.fx, 0.0, intrinsics.ppx], [0.0, intrinsics.fy, intrinsics.ppy], [0.0, 0.0, 1.0]])

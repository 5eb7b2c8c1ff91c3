"""`python -m drake_manip.detect` on RGB-D files written here (PNG, TIFF, NPY, EXR depth; one pair
and a folder), its errors naming the file, and the RealSense source fed by a stand-in for
pyrealsense2 (no camera), through the same detector."""

import json
import sys
import types

import cv2
import numpy as np
import pytest
import tifffile

from drake_manip import detect
from drake_manip.realsense import RealSenseSource

H, W = 240, 320
K = np.array([[300.0, 0.0, 159.5], [0.0, 300.0, 119.5], [0.0, 0.0, 1.0]])


def scene() -> tuple[np.ndarray, np.ndarray]:
    """A grey table 0.6 m away with a red 6x3 cm block 5 cm tall in the middle: RGB, depth (m)."""
    rgb = np.full((H, W, 3), 120, np.uint8)
    depth = np.full((H, W), 0.6, np.float32)
    rows, cols = slice(105, 135), slice(130, 190)
    rgb[rows, cols] = (200, 30, 30)
    depth[rows, cols] = 0.55
    return rgb, depth


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The scene's colour image and its depth in each format, and intrinsics JSON."""
    root = tmp_path_factory.mktemp("rgbd")
    rgb, depth = scene()
    cv2.imwrite(str(root / "table_color.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(root / "table_depth.png"), np.round(depth * 1000).astype(np.uint16))
    tifffile.imwrite(root / "depth.tiff", depth)
    np.save(root / "depth.npy", depth)
    import OpenEXR

    OpenEXR.File({"type": OpenEXR.scanlineimage}, {"Z": depth}).write(str(root / "depth.exr"))
    (root / "K.json").write_text(json.dumps({"fx": 300.0, "fy": 300.0, "ppx": 159.5, "ppy": 119.5}))
    return root


@pytest.mark.parametrize("depth_file", ["table_depth.png", "depth.tiff", "depth.npy", "depth.exr"])
def test_detect_one_pair_prints_grasps_and_writes_an_overlay(files, depth_file, tmp_path, capsys, one_torch_thread):
    results = detect.main(["--color", str(files / "table_color.png"), "--depth", str(files / depth_file),
                           "--intrinsics", str(files / "K.json"), "--max-grasps", "3", "--out", str(tmp_path)])
    (grasps,) = results.values()
    assert 1 <= len(grasps) <= 3
    best = grasps[0]
    assert 120 <= best["u"] <= 200 and 95 <= best["v"] <= 145  # on the block
    u, v, z = best["u"], best["v"], best["depth_m"]
    assert best["p_C_m"] == pytest.approx([z * (u - 159.5) / 300.0, z * (v - 119.5) / 300.0, z], abs=1e-6)
    assert best["width_m"] == pytest.approx(best["width_px"] * z / 300.0, rel=1e-6)
    X_CG = np.array(best["X_CG"])
    assert np.allclose(X_CG[:3, :3].T @ X_CG[:3, :3], np.eye(3)) and np.allclose(X_CG[:3, 2], [0, 0, 1])
    assert json.loads((tmp_path / "grasps.json").read_text()) == results
    overlay = cv2.imread(str(tmp_path / "table_color_grasps.png"))
    assert overlay.shape == (H, W, 3) and np.any(np.all(overlay == (0, 255, 0), axis=-1))
    out = capsys.readouterr().out
    assert "table_color:" in out and "p_C (m)" in out


def test_detect_a_folder_and_refuse_bad_inputs_naming_the_file(files, tmp_path, one_torch_thread):
    folder = tmp_path / "images"
    folder.mkdir()
    for name in ("a", "b"):
        (folder / f"{name}_color.png").write_bytes((files / "table_color.png").read_bytes())
    (folder / "a_depth.png").write_bytes((files / "table_depth.png").read_bytes())
    (folder / "b_depth.npy").write_bytes((files / "depth.npy").read_bytes())
    results = detect.main(["--folder", str(folder), "--out", str(tmp_path / "out")])
    assert sorted(results) == ["a", "b"] and "p_C_m" not in results["a"][0]
    assert results["a"][0]["u"] == pytest.approx(results["b"][0]["u"], abs=1.0)  # mm PNG and metre NPY agree
    assert (tmp_path / "out" / "b_grasps.png").is_file()

    (folder / "c_color.png").write_bytes((files / "table_color.png").read_bytes())
    with pytest.raises(SystemExit, match=r"c_color\.png: no depth image c_depth"):
        detect.main(["--folder", str(folder), "--out", str(tmp_path / "out")])
    color = ["--color", str(files / "table_color.png")]
    np.save(tmp_path / "mm.npy", scene()[1] * 1000)
    with pytest.raises(SystemExit, match=r"depth must be in metres.*millimetres\?"):
        detect.main([*color, "--depth", str(tmp_path / "mm.npy"), "--out", str(tmp_path / "o")])
    assert detect.main([*color, "--depth", str(tmp_path / "mm.npy"), "--depth-scale", "0.001",
                        "--out", str(tmp_path / "o")])
    cv2.imwrite(str(tmp_path / "d8.png"), np.full((H, W), 60, np.uint8))
    with pytest.raises(SystemExit, match=r"d8\.png: an 8-bit PNG holds no depth range"):
        detect.main([*color, "--depth", str(tmp_path / "d8.png"), "--out", str(tmp_path / "o")])
    np.save(tmp_path / "small.npy", np.full((10, 10), 0.6, np.float32))
    with pytest.raises(SystemExit, match=r"small\.npy: depth is 10x10 but .* is 240x320"):
        detect.main([*color, "--depth", str(tmp_path / "small.npy"), "--out", str(tmp_path / "o")])
    (tmp_path / "K.json").write_text('{"fx": 300}')
    with pytest.raises(SystemExit, match=r"K\.json: expected JSON with fx, fy, cx, cy"):
        detect.main([*color, "--depth", str(files / "depth.npy"), "--intrinsics", str(tmp_path / "K.json"),
                     "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit, match="no such weights file"):
        detect.main([*color, "--depth", str(files / "depth.npy"), "--weights", str(tmp_path / "w.safetensors"),
                     "--out", str(tmp_path / "o")])


def fake_pyrealsense2(frames: int, bgr: bool = False) -> types.ModuleType:
    """A stand-in for pyrealsense2 serving `frames` frames of the scene (depth in 0.1 mm units, as
    the D400 series can be set to) and then no more, as a recording does at its end."""
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(depth="depth", color="color")
    rs.format = types.SimpleNamespace(z16="z16", rgb8="rgb8", bgr8="bgr8")
    rgb, depth = scene()
    intrinsics = types.SimpleNamespace(fx=K[0, 0], fy=K[1, 1], ppx=K[0, 2], ppy=K[1, 2])
    video = types.SimpleNamespace(get_intrinsics=lambda: intrinsics)
    profile = types.SimpleNamespace(format=lambda: rs.format.bgr8 if bgr else rs.format.rgb8,
                                    as_video_stream_profile=lambda: video)
    color_frame = types.SimpleNamespace(get_data=lambda: rgb[:, :, ::-1] if bgr else rgb, profile=profile)
    depth_frame = types.SimpleNamespace(get_data=lambda: np.round(depth * 1e4).astype(np.uint16))
    composite = types.SimpleNamespace(get_color_frame=lambda: color_frame, get_depth_frame=lambda: depth_frame)
    log = rs.log = []

    class config:
        def enable_device_from_file(self, path, repeat_playback):
            log.append(("file", path, repeat_playback))

        def enable_stream(self, *args):
            log.append(("stream", *args))

    class pipeline:
        served = 0

        def start(self, config):
            sensor = types.SimpleNamespace(get_depth_scale=lambda: 1e-4)
            return types.SimpleNamespace(get_device=lambda: types.SimpleNamespace(first_depth_sensor=lambda: sensor))

        def try_wait_for_frames(self, timeout_ms):
            self.served += 1
            return (True, composite) if self.served <= frames else (False, None)

        def stop(self):
            log.append(("stop",))

    rs.config, rs.pipeline = config, pipeline
    rs.align = lambda stream: types.SimpleNamespace(process=lambda f: f)
    return rs


def test_realsense_source_gives_metres_rgb_and_intrinsics_without_a_camera(tmp_path):
    recording = tmp_path / "rec.bag"
    recording.write_bytes(b"")
    rs = fake_pyrealsense2(frames=2, bgr=True)
    with RealSenseSource(playback=recording, rs=rs) as camera:
        frames = list(camera.frames(count=5))  # the recording ends after 2
    assert len(frames) == 2 and rs.log[0] == ("file", str(recording), False) and rs.log[-1] == ("stop",)
    rgb, depth = scene()
    assert np.array_equal(frames[0].rgb, rgb) and np.allclose(frames[0].depth, depth, atol=1e-4)
    assert np.array_equal(frames[0].K, K)
    with pytest.raises(FileNotFoundError, match=r"missing\.bag: RealSense recording not found"):
        RealSenseSource(playback=tmp_path / "missing.bag", rs=rs)


def test_detect_streams_realsense_frames_into_the_detector(tmp_path, monkeypatch, one_torch_thread):
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake_pyrealsense2(frames=3))
    results = detect.main(["--realsense", "--frames", "2", "--out", str(tmp_path)])
    assert sorted(results) == ["frame_0000", "frame_0001"]
    assert "p_C_m" in results["frame_0000"][0]  # the camera's own intrinsics
    assert (tmp_path / "frame_0001_grasps.png").is_file()
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # as if it were not installed
    with pytest.raises(SystemExit, match=r"drake-manip\[realsense\]"):
        detect.main(["--realsense", "--out", str(tmp_path)])

"""Detect grasps with GR-ConvNet on your own RGB-D images, a folder of them, or a RealSense.

    python -m drake_manip.detect --color C.png --depth D.png [--intrinsics K.json] --out DIR
    python -m drake_manip.detect --folder DIR --intrinsics K.json --out OUT
    python -m drake_manip.detect --realsense [--playback REC.bag] --frames 10 --out OUT

Prints the best grasps of each image (pixel centre, angle, opening width in pixels, quality; with
intrinsics also the grasp pose in the camera frame) and writes an overlay PNG per image and
grasps.json to --out. Depth: a 16-bit PNG or TIFF in millimetres, a float TIFF, .npy or .exr in
metres (--depth-scale overrides). A folder pairs NAME_color.(png|jpg) with NAME_depth.(...).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from drake_manip.cli import positive_float, positive_int
from drake_manip.grasp import ImageGrasp, image_to_robot
from drake_manip.models.weights import PRETRAINED_GRCONVNET

DEPTH_SUFFIXES = (".png", ".tiff", ".tif", ".npy", ".exr")
COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")
#: Metres per unit of integer depth files (millimetres: RealSense, Kinect, GraspNet).
INTEGER_DEPTH_SCALE = 0.001


class InputError(ValueError):
    """An input file that cannot be used; the message names it."""


def read_depth(path: Path, scale: float | None = None) -> np.ndarray:
    """Depth image as H×W float32 metres: integer files times `scale` (default millimetres),
    float files times `scale` (default 1, metres)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: depth file not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        depth = np.load(path, allow_pickle=False)
    elif suffix in (".tif", ".tiff"):
        import tifffile

        depth = tifffile.imread(path)
    elif suffix == ".exr":
        depth = _read_exr(path)
    elif suffix == ".png":
        depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if depth is not None and depth.dtype == np.uint8:
            raise InputError(f"{path}: an 8-bit PNG holds no depth range; save depth as a 16-bit PNG in "
                             "millimetres, or as .npy/.tiff/.exr in metres")
    else:
        raise InputError(f"{path}: depth must be one of {', '.join(DEPTH_SUFFIXES)}, got {suffix or 'no suffix'}")
    if depth is None:
        raise InputError(f"{path}: cannot decode it as an image")
    depth = np.squeeze(np.asarray(depth))
    if depth.ndim != 2 or not (np.issubdtype(depth.dtype, np.integer) or np.issubdtype(depth.dtype, np.floating)):
        raise InputError(f"{path}: expected a single-channel depth image, got {depth.dtype} of shape {depth.shape}")
    if scale is None:
        scale = INTEGER_DEPTH_SCALE if np.issubdtype(depth.dtype, np.integer) else 1.0
    return depth.astype(np.float32) * np.float32(scale)


def _read_exr(path: Path) -> np.ndarray:
    """The depth channel of an OpenEXR file (its only channel, else Z, depth, Y or R)."""
    try:
        import OpenEXR
    except ImportError:
        raise InputError(f"{path}: reading EXR needs the OpenEXR package: pip install 'drake-manip[exr]'") from None
    channels = {name: channel.pixels for name, channel in OpenEXR.File(str(path)).channels().items()}
    if len(channels) == 1:
        return next(iter(channels.values()))
    for name in ("Z", "depth", "Y", "R", "RGB", "RGBA"):
        if name in channels:
            pixels = channels[name]
            return pixels if pixels.ndim == 2 else pixels[..., 0]
    raise InputError(f"{path}: no depth channel among {sorted(channels)} (expected Z, depth, Y or R)")


def read_color(path: Path) -> np.ndarray:
    """Colour image as H×W×3 uint8 RGB."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR) if Path(path).is_file() else None
    if image is None:
        raise InputError(f"{path}: colour image not found or not readable")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def read_intrinsics(path: Path) -> np.ndarray:
    """3×3 K from a JSON file: {"fx", "fy", "cx", "cy"} (or RealSense's "ppx", "ppy"), or {"K": 3×3}."""
    try:
        data = json.loads(Path(path).read_text())
        if "K" in data:
            K = np.array(data["K"], dtype=float)
        else:
            cx, cy = data.get("cx", data.get("ppx")), data.get("cy", data.get("ppy"))
            K = np.array([[data["fx"], 0.0, cx], [0.0, data["fy"], cy], [0.0, 0.0, 1.0]], dtype=float)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise InputError(f"{path}: expected JSON with fx, fy, cx, cy (or ppx, ppy) or a 3x3 K "
                         f"({type(e).__name__}: {e})") from None
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{path}: K must be a finite 3x3 matrix with fx, fy > 0, got {K.tolist()}")
    return K


def image_pairs(folder: Path) -> list[tuple[str, Path, Path]]:
    """(name, colour, depth) for every NAME_color.* with a NAME_depth.* beside it, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: image folder not found")
    pairs = []
    for color in sorted(folder.glob("*_color.*")):
        if color.suffix.lower() not in COLOR_SUFFIXES:
            continue
        name = color.name[: -len("_color" + color.suffix)]
        depths = [folder / f"{name}_depth{s}" for s in DEPTH_SUFFIXES if (folder / f"{name}_depth{s}").is_file()]
        if not depths:
            suffixes = "|".join(s[1:] for s in DEPTH_SUFFIXES)
            raise InputError(f"{color}: no depth image {name}_depth.({suffixes}) beside it")
        pairs.append((name, color, depths[0]))
    if not pairs:
        raise InputError(f"{folder}: no NAME_color.(png|jpg) images with NAME_depth.* beside them")
    return pairs


def grasp_record(g: ImageGrasp, K: np.ndarray | None) -> dict:
    """A grasp as JSON: pixels, angle, width, quality, and with K its camera-frame pose: the tool
    centre p_C (m), the yaw of the grasp axis about the optical axis (from +x to +y; the approach is
    +z), the opening in metres, and X_CG (4×4, x along the grasp axis, z along the approach)."""
    record = {"u": g.u, "v": g.v, "angle_deg": float(np.degrees(g.angle)), "width_px": g.width,
              "quality": g.quality, "depth_m": g.depth}
    if K is not None and g.depth is not None:
        pose = image_to_robot(g, K, np.eye(4))  # the "world" is the camera frame
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        X_CG = np.eye(4)
        X_CG[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        X_CG[:3, 3] = pose.p_RG
        record |= {"p_C_m": pose.p_RG.tolist(), "yaw_deg": float(np.degrees(pose.yaw)), "width_m": pose.width,
                   "X_CG": X_CG.tolist()}
    return record


def overlay(rgb: np.ndarray, grasps: list[ImageGrasp]) -> np.ndarray:
    """BGR image with each grasp's rectangle drawn (the best green, the others yellow) and ranked."""
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    for rank, g in reversed(list(enumerate(grasps, start=1))):
        color = (0, 255, 0) if rank == 1 else (0, 220, 255)
        corners = np.round(g.rectangle().polygon).astype(np.int32)
        cv2.polylines(image, [corners], True, color, 2)
        cv2.putText(image, str(rank), (int(g.u) + 4, int(g.v) - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1)
    return image


def detect(detector, rgb: np.ndarray, depth: np.ndarray, *, crop=None, max_grasps: int = 5) -> list[ImageGrasp]:
    """The detector's grasps at local maxima of Q, best first; the single best when none clears
    the quality threshold."""
    prediction = detector.predict(rgb, depth, crop)
    return prediction.grasps(max_grasps) or [prediction.best_grasp()]


def report(name: str, grasps: list[ImageGrasp], K: np.ndarray | None) -> list[dict]:
    """Print an image's grasps as a table and return them as JSON records."""
    records = [grasp_record(g, K) for g in grasps]
    print(f"{name}:")
    print(f"  {'#':>2} {'u':>7} {'v':>7} {'angle':>7} {'width px':>9} {'Q':>5}"
          + (f"   {'p_C (m)':<24} {'yaw':>7} {'width m':>7}" if K is not None else ""))
    for rank, r in enumerate(records, start=1):
        line = (f"  {rank:>2} {r['u']:>7.1f} {r['v']:>7.1f} {r['angle_deg']:>6.1f}° {r['width_px']:>9.1f} "
                f"{r['quality']:>5.2f}")
        if "p_C_m" in r:
            p_C = "(" + ", ".join(f"{x:.3f}" for x in r["p_C_m"]) + ")"
            line += f"   {p_C:<24} {r['yaw_deg']:>6.1f}° {r['width_m']:>7.3f}"
        print(line)
    return records


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                epilog="See docs/your_data.md.")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--color", type=Path, help="colour image (PNG or JPEG); needs --depth")
    source.add_argument("--folder", type=Path, help="folder of NAME_color.(png|jpg) and NAME_depth.(png|tiff|npy|exr)")
    source.add_argument("--realsense", action="store_true", help="stream from a RealSense camera (or --playback)")
    p.add_argument("--depth", type=Path, help="depth image of --color: .png/.tiff (uint16 mm, float m), .npy or .exr")
    p.add_argument("--depth-scale", type=positive_float, default=None, metavar="S",
                   help="metres per depth unit (default: 0.001 for integer files, 1 for float files)")
    p.add_argument("--intrinsics", type=Path, default=None,
                   help="JSON with fx, fy, cx, cy (or a 3x3 K): adds the camera-frame grasp pose")
    p.add_argument("--weights", type=Path, default=PRETRAINED_GRCONVNET,
                   help="GR-ConvNet safetensors file (default: the shipped one)")
    p.add_argument("--crop", type=int, nargs=3, metavar=("TOP", "LEFT", "SIZE"), default=None,
                   help="square of the image the network sees (default: the largest centred square)")
    p.add_argument("--max-grasps", type=positive_int, default=5, help="grasps per image (default 5)")
    p.add_argument("--average-half-turn", action=argparse.BooleanOptionalAction, default=True,
                   help="average the maps with those of the image turned 180 degrees (default on, as the "
                        "shipped weights were measured)")
    p.add_argument("--playback", type=Path, default=None, help="with --realsense: replay this .bag recording")
    p.add_argument("--serial", default=None, help="with --realsense: the camera's serial number")
    p.add_argument("--frames", type=positive_int, default=1, help="with --realsense: frames to detect on (default 1)")
    p.add_argument("--out", type=Path, required=True, help="folder for the overlays and grasps.json")
    args = p.parse_args(argv)
    if (args.color is None) != (args.depth is None):
        p.error("--color and --depth go together")
    if (args.playback or args.serial) and not args.realsense:
        p.error("--playback and --serial are --realsense options")
    return args


def frames(args):
    """(name, rgb, depth in metres, K or None) of every input the flags name."""
    K = read_intrinsics(args.intrinsics) if args.intrinsics is not None else None
    if args.realsense:
        from drake_manip.realsense import RealSenseSource

        with RealSenseSource(serial=args.serial, playback=args.playback) as camera:
            for i, frame in enumerate(camera.frames(args.frames)):
                yield f"frame_{i:04d}", frame.rgb, frame.depth, frame.K if K is None else K
        return
    pairs = image_pairs(args.folder) if args.folder is not None else [(args.color.stem, args.color, args.depth)]
    for name, color, depth_path in pairs:
        rgb, depth = read_color(color), read_depth(depth_path, args.depth_scale)
        if depth.shape != rgb.shape[:2]:
            raise InputError(f"{depth_path}: depth is {depth.shape[0]}x{depth.shape[1]} but {color} is "
                             f"{rgb.shape[0]}x{rgb.shape[1]}; align depth to the colour image first")
        yield name, rgb, depth, K


def main(argv=None) -> dict:
    """Run the detector on every input; returns what grasps.json holds ({name: [grasp records]})."""
    args = parse_args(argv)
    from drake_manip.models.inference import GraspDetector
    from drake_manip.models.weights import WeightsError, load_grconvnet

    try:
        detector = GraspDetector(load_grconvnet(args.weights), average_half_turn=args.average_half_turn)
    except (FileNotFoundError, WeightsError) as e:
        raise SystemExit(f"--weights: {e}") from None
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    try:
        for name, rgb, depth, K in frames(args):
            try:
                grasps = detect(detector, rgb, depth, crop=args.crop, max_grasps=args.max_grasps)
            except ValueError as e:  # depth not in metres, too many holes, crop outside the image
                raise InputError(f"{name}: {e}") from None
            results[name] = report(name, grasps, K)
            cv2.imwrite(str(args.out / f"{name}_grasps.png"), overlay(rgb, grasps))
    except (InputError, ImportError, RuntimeError, FileNotFoundError) as e:
        raise SystemExit(str(e)) from None
    (args.out / "grasps.json").write_text(json.dumps(results, indent=2))
    print(f"{len(results)} image(s); overlays and grasps.json in {args.out}/", file=sys.stderr)
    return results


def cli() -> None:
    """Console entry point (pyproject.toml): `main` for its effect, since sys.exit would print
    the results it returns."""
    main()


if __name__ == "__main__":
    main()

"""Build a preset cell, drop its objects, simulate, and save what the camera sees.

The smallest real scenario: `python -m drake_manip.scenarios.inspect_cell` builds the RL cell
(UR5e, gripper, camera, ten toy blocks), lets the objects settle, saves the RGB, depth and label
images and the station's colour and depth heightmaps into `--out`, and prints build, settle and
render timings.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from drake_manip.scenario import load_scenario, preset_names


def _depth_u8(depth: np.ndarray) -> np.ndarray:
    """Depths (or heights) spread over 0..255 between their finite extremes; non-finite is 255."""
    finite = np.isfinite(depth)
    lo, hi = (np.min(depth[finite]), np.max(depth[finite])) if finite.any() else (0.0, 1.0)
    return np.where(finite, 255 * (depth - lo) / max(hi - lo, 1e-6), 255).astype(np.uint8)


def _save_images(station, context, out: Path) -> dict[str, str]:
    """The camera's images and the station's heightmaps (`color_heightmap`, `depth_heightmap`) as PNGs."""
    import cv2

    color = station.diagram.GetOutputPort("color_image").Eval(context).data[:, :, :3]
    depth = station.diagram.GetOutputPort("depth_image").Eval(context).data[:, :, 0]
    label = station.diagram.GetOutputPort("label_image").Eval(context).data[:, :, 0]
    color_hm, depth_hm = station.heightmaps(context)
    label_u8 = ((label.astype(np.int64) * 47) % 256).astype(np.uint8)
    files = {"color": "color.png", "depth": "depth.png", "label": "label.png",
             "color_heightmap": "color_heightmap.png", "depth_heightmap": "depth_heightmap.png"}
    cv2.imwrite(str(out / files["color"]), cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(out / files["depth"]), cv2.applyColorMap(_depth_u8(depth), cv2.COLORMAP_VIRIDIS))
    cv2.imwrite(str(out / files["label"]), cv2.applyColorMap(label_u8, cv2.COLORMAP_JET))
    cv2.imwrite(str(out / files["color_heightmap"]), cv2.cvtColor(color_hm, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(out / files["depth_heightmap"]), cv2.applyColorMap(_depth_u8(depth_hm), cv2.COLORMAP_VIRIDIS))
    return files


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="rl_cell",
                        help=f"a scenario YAML file or a preset: {', '.join(preset_names())}")
    parser.add_argument("--seed", type=int, default=None, help="object seed (default: the scenario's)")
    parser.add_argument("--out", type=Path, default=Path("out/inspect_cell"), help="output folder")
    args = parser.parse_args(argv)

    from drake_manip.station import build_station

    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario.objects.seed = args.seed
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    station = build_station(scenario)
    simulator = station.create_simulator()
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    settle_time = station.spawn_objects(simulator)
    t_settle = time.perf_counter() - t0
    context = simulator.get_context()
    t0 = time.perf_counter()
    files = _save_images(station, context, args.out)
    t_render = time.perf_counter() - t0
    poses = station.diagram.GetOutputPort("object_poses").Eval(context)
    summary = {
        "scenario": scenario.name,
        "objects": len(poses),
        "build_s": round(t_build, 3),
        "settle_sim_s": round(settle_time, 3),
        "settle_wall_s": round(t_settle, 3),
        "render_and_save_s": round(t_render, 3),
        "object_heights_m": {k: round(float(X.translation()[2]), 4) for k, X in poses.items()},
        "images": files,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"{'scenario':<18}{scenario.name}")
    for key in ("objects", "build_s", "settle_sim_s", "settle_wall_s", "render_and_save_s"):
        print(f"{key:<18}{summary[key]}")
    print(f"images and summary.json written to {args.out}/")
    return summary



def cli() -> None:
    """Console entry point (pyproject.toml): `main` for its effect, since sys.exit would print
    the results it returns."""
    main()


if __name__ == "__main__":
    main()

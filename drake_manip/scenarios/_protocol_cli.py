"""Shared command line of the grasping protocols (`clutter`, `isolated`): flags, the run loop,
the results table and `results.json`."""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import time
from pathlib import Path

import numpy as np

from drake_manip.evaluation.grasping import POLICIES, attempt_pick_and_place, objects_on_table, summarize
from drake_manip.scenario import load_scenario

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "models" / "weights" / "grconvnet_v2_rgbd_drake.safetensors"


def parser(description: str, *, objects: int, runs: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--objects", type=int, default=objects, help=f"objects per run (default {objects})")
    p.add_argument("--runs", type=int, default=runs, help=f"runs (default {runs})")
    p.add_argument("--seed", type=int, default=0, help="base seed; run i uses seed + i")
    p.add_argument("--arm", choices=("ur5e", "baxter"), default="ur5e")
    p.add_argument("--object-set", default="household",
                   choices=("toy_blocks", "cubes", "household", "adversarial"))
    p.add_argument("--policy", choices=(*POLICIES, "both"), default="grconvnet",
                   help="grasp policy; 'both' runs GR-ConvNet and the baseline on the same seeds")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS, help="GR-ConvNet safetensors file")
    p.add_argument("--calibration", type=Path, default=None,
                   help="camera pose fitted by scenarios.calibration (default: the true pose)")
    p.add_argument("--max-failures", type=int, default=10, help="failed attempts in a row that end a run")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument("--save-images", action="store_true", help="save each frame with the chosen grasp drawn")
    p.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    p.add_argument("--record", action="store_true", help="save a self-contained Meshcat HTML replay")
    return p


def _scenario(args, count: int, seed: int, drop_box: bool):
    scenario = load_scenario("baxter_bench" if args.arm == "baxter" else "grasping_cell")
    if scenario.workspace.basket is None:
        from drake_manip.scenario import BinConfig

        scenario.workspace.basket = BinConfig(name="basket", center_xy=[0.35, -0.62],
                                              inner_size=[0.25, 0.25, 0.1], wall=0.01)
    scenario.objects.set, scenario.objects.count = args.object_set, count
    scenario.objects.seed, scenario.objects.drop_box = seed, drop_box
    return scenario


def _detector(path: Path):
    from drake_manip.models.inference import GraspDetector
    from drake_manip.models.weights import load_grconvnet

    if not path.exists():
        raise SystemExit(f"weights file {path} not found; train one with training/train_grconvnet.py "
                         "or pass --weights")
    return GraspDetector(load_grconvnet(path))


def _save_frame(station, context, attempt, out: Path) -> None:
    import cv2

    from drake_manip.grasp import RobotGrasp, robot_to_image

    image = np.ascontiguousarray(station.diagram.GetOutputPort("color_image").Eval(context).data[:, :, :3])
    image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if attempt.grasp:
        g = robot_to_image(RobotGrasp(p_RG=attempt.grasp["p_W"], yaw=attempt.grasp["yaw"],
                                      width=max(attempt.grasp["width"], 0.02)), station.intrinsics().K, station.X_WC)
        corners = g.rectangle().polygon.astype(np.int32)
        cv2.polylines(image, [corners], True, (0, 255, 0) if attempt.success else (0, 0, 255), 2)
    name = f"run{attempt.run:03d}_attempt{attempt.index:03d}_{attempt.policy}.png"
    cv2.imwrite(str(out / name), image)


def run_protocol(args, *, name: str, objects_per_run: int, clutter: bool) -> dict:
    """Run the protocol for each policy and seed; write results.json and print a table."""
    from tqdm import tqdm

    from drake_manip.station import build_station

    out = args.out or Path("out") / name
    out.mkdir(parents=True, exist_ok=True)
    policies = list(POLICIES) if args.policy == "both" else [args.policy]
    detector = _detector(args.weights) if "grconvnet" in policies else None
    meshcat = None
    if args.meshcat or args.record:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    attempts, started = [], time.perf_counter()
    for policy in policies:
        bar = tqdm(total=args.runs * objects_per_run, desc=f"{name} [{policy}]", unit="attempt")
        for run in range(args.runs):
            scenario = _scenario(args, objects_per_run, args.seed + run, drop_box=clutter)
            station = build_station(scenario, with_planner=True, meshcat=meshcat,
                                    grasp_detector=detector if policy == "grconvnet" else None)
            if args.calibration is not None:
                from drake_manip.scenarios.calibration import load_calibrated_pose

                station.X_WC = load_calibrated_pose(args.calibration)
            simulator = station.create_simulator()
            if meshcat is not None and args.record:
                meshcat.StartRecording()
            station.spawn_objects(simulator, np.random.default_rng(args.seed + run))
            failures, index = 0, 0
            while objects_on_table(station, simulator.get_context()) and failures < args.max_failures:
                attempt = attempt_pick_and_place(station, simulator, POLICIES[policy], policy, run, index)
                attempts.append(attempt)
                if args.save_images:
                    _save_frame(station, simulator.get_context(), attempt, out)
                failures = 0 if attempt.success else failures + 1
                index += 1
                bar.update(1)
                bar.set_postfix(success=f"{sum(a.success for a in attempts if a.policy == policy)}"
                                        f"/{sum(a.policy == policy for a in attempts)}")
                if not clutter:
                    break
            if meshcat is not None and args.record:
                meshcat.StopRecording()
                meshcat.PublishRecording()
                (out / f"replay_{policy}_run{run:03d}.html").write_text(meshcat.StaticHtml())
        bar.close()
    summary = summarize(attempts)
    results = {"protocol": name, "objects_per_run": objects_per_run, "runs": args.runs,
               "seed": args.seed, "arm": args.arm, "object_set": args.object_set,
               "weights": str(args.weights) if detector else None,
               "wall_time_s": round(time.perf_counter() - started, 1),
               "summary": summary, "attempts": [dc.asdict(a) for a in attempts]}
    (out / "results.json").write_text(json.dumps(results, indent=2))
    print(f"\n{'policy':<12}{'attempts':>9}{'successes':>10}{'pick success':>14}{'s/attempt':>11}")
    for policy, s in summary.items():
        print(f"{policy:<12}{s['attempts']:>9}{s['successes']:>10}{100 * s['pick_success_rate']:>13.1f}%"
              f"{s['wall_s_per_attempt_median']:>11.2f}")
    print(f"results written to {out / 'results.json'}")
    return results

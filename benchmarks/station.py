"""Station benchmark: build time, simulation real-time factor with 10 and 30 settled objects,
and RGB-D render time at 224x224 and 640x480, each as a ratio to a baseline measured in the
same run (the empty cell for simulation, the 224x224 frame for rendering). The real-time factor
is also given per CPU second of this process, which other jobs on a shared machine depress less
than the wall-clock one; the fastest object's speed at the end of each timed simulation shows
whether the scene stayed at rest. Each scene is timed over ``--repeats`` windows of
``--sim-seconds`` one after another, and the median is reported beside the slowest and fastest:
on this shared machine one window swings by a quarter.

    python benchmarks/station.py [--out benchmarks/results] [--sim-seconds 5] [--repeats 3]
Targets on 2 cores: a settled 10-object scene at >= 5x real time; a 640x480 frame <= 40 ms.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.scenario import load_scenario  # noqa: E402
from drake_manip.station import build_station  # noqa: E402


def _scenario(count: int, object_set: str = "toy_blocks", size: tuple[int, int] = (640, 480)):
    s = load_scenario("rl_cell")
    s.objects.set, s.objects.count = object_set, count
    scale = size[0] / s.camera.width
    s.camera.width, s.camera.height = size
    s.camera.fx *= scale
    s.camera.fy *= scale
    return s


def measure_sim(count: int, object_set: str, sim_seconds: float, repeats: int) -> dict:
    t0 = time.perf_counter()
    station = build_station(_scenario(count, object_set))
    simulator = station.create_simulator()
    build = time.perf_counter() - t0
    settle = station.spawn_objects(simulator) if count else 0.0
    context = simulator.get_context()
    wall_rtf, cpu_rtf = [], []
    for _ in range(repeats):
        t0, cpu0 = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(context.get_time() + sim_seconds)
        wall_rtf.append(sim_seconds / (time.perf_counter() - t0))
        cpu_rtf.append(sim_seconds / (time.process_time() - cpu0))
    return {"case": f"simulate {count} {object_set}", "build_s": build, "settle_sim_s": settle,
            "real_time_factor": float(np.median(wall_rtf)), "rtf_min": min(wall_rtf), "rtf_max": max(wall_rtf),
            "cpu_real_time_factor": float(np.median(cpu_rtf)),
            "end_speed_mm_s": 1e3 * _max_object_speed(station, context)}


def _max_object_speed(station, context) -> float:
    """The fastest object's speed (m/s): near zero when the timed scene really was at rest."""
    plant_context = station.plant.GetMyContextFromRoot(context)
    speeds = [np.linalg.norm(station.plant.EvalBodySpatialVelocityInWorld(
        plant_context, station.object_body(i)).translational()) for i in range(len(station.objects))]
    return float(max(speeds, default=0.0))


def measure_render(size: tuple[int, int], frames: int) -> dict:
    station = build_station(_scenario(0, size=size))
    simulator = station.create_simulator()
    context = simulator.get_mutable_context()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    q = station.plant.GetPositions(plant_context)
    color, depth = station.diagram.GetOutputPort("color_image"), station.diagram.GetOutputPort("depth_image")
    times = []
    for i in range(frames + 2):
        station.plant.SetPositions(plant_context, q)  # invalidates the cached images
        t0 = time.perf_counter()
        color.Eval(context)
        depth.Eval(context)
        if i >= 2:  # the first frames warm up VTK
            times.append(time.perf_counter() - t0)
    return {"case": f"render RGB-D {size[0]}x{size[1]}", "median_ms": 1e3 * float(np.median(times)),
            "p90_ms": 1e3 * float(np.percentile(times, 90))}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--sim-seconds", type=float, default=5.0, help="simulated seconds per timed window")
    parser.add_argument("--repeats", type=int, default=3, help="timed windows per scene (median reported)")
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.sim_seconds <= 0:
        parser.error(f"--repeats must be >= 1 and --sim-seconds > 0, got {args.repeats} and {args.sim_seconds}")
    rows = [measure_sim(count, "toy_blocks", args.sim_seconds, args.repeats) for count in (0, 10, 30)]
    base_rtf = rows[0]["real_time_factor"]
    for row in rows:
        row["rtf_vs_empty"] = row["real_time_factor"] / base_rtf
    renders = [measure_render((224, 224), args.frames), measure_render((640, 480), args.frames)]
    for row in renders:
        row["time_vs_224"] = row["median_ms"] / renders[0]["median_ms"]
    write_report("station", rows + renders, args.out,
                 {"targets": {"settled_10_objects_rtf": ">= 5", "render_640x480_ms": "<= 40"}})


if __name__ == "__main__":
    main()

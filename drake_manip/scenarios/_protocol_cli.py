"""Shared command line of the grasping protocols (`clutter`, `isolated`): flags, one run as a pure
function of (policy, seed), its execution in-process, in local processes or on a Ray cluster
(`drake_manip.parallel`), the results table and `results.json`."""

from __future__ import annotations

import argparse
import dataclasses as dc
import functools
import time
from pathlib import Path

import numpy as np

from drake_manip.evaluation.grasping import (
    POLICIES, Attempt, attempt_pick_and_place, objects_on_table, observed_heightmap, simulation_failure,
    recovery_records, still_failing, summarize,
)
from drake_manip.cli import nonnegative_float, positive_float, positive_int
from drake_manip.live_results import check_fresh, exclusive, make_folder, read_resumable, sha256, write_json
from drake_manip.models.weights import PRETRAINED_GRCONVNET
from drake_manip.objects import perturbation_rng
from drake_manip.parallel import TASKS_PER_WORKER, add_arguments, check_backend, run_episodes
from drake_manip.scenario import load_scenario

DEFAULT_WEIGHTS = PRETRAINED_GRCONVNET
#: The shipped weights were chosen and measured with half-turn averaging (their model card).
DEFAULT_AVERAGE_HALF_TURN = True


def parser(description: str, *, objects: int, runs: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--objects", type=positive_int, default=objects,
                   help=f"objects per run (default {objects}; at most what the workspace holds side by side)")
    p.add_argument("--runs", type=positive_int, default=runs, help=f"runs (default {runs})")
    p.add_argument("--seed", type=int, default=0, help="base seed; run i uses seed + i")
    p.add_argument("--arm", choices=("ur5e", "baxter"), default="ur5e")
    p.add_argument("--object-set", default="household",
                   choices=("toy_blocks", "cubes", "household", "adversarial"))
    p.add_argument("--objects-dir", type=Path, default=None, metavar="DIR",
                   help="use the meshes in DIR (OBJ, STL, PLY, DAE, GLB) instead of --object-set; see docs/your_data.md")
    p.add_argument("--objects-scale", type=positive_float, default=1.0, metavar="S",
                   help="scale of the --objects-dir meshes to metres (default 1; 0.001 for millimetres)")
    p.add_argument("--policy", choices=(*POLICIES, "both"), default="grconvnet",
                   help="grasp policy; 'both' runs GR-ConvNet and the baseline on the same seeds")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS, help="GR-ConvNet safetensors file")
    p.add_argument("--average-half-turn", action=argparse.BooleanOptionalAction, default=DEFAULT_AVERAGE_HALF_TURN,
                   help="average GR-ConvNet's maps with those of the image turned 180 degrees (twice the "
                        "inference; default on, as the shipped weights were measured)")
    p.add_argument("--calibration", type=Path, default=None,
                   help="camera pose fitted by scenarios.calibration (default: the true pose)")
    p.add_argument("--max-failures", type=positive_int, default=10, help="failed attempts in a row that end a run")
    p.add_argument("--perturb", type=nonnegative_float, default=0.0, metavar="EPS",
                   help="move every drop pose by up to EPS (m and rad, seeded by the run's seed): the same "
                        "scenes with other contact histories, to show that results do not hinge on the last bit")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    earlier = p.add_mutually_exclusive_group()
    earlier.add_argument("--resume", action="store_true",
                         help="keep the runs already in OUT/results.json (same settings, any --runs) and run the rest")
    earlier.add_argument("--overwrite", action="store_true",
                         help="replace an earlier OUT/results.json (without it, or --resume, one is refused)")
    p.add_argument("--save-images", action="store_true", help="save each frame with the chosen grasp drawn")
    p.add_argument("--meshcat", action="store_true",
                   help=f"show the run live in Meshcat (--workers 1 only; beyond {TASKS_PER_WORKER} runs each "
                        "recycled worker process serves its own Meshcat and prints its URL)")
    p.add_argument("--record", action="store_true",
                   help="save a self-contained Meshcat HTML replay (--workers 1 only)")
    add_arguments(p)
    return p


@dc.dataclass(frozen=True)
class RunSettings:
    """Everything a run needs besides its (policy, seed): small and picklable, so that any worker
    process rebuilds the same cell from it."""

    arm: str
    object_set: str
    objects: int
    clutter: bool
    base_seed: int
    max_failures: int
    weights: Path
    X_WC: object | None  # calibrated camera pose (RigidTransform); None keeps the true pose
    images: Path | None  # folder for annotated frames; None saves none
    average_half_turn: bool = DEFAULT_AVERAGE_HALF_TURN  # GraspDetector's option: maps averaged with the input turned 180°
    perturb: float = 0.0  # m and rad: drop poses moved by up to this much (`Station.spawn_objects`)
    objects_dir: Path | None = None  # folder of the "meshes" object set (object_set is then "meshes")
    objects_scale: float = 1.0


def run_one(settings: RunSettings, key: tuple[str, int], meshcat=None, record_to: Path | None = None
            ) -> list[Attempt]:
    """One run: build the station for seed `key[1]`, spawn its objects, and attempt picks with
    policy `key[0]` until the table is clear (or one attempt, isolated). Depends on its arguments
    only, so every process computes the same attempts. `meshcat`/`record_to` need this process."""
    from drake_manip.station import build_station

    policy, seed = key
    run = seed - settings.base_seed
    station = build_station(_scenario(settings, seed), with_planner=True, meshcat=meshcat,
                            grasp_detector=(_detector(settings.weights, settings.average_half_turn)
                                            if policy == "grconvnet" else None))
    if settings.X_WC is not None:
        station.X_WC = settings.X_WC
    simulator = station.create_simulator()
    if record_to is not None:
        meshcat.StartRecording()
    spawn_recoveries = []
    try:
        station.spawn_objects(simulator, np.random.default_rng(seed), perturb=settings.perturb,
                              perturb_rng=perturbation_rng(seed), recoveries=spawn_recoveries)
    except RuntimeError as error:  # every drop of the scene failed to simulate: the run has nothing to try
        return [dc.replace(simulation_failure(run, 0, policy, error), recoveries=recovery_records(spawn_recoveries))]
    attempts, failures, failed = [], 0, []  # failed: (grasp, heightmap after it) where nothing changed since
    while objects_on_table(station, simulator.get_context()) and failures < settings.max_failures:
        attempt = attempt_pick_and_place(station, simulator, POLICIES[policy], policy, run, len(attempts),
                                         [g for g, _ in failed])
        if not attempts and spawn_recoveries:
            attempt = dc.replace(attempt, recoveries=recovery_records(spawn_recoveries) + attempt.recoveries)
        attempts.append(attempt)
        if settings.images is not None:
            _save_frame(station, simulator.get_context(), attempt, settings.images)
        failures = 0 if attempt.success else failures + 1
        if not settings.clutter:
            break
        hm = observed_heightmap(station, simulator.get_context())  # only a next attempt of this run needs it
        failed = still_failing(failed, hm, station.heightmap_workspace())
        if not attempt.success:
            failed += [(g, hm) for g in attempt.tried()]
    if record_to is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        (record_to / f"replay_{policy}_run{run:03d}.html").write_text(meshcat.StaticHtml())
    return attempts


def _scenario(settings: RunSettings, seed: int):
    scenario = load_scenario("baxter_bench" if settings.arm == "baxter" else "grasping_cell")
    if scenario.workspace.basket is None:
        from drake_manip.scenario import BinConfig

        scenario.workspace.basket = BinConfig(name="basket", center_xy=[0.35, -0.62],
                                              inner_size=[0.25, 0.25, 0.1], wall=0.01)
    scenario.objects.set, scenario.objects.count = settings.object_set, settings.objects
    if settings.objects_dir is not None:
        scenario.objects.meshes_dir, scenario.objects.scale = str(settings.objects_dir), settings.objects_scale
    scenario.objects.seed, scenario.objects.drop_box = seed, settings.clutter
    return scenario


@functools.cache
def _detector(path: Path, average_half_turn: bool = DEFAULT_AVERAGE_HALF_TURN):
    """The GR-ConvNet detector, loaded once per process and shared by its runs."""
    from drake_manip.models.inference import GraspDetector
    from drake_manip.models.weights import load_grconvnet

    return GraspDetector(load_grconvnet(path), average_half_turn=average_half_turn)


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


def _settings(args, objects_per_run: int, clutter: bool, out: Path) -> RunSettings:
    """Check the flags and read the files a run needs, here, before any worker starts."""
    if args.meshcat or args.record:
        args.workers = args.workers or 1  # one simulation at a time, in this process
    if (args.meshcat or args.record) and ((args.workers or 1) > 1 or args.ray_address):
        raise SystemExit("--meshcat and --record show one simulation at a time: "
                         "use them with --workers 1 and without --ray-address")
    try:
        check_backend(args.workers, args.ray_address)
    except (ValueError, ImportError) as e:
        raise SystemExit(str(e)) from None
    if args.policy in ("grconvnet", "both"):
        _check_weights(args.weights)
    X_WC = None
    if args.calibration is not None:
        from drake_manip.scenarios.calibration import load_calibrated_pose

        X_WC = load_calibrated_pose(args.calibration)
    meshes = args.objects_dir.resolve() if args.objects_dir is not None else None
    settings = RunSettings(arm=args.arm, object_set="meshes" if meshes else args.object_set, objects=objects_per_run,
                           clutter=clutter, base_seed=args.seed, max_failures=args.max_failures,
                           weights=args.weights.resolve(), average_half_turn=args.average_half_turn,
                           perturb=args.perturb, X_WC=X_WC, images=out.resolve() if args.save_images else None,
                           objects_dir=meshes, objects_scale=args.objects_scale)
    scenario = _scenario(settings, args.seed)
    if meshes is not None:
        check_mesh_folder(scenario)
    workspace = scenario.workspace
    if objects_per_run > workspace.capacity():
        raise SystemExit(f"--objects {objects_per_run}: the {args.arm} cell's workspace holds at most "
                         f"{workspace.capacity()} objects side by side")
    return settings


def check_mesh_folder(scenario) -> None:
    """Check, decompose and contact-check the scenario's meshes here, once, before any worker starts
    (workers then read them from the cache); SystemExit naming a bad file or field."""
    from drake_manip.mesh_objects import MeshFolder, MeshObjectError, prepare_folder
    from drake_manip.scenario import ScenarioError, validate

    try:
        validate(scenario, "--objects-dir")
        prepare_folder(MeshFolder.of_scenario(scenario))
    except (MeshObjectError, ScenarioError) as e:
        raise SystemExit(str(e)) from None


def _check_weights(path: Path) -> None:
    """Load the GR-ConvNet weights once here, so that a missing or wrong file (not safetensors, another
    architecture, tensors of the wrong shape) is refused before any run starts, naming the file."""
    from drake_manip.models.weights import WeightsError, load_grconvnet

    if not path.exists():
        raise SystemExit(f"weights file {path} not found; train one with training/train_grconvnet.py "
                         "or pass --weights")
    try:
        load_grconvnet(path)
    except WeightsError as e:
        raise SystemExit(f"--weights: {e}") from None


def outcomes(results: dict) -> list[dict]:
    """The attempts of a results.json without their wall-clock timings: what two runs of the same
    seeds must agree on, however they were spread over workers."""
    return [{k: v for k, v in attempt.items() if k != "times"} for attempt in results["attempts"]]


#: Settings a results.json must share with this invocation for its runs to be resumed.
RESUME_KEYS = ("protocol", "objects_per_run", "seed", "arm", "object_set", "max_failures", "weights",
               "weights_sha256", "average_half_turn", "calibration", "perturb", "objects_dir", "objects_scale")


def resumable_runs(path: Path, header: dict, keys: list[tuple[str, int]]
                   ) -> tuple[dict[tuple[str, int], list[Attempt]], dict[tuple[str, int], int]]:
    """The runs of an earlier results.json that this invocation would repeat exactly (every run is a
    function of its settings and (policy, seed)), by key, and how often their workers died (files
    written before that was recorded: never); raises SystemExit naming what differs."""
    def parse(old: dict):
        runs: dict[tuple[str, int], list[Attempt]] = {}
        for a in old["attempts"]:
            runs.setdefault((a["policy"], old["seed"] + a["run"]), []).append(Attempt(**a))
        deaths = {(d["policy"], old["seed"] + d["run"]): int(d["deaths"]) for d in old.get("worker_deaths", [])}
        return runs, deaths

    runs, deaths = read_resumable(path, header, RESUME_KEYS, parse, "a protocol results file")
    return ({key: attempts for key, attempts in runs.items() if key in keys},
            {key: n for key, n in deaths.items() if key in runs and key in keys})


def _run_viewed(settings: RunSettings, key: tuple[str, int], *, live: bool, record_to: Path | None) -> list[Attempt]:
    """`run_one`, shown in (`live`) or recorded from (`record_to`) this process's Meshcat: a worker
    process that runs it starts a Meshcat of its own."""
    return run_one(settings, key, meshcat=_meshcat() if live or record_to else None, record_to=record_to)


@functools.cache
def _meshcat():
    """This process's Meshcat, started on first use (it prints its URL)."""
    from pydrake.geometry import StartMeshcat

    return StartMeshcat()


def run_protocol(args, *, name: str, objects_per_run: int, clutter: bool) -> dict:
    """Run the protocol for each policy and seed; keep results.json current as runs finish, and
    print a table at the end. Attempts are listed by policy, then seed, whatever finished first.
    With ``--resume`` the runs already in OUT/results.json are kept and only the others run; an
    earlier results.json is replaced only with ``--overwrite``, and one OUT takes one run at a time."""
    out = make_folder(args.out or Path("out") / name)
    with exclusive(out / "results.json"):
        check_fresh(out / "results.json", args.resume, args.overwrite)
        return _run_protocol(args, out, name=name, objects_per_run=objects_per_run, clutter=clutter)


def _run_protocol(args, out: Path, *, name: str, objects_per_run: int, clutter: bool) -> dict:
    """`run_protocol` once OUT is this invocation's."""
    from tqdm import tqdm

    settings = _settings(args, objects_per_run, clutter, out)
    policies = list(POLICIES) if args.policy == "both" else [args.policy]
    keys = [(policy, args.seed + run) for policy in policies for run in range(args.runs)]
    header = {"protocol": name, "objects_per_run": objects_per_run, "runs": args.runs,
              "seed": args.seed, "arm": args.arm, "object_set": settings.object_set, "max_failures": args.max_failures,
              **({"objects_dir": str(settings.objects_dir), "objects_scale": settings.objects_scale}
                 if settings.objects_dir is not None else {}),
              "weights": str(args.weights) if "grconvnet" in policies else None,
              "weights_sha256": sha256(args.weights) if "grconvnet" in policies else None,
              "average_half_turn": args.average_half_turn if "grconvnet" in policies else None,
              "calibration": str(args.calibration) if args.calibration is not None else None,
              "perturb": args.perturb, "workers": args.workers, "ray_address": args.ray_address}
    started, finished, deaths = time.perf_counter(), {}, {}  # deaths: key -> times its worker died
    if args.resume and (out / "results.json").exists():
        finished, deaths = resumable_runs(out / "results.json", header, keys)

    def results(complete: bool) -> dict:
        attempts = [a for key in keys for a in finished.get(key, [])]
        return {**header, "complete": complete, "runs_finished": len(finished),
                "wall_time_s": round(time.perf_counter() - started, 1),
                "worker_deaths": [{"policy": key[0], "run": key[1] - args.seed, "deaths": deaths[key]}
                                  for key in keys if key in deaths],
                "summary": summarize(attempts), "attempts": [dc.asdict(a) for a in attempts]}

    bar = tqdm(total=len(keys), initial=len(finished), desc=name, unit="run")

    def progress(key, attempts: list[Attempt]) -> None:
        finished[key] = attempts
        live = results(False)
        write_json(out / "results.json", live)
        bar.update(1)
        bar.set_postfix_str(" ".join(f"{p} {s['successes']}/{s['attempts']}" for p, s in live["summary"].items()))

    run = functools.partial(_run_viewed, settings, live=args.meshcat, record_to=out if args.record else None)
    def lost(key, error) -> list[Attempt]:  # a run whose worker crashed on every try: recorded, the rest go on
        return [simulation_failure(key[1] - args.seed, 0, key[0], error)]

    def rerun(key, count: int) -> None:  # said in the log now and in results.json with the run's attempts
        deaths[key] = count
        bar.write(f"{key[0]} run {key[1] - args.seed}: its worker process died (time {count}); running it again")

    todo = [key for key in keys if key not in finished]
    run_episodes(run, todo, workers=args.workers, ray_address=args.ray_address, progress=progress, lost=lost,
                 rerun=rerun)
    bar.close()
    final = results(True)
    write_json(out / "results.json", final)
    print(f"\n{'policy':<12}{'attempts':>9}{'successes':>10}{'pick success':>14}{'s/attempt':>11}")
    for policy, s in final["summary"].items():
        print(f"{policy:<12}{s['attempts']:>9}{s['successes']:>10}{100 * s['pick_success_rate']:>13.1f}%"
              f"{s['wall_s_per_attempt_median']:>11.2f}")
    for policy, s in final["summary"].items():
        print(f"{policy} outcomes: " + ", ".join(f"{k} {n}" for k, n in s["outcomes"].items())
              + (f"; {s['simulation_failures']} attempts lost to a failed simulation (not counted)"
                 if s["simulation_failures"] else "")
              + (f"; {s['recoveries']} failed simulations, {s['recovered']} recovered by a safe retry"
                 if s["recoveries"] else ""))
    print(f"results written to {out / 'results.json'}")
    return final

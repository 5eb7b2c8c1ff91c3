"""The grasping protocols' settings: their command-line flags, the picklable `RunSettings` every
run is rebuilt from, checked here before any worker starts, and the cell of one run."""

from __future__ import annotations

import argparse
import dataclasses as dc
from pathlib import Path

import numpy as np

from drake_manip.cli import add_earlier_results_flags, nonnegative_float, positive_float, positive_int
from drake_manip.models.weights import PRETRAINED_GRCONVNET
from drake_manip.objects import INSTALLED_MESH_SETS, MESH_SET, MESH_SETS, OBJECT_SETS
from drake_manip.parallel import TASKS_PER_WORKER, add_arguments, check_backend
from drake_manip.protocols.grasping import POLICIES
from drake_manip.scenario import load_scenario


DEFAULT_WEIGHTS = PRETRAINED_GRCONVNET
#: The shipped weights were chosen and measured with half-turn averaging (their model card).
DEFAULT_AVERAGE_HALF_TURN = True


def parser(description: str, *, objects: int, runs: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--objects", type=positive_int, default=objects,
                   help=f"objects per run (default {objects}; at most what the workspace holds side by side)")
    p.add_argument("--objects-max", type=positive_int, default=None, metavar="M",
                   help="draw each run's object count from --objects .. M, seeded by the run (default: --objects)")
    p.add_argument("--runs", type=positive_int, default=runs, help=f"runs (default {runs})")
    p.add_argument("--seed", type=int, default=0, help="base seed; run i uses seed + i")
    p.add_argument("--arm", choices=("ur5e", "baxter"), default="ur5e")
    p.add_argument("--object-set", default="household", choices=(*OBJECT_SETS, *INSTALLED_MESH_SETS),
                   help="object set (default household; pybullet_objects needs pip install 'drake-manip[pybullet]')")
    p.add_argument("--objects-dir", type=Path, default=None, metavar="DIR",
                   help="use the meshes in DIR (OBJ, STL, PLY, DAE, GLB) instead of --object-set; "
                        "see docs/your_data.md")
    p.add_argument("--objects-scale", type=positive_float, default=1.0, metavar="S",
                   help="scale of the --objects-dir meshes to metres (default 1; 0.001 for millimetres)")
    p.add_argument("--policy", choices=(*POLICIES, "both"), default="grconvnet",
                   help="grasp policy; 'both' runs GR-ConvNet and the baseline on the same seeds")
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS, help="GR-ConvNet safetensors file")
    p.add_argument("--resnet-weights", type=Path, default=None,
                   help="weights of the chapter-4 predictor that --policy resnet-uni|resnet-multi runs "
                        "(training/train_resnet_grasp.py; none is shipped: two ResNet-50s take about 200 MB)")
    p.add_argument("--average-half-turn", action=argparse.BooleanOptionalAction, default=DEFAULT_AVERAGE_HALF_TURN,
                   help="average GR-ConvNet's maps with those of the image turned 180 degrees (twice the "
                        "inference; default on, as the shipped weights were measured)")
    p.add_argument("--calibration", type=Path, default=None,
                   help="camera pose fitted by scenarios.calibration (default: the true pose)")
    p.add_argument("--perch", action="store_true",
                   help="lift-to-perch protocol (the real-robot one of section 5.6): success if the object is in "
                        "the air after a hold at the perch 15 cm above the grasp; no basket, no place")
    p.add_argument("--poses-per-object", type=positive_int, default=1, metavar="K",
                   help="runs i*K .. i*K+K-1 share one object set drawn with seed + i, each at its own pose "
                        "(default 1: a new draw per run)")
    p.add_argument("--max-failures", type=positive_int, default=10, help="failed attempts in a row that end a run")
    p.add_argument("--perturb", type=nonnegative_float, default=0.0, metavar="EPS",
                   help="move every drop pose by up to EPS (m and rad, seeded by the run's seed): the same "
                        "scenes with other contact histories, to show that results do not hinge on the last bit")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    add_earlier_results_flags(p, "OUT/results.json", "the runs already in OUT/results.json (same settings, any --runs)")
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
    perch: bool = False  # lift-to-perch success instead of the basket (`grasping.attempt_pick_and_place`)
    poses_per_object: int = 1  # runs sharing one object draw, each at its own pose
    objects_max: int | None = None  # each run's count drawn from objects .. objects_max (`run_object_count`)
    resnet_weights: Path | None = None  # the chapter-4 predictor of --policy resnet-uni|resnet-multi


def protocol_scenario(settings: RunSettings, seed: int):
    """The cell of the run seeded `seed`: the settings' arm, objects and drop box, with a basket
    unless the protocol is the perch one. The objects are drawn with the seed of the run's object
    (`poses_per_object` runs share it); the poses and the depth noise with `seed`."""
    scenario = load_scenario("baxter_bench" if settings.arm == "baxter" else "grasping_cell")
    if scenario.workspace.basket is None and not settings.perch:
        from drake_manip.scenario import BinConfig

        scenario.workspace.basket = BinConfig(name="basket", center_xy=[0.35, -0.62],
                                              inner_size=[0.25, 0.25, 0.1], wall=0.01)
    scenario.objects.set, scenario.objects.count = settings.object_set, run_object_count(settings, seed)
    if settings.objects_dir is not None:
        scenario.objects.meshes_dir, scenario.objects.scale = str(settings.objects_dir), settings.objects_scale
    scenario.objects.seed = settings.base_seed + (seed - settings.base_seed) // settings.poses_per_object
    scenario.objects.drop_box, scenario.camera.noise_seed = settings.clutter, seed
    return scenario


COUNT_STREAM = 4211  # second word of the seed [run seed, COUNT_STREAM] of a run's object count


def run_object_count(settings: RunSettings, seed: int) -> int:
    """The number of objects of the run seeded `seed`: `objects`, or a uniform draw from
    `objects` .. `objects_max` (the Baxter clutter runs of 10-15 objects), apart from the scene's draws."""
    if settings.objects_max is None:
        return settings.objects
    return int(np.random.default_rng([seed, COUNT_STREAM]).integers(settings.objects, settings.objects_max + 1))


def run_settings(args, objects_per_run: int, clutter: bool, out: Path) -> RunSettings:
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
        check_weights(args.weights)
    if args.policy.startswith("resnet-"):
        check_resnet_weights(args.resnet_weights, args.policy)
    X_WC = None
    if args.calibration is not None:
        from drake_manip.scenarios.calibration import load_calibrated_pose

        X_WC = load_calibrated_pose(args.calibration)
    meshes = args.objects_dir.resolve() if args.objects_dir is not None else None
    settings = RunSettings(arm=args.arm, object_set="meshes" if meshes else args.object_set, objects=objects_per_run,
                           clutter=clutter, base_seed=args.seed, max_failures=args.max_failures,
                           weights=args.weights.resolve(), average_half_turn=args.average_half_turn,
                           perturb=args.perturb, X_WC=X_WC, images=out.resolve() if args.save_images else None,
                           objects_dir=meshes, objects_scale=args.objects_scale, perch=args.perch,
                           poses_per_object=args.poses_per_object,
                           objects_max=args.objects_max if clutter else None,
                           resnet_weights=args.resnet_weights.resolve() if args.resnet_weights else None)
    if settings.objects_max is not None and settings.objects_max < objects_per_run:
        raise SystemExit(f"--objects-max {settings.objects_max} is below --objects {objects_per_run}")
    scenario = protocol_scenario(settings, args.seed)
    if settings.object_set in MESH_SETS:
        check_mesh_folder(scenario)
    workspace, most = scenario.workspace, settings.objects_max or objects_per_run
    if most > workspace.capacity():
        raise SystemExit(f"{'--objects-max' if settings.objects_max else '--objects'} {most}: the {args.arm} cell's workspace holds at most "
                         f"{workspace.capacity()} objects side by side")
    return settings


def check_mesh_folder(scenario) -> None:
    """Check, decompose and contact-check the scenario's meshes (its folder's or an installed set's)
    here, once, before any worker starts (workers then read them from the cache); SystemExit naming
    a bad file or field, or the missing package."""
    from drake_manip.mesh_objects import MeshFolder, MeshObjectError, prepare_folder
    from drake_manip.scenario import ScenarioError, validate

    try:
        validate(scenario, "--objects-dir" if scenario.objects.set == MESH_SET else "--object-set")
        prepare_folder(MeshFolder.of_scenario(scenario))
    except (MeshObjectError, ScenarioError) as e:
        raise SystemExit(str(e)) from None


def check_weights(path: Path) -> None:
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


def check_resnet_weights(path: Path | None, policy: str) -> None:
    """Load the chapter-4 predictor once here, so that a missing file or one of the other kind
    (uni for resnet-multi, or the reverse) is refused before any run starts, naming the file."""
    from drake_manip.models.resnet_grasp import load_grasp_model
    from drake_manip.models.weights import WeightsError

    if path is None or not path.exists():
        raise SystemExit(f"--policy {policy}: weights file {path} not found; train one with "
                         "training/train_resnet_grasp.py and pass --resnet-weights")
    try:
        model, _ = load_grasp_model(path)
    except WeightsError as e:
        raise SystemExit(f"--resnet-weights: {e}") from None
    if f"resnet-{model.config['kind']}" != policy:
        raise SystemExit(f"--resnet-weights {path} holds a {model.config['kind']}-modal predictor; "
                         f"--policy {policy} needs a {policy[7:]}-modal one")

"""Train RoManNet / PAC-RoManNet on a multi-step task env (dissertation, chapter 6), headless.

    python training/train_romannet.py --task clutter --iterations 300 --out runs/romannet_clutter \
        [--resume] [--reward base|tp|tpg] [--exploration egreedy|lae] [--network romannet|pac] \
        [--seed 0] [--num-objects 10] [--angle-exploration 0.25] [--checkpoint-every 25] \
        [--actors N [--ray-address ADDR]]
Writes to --out: checkpoint.safetensors + replay-NNNNNN.npz (every --checkpoint-every iterations
and at the end, atomically), romannet.safetensors with its model card romannet.md,
learning_curve.csv/.png and TensorBoard events (tensorboard/). `--resume` continues a killed run
from its last checkpoint with the stored settings (it loses at most one checkpoint interval and
starts a new episode); flags given with it must match the stored run, except `--candidate-inset`
and `--align-picks`, which change it from then on (announced, and kept in the checkpoint); `--iterations` is the
total to reach. See drake_manip.rl.trainer.

By default one process acts and learns in turn: one iteration is one env step and one learning
step. `--actors N` splits the two, Ape-X style (drake_manip.rl.actors, needs the [ray] extra): N
Ray actors, one CPU each, step envs of their own and send their transitions to this process, the
learner, which owns the prioritized replay, learns and checkpoints. An iteration is then one
learner update per transition received (--iterations counts transitions learnt from; those in
flight at the end are dropped). Actors refresh their weights and exploration state every
--sync-every steps of theirs and at each new episode. `--ray-address` as for the evaluation
commands: 'local' (default) starts a private cluster of N CPUs here, 'auto' or HOST:6379 joins a
cluster. A checkpoint resumes with or without actors.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import functools
import importlib.util
import json
import sys
from pathlib import Path

from drake_manip.checkpoint import CheckpointError, load_checkpoint
from drake_manip.cli import absolute_path, int_at_least, nonnegative_int, positive_int
from drake_manip.envs.arrangements import NUM_CASES
from drake_manip.live_results import exclusive, make_folder
from drake_manip.parallel import RAY_HINT
from drake_manip.rl.actors import SYNC_EVERY, ActorPool
from drake_manip.rl.replay import ReplayFileError
from drake_manip.rl.config import (
    ANGLE_HEADS, BOOTSTRAPS, EXPLORATIONS, NETWORKS, REWARDS, TASKS, RESUME_OVERRIDES, TrainConfig, stored_config,
)
from drake_manip.rl.trainer import CHECKPOINT, Trainer

#: Flags that set TrainConfig fields (same names); given with --resume they must match the stored run
#: (RESUME_OVERRIDES excepted).
CONFIG_FIELDS = [f.name for f in dc.fields(TrainConfig)]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--iterations", type=positive_int, required=True, help="total training iterations to reach")
    p.add_argument("--resume", action="store_true", help="continue the run saved in --out (if any)")
    p.add_argument("--checkpoint-every", type=positive_int, default=25)
    p.add_argument("--keep-every", type=nonnegative_int, default=250,
                   help="keep a copy of the weights every this many iterations, romannet_itNNNNNN.safetensors "
                        "(a multiple of --checkpoint-every; 0: none)")
    p.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads")
    p.add_argument("--overlap", action=argparse.BooleanOptionalAction, default=True,
                   help="without --actors: act in a second thread while the learner learns from the step before, "
                        "one update behind it (default); --no-overlap acts and learns in turn")
    p.add_argument("--device", default=None, help="torch device (default: cuda if present, else cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or per-iteration lines")
    p.add_argument("--actors", type=positive_int, default=None,
                   help="Ray actors stepping envs for this learner (default: none, one process acts and learns)")
    p.add_argument("--ray-address", default=None,
                   help="with --actors: 'local' (default) starts a cluster of --actors CPUs here; 'auto' or "
                        "HOST:6379 joins one started with `ray start`")
    p.add_argument("--sync-every", type=positive_int, default=SYNC_EVERY,
                   help=f"with --actors: steps an actor takes between weight refreshes (default {SYNC_EVERY})")
    # Run settings (TrainConfig): None means "the default", or with --resume "as stored".
    p.add_argument("--task", choices=TASKS)
    p.add_argument("--reward", choices=REWARDS)
    p.add_argument("--exploration", choices=EXPLORATIONS)
    p.add_argument("--network", choices=NETWORKS)
    p.add_argument("--seed", type=int)
    p.add_argument("--num-objects", type=positive_int, help="clutter objects, stacking cubes or suction items")
    p.add_argument("--object-set", help="object set of clutter / suction (default: the env's)")
    p.add_argument("--objects-dir", metavar="DIR", type=absolute_path,
                   help="clutter / suction: the meshes in DIR (OBJ, STL, PLY, DAE, GLB) instead of --object-set")
    p.add_argument("--case", type=int_at_least(1, NUM_CASES), help=f"arrangements case 1..{NUM_CASES}")
    p.add_argument("--goal-height", type=positive_int, help="stacking goal height")
    p.add_argument("--max-actions", type=positive_int, help="action cap per episode (default: the env's)")
    p.add_argument("--channels", type=positive_int, help="filters per net")
    p.add_argument("--blocks", type=positive_int, help="residual blocks per net")
    p.add_argument("--batch-size", type=positive_int)
    p.add_argument("--replay-capacity", type=positive_int)
    p.add_argument("--curve-window", type=positive_int, help="iterations of the rolling learning-curve means")
    p.add_argument("--angle-exploration", type=float,
                   help=f"probability of a uniformly drawn angle on a greedy action (default "
                        f"{TrainConfig.angle_exploration}; runs saved before it existed used 0)")
    p.add_argument("--angle-head", choices=ANGLE_HEADS,
                   help="'regression': an angle map per net, as the dissertation (default); 'bins': a Q map "
                        "per angle bin")
    p.add_argument("--bootstrap", choices=BOOTSTRAPS,
                   help="actions of the next state whose max Q a target takes: 'candidates' (those an action "
                        "could be chosen among, default) or 'all' (every pixel of the three maps; runs saved "
                        "before it existed used it)")
    p.add_argument("--candidate-inset", type=float, metavar="M",
                   help="picks and places only this far (m) inside an object's outline (default: the env's; "
                        "stacking 0.02, the other tasks 0)")
    p.add_argument("--align-picks", action=argparse.BooleanOptionalAction,
                   help="stacking: picks turn square to the cube's faces seen in depth instead of taking the "
                        "net's angle (default: the env's, BlockStacking.align_picks)")
    args = p.parse_args(argv)
    if args.align_picks and args.task not in (None, "stacking"):
        p.error(f"--align-picks is for --task stacking, not {args.task}")
    if args.actors is None and args.ray_address is not None:
        p.error("--ray-address needs --actors")
    if args.actors is not None and importlib.util.find_spec("ray") is None:
        p.error(f"--actors runs on Ray, which is not installed; {RAY_HINT}")
    return args


def make_trainer(args: argparse.Namespace) -> Trainer:
    """A new trainer from the flags, or with --resume the stored run (flags given must agree);
    --resume with no checkpoint in --out starts the run, so one command serves both."""
    given = {name: getattr(args, name) for name in CONFIG_FIELDS if getattr(args, name) is not None}
    kwargs = {"device": args.device, "threads": args.threads, "overlap": args.overlap}
    has_checkpoint = (args.out / CHECKPOINT).exists()
    if args.resume and has_checkpoint:
        try:
            state = load_checkpoint(args.out / CHECKPOINT)
        except CheckpointError as e:
            sys.exit(f"--resume: {e}")
        stored = dc.asdict(stored_config(state["config"]))
        conflicts = {k: (v, stored[k]) for k, v in given.items() if stored[k] != v}
        overrides = {k: given[k] for k in conflicts if k in RESUME_OVERRIDES}
        conflicts = {k: c for k, c in conflicts.items() if k not in overrides}
        if conflicts:
            sys.exit(f"--resume: flags differ from the stored run (given, stored): {conflicts}")
        for k, v in overrides.items():
            print(f"--resume: {k} changes from {stored[k]!r} to {v!r} from iteration {int(state['iteration'])} on",
                  flush=True)
        try:
            return Trainer.resume(args.out, overrides, **kwargs)
        except ReplayFileError as e:
            sys.exit(f"--resume: {e} (named by {args.out / CHECKPOINT})")
    if has_checkpoint:
        sys.exit(f"{args.out / CHECKPOINT} exists: pass --resume to continue it, or choose another --out")
    return Trainer(TrainConfig(**given), args.out, **kwargs)


def main(argv=None) -> dict:
    args = parse_args(argv)
    with exclusive(make_folder(args.out) / CHECKPOINT):  # one run per --out: no two writing its checkpoints
        return train(args)


def train(args: argparse.Namespace) -> dict:
    """`main` once --out is this invocation's: train (or resume), print and return the summary."""
    trainer = make_trainer(args)
    if trainer.iteration:
        print(f"resumed {args.out} at iteration {trainer.iteration} (a new episode starts)", flush=True)
    run = functools.partial(trainer.run, args.iterations, checkpoint_every=args.checkpoint_every,
                            progress=not args.no_progress, keep_every=args.keep_every or None)
    try:
        if args.actors is None:
            summary = run()
        else:
            with ActorPool(trainer, args.actors, ray_address=args.ray_address or "local",
                           sync_every=args.sync_every) as pool:
                summary = run(experience=pool.experience())
    finally:
        trainer.close()
    print(json.dumps({"iteration": trainer.iteration, **summary}, indent=2), flush=True)
    return summary


if __name__ == "__main__":
    main()

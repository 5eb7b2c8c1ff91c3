"""The grasp dataset formats and k-fold splits the GR-ConvNet training commands read: their flags
(`add_arguments`) and the datasets those flags name (`open_dataset`, `fold_of`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_manip.cli import int_at_least, nonnegative_int
from drake_manip.datasets.base import GraspDataset
from drake_manip.datasets.splits import MODES, Fold, kfold

FORMATS = ("cornell", "jacquard", "graspnet")


def open_dataset(fmt: str, root: Path | str, *, object_map: Path | None = None,
                 graspnet_camera: str = "kinect") -> GraspDataset:
    """The dataset under `root` in format `fmt` (one of FORMATS): Cornell (with `object_map`, its
    image-to-object file; without, each image is its own object), Jacquard, or every GraspNet scene
    found (split "all") seen by `graspnet_camera`."""
    if fmt == "cornell":
        from drake_manip.datasets.cornell import CornellDataset

        return CornellDataset(root, object_map)
    if object_map is not None:
        raise ValueError(f"an object map is a Cornell option; {fmt} names its objects itself")
    if fmt == "jacquard":
        from drake_manip.datasets.jacquard import JacquardDataset

        return JacquardDataset(root)
    if fmt == "graspnet":
        from drake_manip.datasets.graspnet import GraspNetDataset

        return GraspNetDataset(root, camera=graspnet_camera, split="all")
    raise ValueError(f"unknown dataset format {fmt!r}; expected one of {FORMATS}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The dataset format and k-fold split flags shared by train_grconvnet.py and evaluate_grconvnet.py."""
    p.add_argument("--format", choices=FORMATS, default="jacquard",
                   help="dataset layout (default jacquard, which the Drake-rendered sets use)")
    p.add_argument("--object-map", type=Path, default=None,
                   help="Cornell: file of '<image> <object>' lines, for true object-wise splits")
    p.add_argument("--graspnet-camera", choices=("kinect", "realsense"), default="kinect")
    p.add_argument("--split", choices=MODES, default=None,
                   help="k-fold split of one dataset, image-wise or object-wise: train on every fold but "
                        "--fold, validate (and evaluate) on --fold")
    p.add_argument("--folds", type=int_at_least(2), default=5, help="folds of --split (default 5)")
    p.add_argument("--fold", type=nonnegative_int, default=0, help="the held-out fold of --split, from 0")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the --split shuffle")


def dataset_of(args: argparse.Namespace, root: Path) -> GraspDataset:
    """The dataset under `root` in the format the flags give."""
    return open_dataset(args.format, root, object_map=args.object_map, graspnet_camera=args.graspnet_camera)


def fold_of(args: argparse.Namespace, dataset: GraspDataset) -> Fold:
    """The train / test indices of fold --fold of the --split the flags give."""
    if args.fold >= args.folds:
        raise ValueError(f"--fold {args.fold}: folds are numbered 0 to {args.folds - 1}")
    return kfold(dataset, args.folds, args.split, args.split_seed)[args.fold]


def split_record(args: argparse.Namespace) -> dict | None:
    """The split the flags give, as stored with the weights and metrics (None without --split)."""
    if args.split is None:
        return None
    return {"mode": args.split, "folds": args.folds, "fold": args.fold, "seed": args.split_seed}

"""Train a chapter-4 grasp predictor (uni-modal RGB / RGD, multi-modal ResNet-50 or VGG16) with its SVM baselines.

    python training/train_resnet_grasp.py --model multi --train data/single/folds --split object --fold 0 \
        --val data/single/val --out runs/resnet_multi_fold0
Two stages (dissertation, ch. 4): stage 1 trains the new fully connected layers on the frozen
backbone (SGD, lr 1e-3 uni / 6e-4 multi, decay 1e-6, momentum 0.9, batch 32, 30 / 50 epochs; the
uni-modal head's output bias starts at the training set's mean grasp, --output-bias);
stage 2 trains end to end, the rate cut on a plateau of the validation loss. The epoch kept is
chosen on --val; with --split the held-out --fold is scored once, at the end, with that epoch.
Linear-SVM baselines on the backbone's features: of the untrained backbone (what stage 1 sees)
and of the trained one (C chosen on --val). Checkpoints every epoch (`--resume` continues).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, DataLoader, Subset

sys.path.insert(0, str(Path(__file__).resolve().parent))

from train_grconvnet import workspace_crop  # noqa: E402

from drake_manip.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from drake_manip.cli import nonnegative_int, positive_float, positive_int  # noqa: E402
from drake_manip.datasets import formats  # noqa: E402
from drake_manip.live_results import check_fresh  # noqa: E402
from drake_manip.models.resnet_grasp import (  # noqa: E402
    CROP_SIZE,
    INPUT_SIZE,
    MultiModalGraspNet,
    UniModalGraspNet,
    load_grasp_model,
    save_grasp_model,
)
from drake_manip.models.resnet_grasp_training import (  # noqa: E402
    GraspImageSet,
    accuracy,
    calibrate_batch_norm,
    collate,
    evaluate,
    extract_features,
    fit_svm,
    sgd,
    start_at_mean,
    train_epoch,
    train_head,
)

MODELS = ("uni-rgb", "uni-rgd", "multi", "multi-vgg16")
#: Stage-1 learning rate and epochs of the dissertation, and the start of the head's output bias
#: (the multi-modal runs of docs/results.md started at zero), per model family.
STAGE1 = {"uni": (1e-3, 30, "mean"), "multi": (6e-4, 50, "zero")}
OUTPUT_BIASES = ("mean", "zero")


def make_model(name: str, dropout: float):
    if name.startswith("uni-"):
        return UniModalGraspNet(modality=name[4:], dropout=dropout)
    return MultiModalGraspNet(dropout=dropout, backbone="vgg16" if name == "multi-vgg16" else "resnet50")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", choices=MODELS, required=True)
    p.add_argument("--train", type=Path, nargs="+", required=True, help="training dataset roots (of --format)")
    p.add_argument("--val", type=Path, required=True,
                   help="validation dataset root (held-out objects): chooses the epoch and the SVM's C")
    p.add_argument("--out", type=Path, required=True, help="run folder: checkpoint, weights, summary.json")
    p.add_argument("--size", type=positive_int, default=INPUT_SIZE, help=f"network input side (default {INPUT_SIZE})")
    p.add_argument("--crop-size", type=positive_int, default=CROP_SIZE,
                   help=f"side of the object-centred square of the camera image (default {CROP_SIZE})")
    p.add_argument("--crop-preset", default="grasping_cell", help="cell whose workspace square is searched for the object")
    p.add_argument("--dropout", type=float, default=0.5)
    p.add_argument("--stage1-epochs", type=nonnegative_int, default=None, help="default 30 uni, 50 multi")
    p.add_argument("--stage1-lr", type=positive_float, default=None, help="default 1e-3 uni, 6e-4 multi")
    p.add_argument("--output-bias", choices=OUTPUT_BIASES, default=None,
                   help="start of the head's output bias: the mean training grasp or zero "
                        "(default mean uni, zero multi)")
    p.add_argument("--decay", type=float, default=1e-6, help="time-based learning-rate decay of stage 1")
    p.add_argument("--momentum", type=float, default=0.9)
    p.add_argument("--batch-size", type=positive_int, default=32, help="stage-1 batch")
    p.add_argument("--views", type=positive_int, default=4,
                   help="augmented views of each training image whose frozen-backbone features stage 1 trains on")
    p.add_argument("--stage2-epochs", type=nonnegative_int, default=10)
    p.add_argument("--stage2-lr", type=positive_float, default=1e-4,
                   help="stage-2 rate (default 1e-4: much lower than stage 1's, as the dissertation)")
    p.add_argument("--stage2-batch-size", type=positive_int, default=16)
    p.add_argument("--plateau-patience", type=nonnegative_int, default=1)
    p.add_argument("--plateau-factor", type=positive_float, default=0.1)
    p.add_argument("--svm-c", type=positive_float, nargs="+", default=[0.01, 0.1, 1.0],
                   help="C values of the linear SVMs, chosen on --val")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=positive_int, default=None, help="torch CPU threads")
    p.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    p.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.safetensors")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier --out/summary.json")
    formats.add_arguments(p)
    args = p.parse_args(argv)
    if args.split is not None and len(args.train) > 1:
        p.error("--split cuts one --train dataset into folds: give one --train")
    family = "uni" if args.model.startswith("uni") else "multi"
    lr, epochs, bias = STAGE1[family]
    args.stage1_lr = lr if args.stage1_lr is None else args.stage1_lr
    args.stage1_epochs = epochs if args.stage1_epochs is None else args.stage1_epochs
    args.output_bias = bias if args.output_bias is None else args.output_bias
    check_fresh(args.out / "summary.json", args.resume, args.overwrite)
    return args


def datasets(args):
    """(train, validation, test or None): --train (or all folds but --fold of it), --val, and --fold."""
    if args.split is None:
        return ConcatDataset([formats.dataset_of(args, r) for r in args.train]), formats.dataset_of(args, args.val), None
    dataset = formats.dataset_of(args, args.train[0])
    fold = formats.fold_of(args, dataset)
    return Subset(dataset, fold.train), formats.dataset_of(args, args.val), Subset(dataset, fold.test)


def svm_baseline(model, train: GraspImageSet, val: GraspImageSet, test: GraspImageSet | None, args,
                 train_features: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """Linear SVMs on `model`'s backbone features (those of --views draws of each training image,
    computed here unless given): C chosen on validation accuracy, then scored on test."""
    x_train, y_train = train_features or extract_features(model, train, args.views, args.batch_size)
    x_val, _ = extract_features(model, val, 1, args.batch_size)
    val_rects = [val[i][2] for i in range(len(val))]
    trials = []
    for C in args.svm_c:
        svm = fit_svm(x_train, y_train, C, args.seed)
        trials.append((accuracy(svm.predict(x_val), val_rects, args.size)["iou_0.25"], C, svm))
    best_val, C, svm = max(trials, key=lambda t: (t[0], -t[1]))
    result = {"C": C, "val_iou_0.25": best_val, "val_by_C": {str(c): a for a, c, _ in trials}}
    if test is not None:
        x_test, _ = extract_features(model, test, 1, args.batch_size)
        result["test"] = accuracy(svm.predict(x_test), [test[i][2] for i in range(len(test))], args.size)
    return result


def main(argv=None) -> dict:
    args = parse_args(argv)
    device = torch.device(args.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
    train_data, val_data, test_data = datasets(args)
    crop = workspace_crop(args.crop_preset)
    window = (crop.top, crop.left, crop.size)
    sets = {"size": args.size, "crop_size": args.crop_size}
    train = GraspImageSet(train_data, window, augment=True, seed=args.seed, **sets)
    val = GraspImageSet(val_data, window, **sets)
    test = GraspImageSet(test_data, window, **sets) if test_data is not None else None
    model = make_model(args.model, args.dropout).to(device)
    args.out.mkdir(parents=True, exist_ok=True)
    ckpt_path, best_path = args.out / "checkpoint.safetensors", args.out / "best.safetensors"
    state = {"stage1": None, "epoch": 0, "best": None, "history": [], "svm_untrained": None}
    optimizer_state = scheduler_state = None
    if args.resume and ckpt_path.exists():
        saved = load_checkpoint(ckpt_path)
        model.load_state_dict(saved.pop("model"))
        optimizer_state, scheduler_state = saved.pop("optimizer"), saved.pop("scheduler")
        state = {k: json.loads(v) for k, v in saved["state"].items()}
        print(f"resumed from {ckpt_path}: stage 1 {'done' if state['stage1'] else 'not done'}, "
              f"stage 2 epoch {state['epoch']}")
    val_loader = DataLoader(val, batch_size=args.batch_size, collate_fn=collate)
    metadata = {"trained_by": "training/train_resnet_grasp.py", "model": args.model, "seed": str(args.seed),
                "input_size": str(args.size), "crop_size": str(args.crop_size), "workspace_window": json.dumps(window),
                "train_data": " ".join(map(str, args.train)), "val_data": str(args.val), "dataset_format": args.format,
                "split": json.dumps(formats.split_record(args))}
    if state["stage1"] is None:
        t0 = time.perf_counter()
        train.epoch = 0
        calibrate_batch_norm(model, DataLoader(train, batch_size=args.batch_size, collate_fn=collate), device)
        features, targets = extract_features(model, train, args.views, args.batch_size, device)
        if args.output_bias == "mean":
            start_at_mean(model, targets)
        losses = train_head(model, features, targets, epochs=args.stage1_epochs, lr=args.stage1_lr, decay=args.decay,
                            momentum=args.momentum, batch_size=args.batch_size, seed=args.seed)
        state["stage1"] = {"train_loss": losses, "val": evaluate(model, val_loader, device),
                           "seconds": time.perf_counter() - t0}
        print("stage 1", json.dumps(state["stage1"]["val"]))
        state["best"] = {**state["stage1"]["val"], "epoch": 0}  # stage 2 must beat it on validation
        state["svm_untrained"] = svm_baseline(model, train, val, test, args, (features, targets))
        print("SVM on the untrained backbone's features", json.dumps(state["svm_untrained"]))
        save_grasp_model(model, best_path, {**metadata, "epoch": "0"})
    optimizer = sgd(model.parameters(), args.stage2_lr, args.momentum)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=args.plateau_factor,
                                                           patience=args.plateau_patience)
    if optimizer_state is not None:
        optimizer.load_state_dict(optimizer_state)
        scheduler.load_state_dict(scheduler_state)

    def save_state():
        save_checkpoint(ckpt_path, {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                                    "scheduler": scheduler.state_dict(),
                                    "state": {k: json.dumps(v) for k, v in state.items()}})

    if optimizer_state is None:
        save_state()
    for epoch in range(state["epoch"], args.stage2_epochs):
        train.epoch = args.views + epoch  # stage-1 views were epochs 0..views-1
        loader = DataLoader(train, batch_size=args.stage2_batch_size, shuffle=True, collate_fn=collate, drop_last=True,
                            generator=torch.Generator().manual_seed(args.seed * 1000 + epoch))
        t0 = time.perf_counter()
        loss = train_epoch(model, loader, optimizer, device, desc=f"stage 2 epoch {epoch + 1}/{args.stage2_epochs}")
        metrics = evaluate(model, val_loader, device)
        scheduler.step(metrics["loss"])
        metrics.update(epoch=epoch + 1, train_loss=loss, lr=optimizer.param_groups[0]["lr"],
                       seconds=time.perf_counter() - t0)
        state["history"].append(metrics)
        print(json.dumps(metrics))
        if state["best"] is None or (metrics["iou_0.25"], -metrics["loss"]) > (state["best"]["iou_0.25"],
                                                                                -state["best"]["loss"]):
            state["best"] = metrics
            save_grasp_model(model, best_path, {**metadata, "epoch": str(epoch + 1),
                                                "val_iou_0.25": f"{metrics['iou_0.25']:.4f}"})
        state["epoch"] = epoch + 1
        save_state()
    best_model, _ = load_grasp_model(best_path, device)
    summary = {"command": " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]), "model": args.model,
               "format": args.format, "split": formats.split_record(args), "size": args.size,
               "crop_size": args.crop_size,
               "stage1_settings": {"lr": args.stage1_lr, "epochs": args.stage1_epochs, "output_bias": args.output_bias},
               "train_images": len(train), "val_images": len(val),
               "test_images": len(test) if test is not None else None, **state,
               "svm_trained": svm_baseline(best_model, train, val, test, args)}
    if test is not None:
        summary["test"] = evaluate(best_model, DataLoader(test, batch_size=args.batch_size, collate_fn=collate), device)
    print("SVM on the trained backbone's features", json.dumps(summary["svm_trained"]))
    print("held-out fold", json.dumps(summary.get("test")))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()

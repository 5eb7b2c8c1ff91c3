"""Train GR-ConvNet (v1 or v2) on a grasp dataset: Drake-rendered, Cornell, Jacquard or GraspNet.

    python training/train_grconvnet.py --train data/synthetic/train --val data/synthetic/test \
        --out runs/grconvnet_v2 --epochs 20
    python training/train_grconvnet.py --format cornell --train data/cornell --split object --fold 0 \
        --out runs/cornell_fold0
With --split, one dataset is cut into --folds folds (image-wise or object-wise) and --fold is held
out for validation. Checkpoints every epoch (atomic; `--resume` continues), TensorBoard logs in --out, the best model
by validation IoU accuracy saved as safetensors with a model card beside it.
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
from tqdm import tqdm

from drake_manip.checkpoint import load_checkpoint, save_checkpoint
from drake_manip.datasets import formats
from drake_manip.models.grconvnet import GRConvNet, compute_loss
from drake_manip.models.grconvnet_training import (
    CropSpec,
    GraspTrainingSet,
    collate,
    evaluate,
    learning_rate,
    make_optimizer,
    set_lr,
)
from drake_manip.models.weights import load_grconvnet, save_weights


#: --crop-preset value for the largest centred square of the images (real datasets' cameras).
CENTRE_CROP = "centre"


def workspace_crop(preset: str, dataset=None) -> CropSpec:
    """The image square the grasp detector uses in that preset's cell (station.image_crop), or
    with CENTRE_CROP the largest centred square of the dataset's first image."""
    if preset == CENTRE_CROP:
        height, width = dataset[0].shape
        size = min(height, width)
        return CropSpec((height - size) // 2, (width - size) // 2, size)
    from drake_manip.scenario import load_scenario
    from drake_manip.station import build_station

    scenario = load_scenario(preset)
    scenario.objects.count = 0
    return CropSpec(*build_station(scenario).image_crop())


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", type=Path, nargs="+", required=True,
                   help="training dataset roots (of --format); several are concatenated")
    p.add_argument("--val", type=Path, default=None,
                   help="validation dataset root (held-out objects); not with --split, which holds out a fold")
    p.add_argument("--out", type=Path, required=True, help="run folder: checkpoints, logs, weights")
    p.add_argument("--version", type=int, choices=(1, 2), default=2)
    p.add_argument("--channels", type=int, default=32, help="filters k (32 in the dissertation)")
    p.add_argument("--dropout", type=float, default=0.1)
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--lr", type=float, default=None,
                   help="peak learning rate (default: the dissertation's 1e-3 for v1, 1e-4 for v2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--crop-preset", default=None,
                   help=f"cell whose camera crop the model sees, or '{CENTRE_CROP}': the largest centred square "
                        f"(default: grasping_cell for --format jacquard, {CENTRE_CROP} for the others)")
    p.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.safetensors")
    p.add_argument("--init", type=Path, default=None,
                   help="start from these weights (fine-tuning; their architecture overrides --version, "
                        "--channels and --dropout)")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    p.add_argument("--export", type=Path, default=None,
                   help="also copy the best weights here, with a model card (FILE.md) beside them")
    formats.add_arguments(p)
    args = p.parse_args(argv)
    if args.split is not None and (args.val is not None or len(args.train) > 1):
        p.error("--split cuts one --train dataset into folds and validates on --fold: give no --val")
    if args.split is None and args.val is None:
        p.error("--val is required without --split")
    if args.crop_preset is None:
        args.crop_preset = "grasping_cell" if args.format == "jacquard" else CENTRE_CROP
    return args


def datasets(args):
    """(training, validation) datasets: --train and --val, or fold --fold of --split and the rest."""
    if args.split is None:
        train = ConcatDataset([formats.dataset_of(args, root) for root in args.train])
        return train, formats.dataset_of(args, args.val)
    dataset = formats.dataset_of(args, args.train[0])
    fold = formats.fold_of(args, dataset)
    return Subset(dataset, fold.train), Subset(dataset, fold.test)


def main(argv=None) -> dict:
    args = parse_args(argv)
    lr = args.lr if args.lr is not None else (1e-3 if args.version == 1 else 1e-4)
    device = torch.device(args.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
    train_data, val_data = datasets(args)
    crop = workspace_crop(args.crop_preset, train_data)
    train_set = GraspTrainingSet(train_data, crop, augment=True, seed=args.seed)
    val_set = GraspTrainingSet(val_data, crop)
    if args.init is not None:
        model = load_grconvnet(args.init, device)
        args.version, args.channels, args.dropout = model.version, model.channels, model.dropout
    else:
        model = GRConvNet(4, args.channels, args.version, args.dropout if args.version == 2 else 0.0).to(device)
    optimizer = make_optimizer(model, args.version, lr)
    args.out.mkdir(parents=True, exist_ok=True)
    ckpt_path = args.out / "checkpoint.safetensors"
    start_epoch, step, best, history = 0, 0, -1.0, []
    if args.resume and ckpt_path.exists():
        state = load_checkpoint(ckpt_path)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        start_epoch, step, best, history = state["epoch"], state["step"], state["best"], state["history"]
        torch.set_rng_state(state["torch_rng"])
        print(f"resumed from {ckpt_path} at epoch {start_epoch}")
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(args.out / "tensorboard"))
    total_steps = args.epochs * max(1, len(train_set) // args.batch_size)
    val_loader = DataLoader(val_set, batch_size=args.batch_size, collate_fn=collate)
    for epoch in range(start_epoch, args.epochs):
        train_set.epoch = epoch
        loader = DataLoader(train_set, batch_size=args.batch_size, shuffle=True, collate_fn=collate,
                            generator=torch.Generator().manual_seed(args.seed * 1000 + epoch), drop_last=True)
        model.train()
        t0, seen = time.perf_counter(), 0
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{args.epochs}", unit="batch")
        for x, y, _ in bar:
            set_lr(optimizer, learning_rate(step, total_steps, lr, args.version))
            loss, parts = compute_loss(model(x.to(device)), y.to(device).split(1, dim=1))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            step += 1
            seen += len(x)
            loss_value = loss.item()
            writer.add_scalar("train/loss", loss_value, step)
            for name, value in parts.items():
                writer.add_scalar(f"train/loss_{name}", float(value), step)
            bar.set_postfix(loss=f"{loss_value:.4f}")
        throughput = seen / (time.perf_counter() - t0)
        metrics = evaluate(model, val_loader, device)
        metrics.update(epoch=epoch + 1, samples_per_s=throughput, lr=optimizer.param_groups[0]["lr"])
        history.append(metrics)
        for key, value in metrics.items():
            writer.add_scalar(f"val/{key}", value, epoch + 1)
        print(json.dumps(metrics))
        if metrics["iou_0.25"] > best:
            best = metrics["iou_0.25"]
            save_weights(model, args.out / "best.safetensors", {
                "trained_by": "training/train_grconvnet.py", "epoch": str(epoch + 1),
                "val_iou_0.25": f"{best:.4f}", "train_data": " ".join(map(str, args.train)), "seed": str(args.seed),
                "input_crop": json.dumps([crop.top, crop.left, crop.size]), "dataset_format": args.format,
                "split": json.dumps(formats.split_record(args))})
        save_checkpoint(ckpt_path, {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                                    "epoch": epoch + 1, "step": step, "best": best, "history": history,
                                    "torch_rng": torch.get_rng_state()})
    writer.close()
    summary = {"command": " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]),
               "format": args.format, "split": formats.split_record(args), "train_images": len(train_set),
               "val_images": len(val_set), "best_val_iou_0.25": best, "history": history}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    if args.export is not None:
        export(args, summary)
    return summary


def export(args, summary: dict) -> None:
    """Copy best.safetensors to `--export` and write its model card (command, data, metrics)."""
    import shutil

    args.export.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(args.out / "best.safetensors", args.export)
    data = {}
    for split, root in [*((f"train {r}", r) for r in args.train), *((("val", args.val),) if args.val else ())]:
        path = Path(root) / "summary.json"
        if path.exists():
            info = json.loads(path.read_text())
            data[split] = {k: info[k] for k in ("split", "object_seed_range", "scenes", "grasps", "physical_check")
                           if k in info}
    best = max(summary["history"], key=lambda h: h["iou_0.25"])
    lines = [
        f"# {args.export.name}",
        "",
        f"GR-ConvNet v{args.version}, RGB-D input (depth, R, G, B), k = {args.channels}, "
        f"dropout {args.dropout if args.version == 2 else 0.0}, trained by `training/train_grconvnet.py`.",
        "",
        "## Command",
        "",
        f"    {summary['command']}",
        "",
        f"Seed {args.seed}; {args.epochs} epochs, batch {args.batch_size}; input crop of the "
        f"`{args.crop_preset}` camera.",
        "",
        "## Data",
        "",
        data_line(args),
        "",
        "```json",
        json.dumps(data, indent=2),
        "```",
        "",
        "## Validation metrics (best epoch)",
        "",
        "| epoch | IoU 0.25 | IoU 0.30 | IoU 0.35 | IoU 0.40 |",
        "|---|---|---|---|---|",
        f"| {best['epoch']} | {100 * best['iou_0.25']:.1f} % | {100 * best['iou_0.30']:.1f} % | "
        f"{100 * best['iou_0.35']:.1f} % | {100 * best['iou_0.40']:.1f} % |",
        "",
        "Per-epoch history: `summary.json` of the run folder.",
    ]
    args.export.with_suffix(".md").write_text("\n".join(lines) + "\n")


def data_line(args) -> str:
    """The model card's sentence on the training and validation data."""
    roots = ", ".join(f"`{r}`" for r in args.train)
    kind = ("Drake-rendered grasp datasets (Jacquard format, `training/render_grasp_dataset.py`)"
            if args.format == "jacquard" else f"{args.format} format datasets")
    if args.split is not None:
        return (f"{kind}: `{args.train[0]}`, {args.split}-wise {args.folds}-fold split (seed {args.split_seed}), "
                f"fold {args.fold} held out for validation.")
    return f"{kind}: train {roots}, validation (held-out objects) `{args.val}`."


if __name__ == "__main__":
    main()

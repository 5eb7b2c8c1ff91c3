"""GR-ConvNet benchmark: inference latency per 224² RGB-D frame (batch 1) for each inference
backend, and training throughput (samples/s, batch 8, v2 Ranger recipe) for k = 32 and k = 16.

    python benchmarks/grconvnet.py [--channels 32] [--repeats 20] [--threads N] [--out benchmarks/results]
Baseline in the same run: plain eager fp32; the backends are timed in turn within each repeat, so
that a load that comes and goes on the shared cores touches all of them alike. Build time
(folding, export, compilation, first call) is reported apart from latency; ``min_ms``, the frame
least disturbed by other work, is the closest to what a quiet machine gives. CUDA rows when present.
Target on 2 cores: <= 40 ms per frame for k = 32 (plain eager about 110 ms on a quiet machine).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.models.grconvnet import INPUT_SIZE, GRConvNet, compute_loss  # noqa: E402
from drake_manip.models.grconvnet_training import make_optimizer  # noqa: E402
from drake_manip.models.optimize import (  # noqa: E402
    BACKENDS,
    bf16_available,
    onnx_available,
    optimize_for_inference,
    preferred_backend,
)

TRAIN_CHANNELS = (32, 16)
TRAIN_BATCH = 8


def _devices() -> list[torch.device]:
    return [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])


def _backends(device: torch.device) -> list[str]:
    """The concrete backends that can run on ``device`` here (eager first: the baseline)."""
    names = [b for b in BACKENDS if b != "auto"]
    if device.type != "cpu" or not onnx_available():
        names.remove("onnx")
    if not bf16_available(device):
        names.remove("bf16")
    return names


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def _model(channels: int, device: torch.device) -> GRConvNet:
    """A v2 model with non-trivial batch-norm statistics (two training-mode passes), so that
    folding has something to fold and the error column means something."""
    torch.manual_seed(0)
    model = GRConvNet(channels=channels).to(device)
    with torch.no_grad():
        for _ in range(2):
            model(torch.randn(2, model.in_channels, INPUT_SIZE, INPUT_SIZE, device=device))
    return model.eval()


def measure_latency(channels: int, repeats: int, device: torch.device) -> list[dict]:
    """One row per backend: build time, latency median and spread, speed-up and error vs eager."""
    model = _model(channels, device)
    x = torch.randn(1, model.in_channels, INPUT_SIZE, INPUT_SIZE, device=device)
    runs, rows = {}, []
    for backend in _backends(device):
        start = time.perf_counter()
        try:
            runs[backend] = optimize_for_inference(model, backend)
        except Exception as error:  # e.g. no C++ compiler or Triton for torch.compile
            rows.append({"device": device.type, "backend": backend, "channels": channels, "error": repr(error)})
            continue
        _sync(device)
        rows.append({"device": device.type, "backend": backend, "channels": channels,
                     "build_s": time.perf_counter() - start})
    reference = torch.cat(runs["eager"](x), dim=1)
    times = {backend: [] for backend in runs}
    for _ in range(repeats):
        for backend, run in runs.items():
            _sync(device)
            start = time.perf_counter()
            run(x)
            _sync(device)
            times[backend].append(1e3 * (time.perf_counter() - start))
    eager_ms = float(np.median(times["eager"]))
    for row in rows:
        if row["backend"] in runs:
            t = times[row["backend"]]
            error = (torch.cat(runs[row["backend"]](x), dim=1) - reference).abs().max()
            row.update(median_ms=float(np.median(t)), min_ms=float(np.min(t)), p10_ms=float(np.percentile(t, 10)),
                       p90_ms=float(np.percentile(t, 90)), vs_eager=eager_ms / float(np.median(t)),
                       max_abs_err=float(error), max_abs_out=float(reference.abs().max()))
    return rows


def measure_training(channels: int, steps: int, device: torch.device) -> dict:
    """Samples/s of full training steps (forward, loss, backward, Ranger step), batch 8."""
    torch.manual_seed(0)
    model = GRConvNet(channels=channels, version=2).to(device).train()
    optimizer = make_optimizer(model, 2, 1e-4)
    x = torch.randn(TRAIN_BATCH, model.in_channels, INPUT_SIZE, INPUT_SIZE, device=device)
    target = torch.rand(TRAIN_BATCH, 4, INPUT_SIZE, INPUT_SIZE, device=device).split(1, dim=1)

    def step():
        loss, _ = compute_loss(model(x), target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step()  # warm-up: allocator, oneDNN / cuDNN kernel selection
    _sync(device)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    _sync(device)
    seconds = time.perf_counter() - start
    return {"device": device.type, "backend": "train v2 Ranger", "channels": channels, "batch": TRAIN_BATCH,
            "samples_per_s": TRAIN_BATCH * steps / seconds, "step_ms": 1e3 * seconds / steps}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--channels", type=int, default=32, help="k of the inference model")
    parser.add_argument("--repeats", type=int, default=20, help="timed frames per backend")
    parser.add_argument("--train-steps", type=int, default=5, help="timed training steps per k (0: skip)")
    parser.add_argument("--threads", type=int, help="intra-op threads of torch and ONNX Runtime (default: torch's)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    load_before = os.getloadavg()
    rows = []
    for device in _devices():
        rows += measure_latency(args.channels, args.repeats, device)
        if args.train_steps:
            rows += [measure_training(k, args.train_steps, device) for k in TRAIN_CHANNELS]
    notes = {
        "target": "<= 40 ms per frame for k = 32 on 2 CPU cores",
        "torch": torch.__version__, "threads": torch.get_num_threads(),
        "onnxruntime": __import__("onnxruntime").__version__ if onnx_available() else None,
        "auto": {device.type: preferred_backend(device) for device in _devices()},
        "load_average_1_5_15_before": load_before, "load_average_1_5_15_after": os.getloadavg(),
        "cuda": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
    }
    write_report("grconvnet", rows, args.out, notes)
    print(f"load average (1, 5, 15 min) before {load_before}, after {notes['load_average_1_5_15_after']}")


if __name__ == "__main__":
    main()

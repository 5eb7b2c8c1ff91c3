"""RoManNet benchmark: env steps per second, Q-map inference, training iterations per hour, replay memory.

    python benchmarks/rl.py [--out benchmarks/results] [--steps 3] [--reps 5]
- env: ClutterRemoval with 10 toy blocks (the training env); uniformly random actions (most are
  skipped: nothing within reach) and greedy actions of the untrained net among the candidates
  (executed motions), steps per second of each;
- inference: ms per observation for PushNet, PickNet and PlaceNet alone, all three (RoManNet) and
  PAC-RoManNet, at 1 and 2 torch threads in the same run (speed-up = t(1) / t(2));
- training: iterations per hour of the real loop (act, env step, learn on a batch, priorities,
  explorer) and of its learn step alone;
- replay: bytes per 1,000 transitions in memory (RoManNet and PAC-RoManNet) and on disk (.npz).
The default run takes about a minute or two on 2 shared cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import torch  # noqa: E402
from _report import write_report  # noqa: E402

from drake_manip.models.romannet import PRIMITIVES, RoManNet, heightmap_to_tensor  # noqa: E402
from drake_manip.rl.acting import act_and_step  # noqa: E402
from drake_manip.rl.config import TrainConfig  # noqa: E402
from drake_manip.rl.replay import RankBasedReplay  # noqa: E402
from drake_manip.rl.trainer import Trainer  # noqa: E402


def timed(fn, reps: int) -> float:
    """Median seconds of `fn()` over `reps` calls, after one warm-up call (the median: the cores are
    shared, and a teammate's burst should not move the figure)."""
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure_env(trainer: Trainer, steps: int, rng: np.random.Generator) -> list[dict]:
    """Steps per second of the training env under random and greedy actions."""
    env, rows = trainer.env, []
    obs, info = env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(rng.integers(env.action_space.nvec))
        if terminated or truncated:
            obs, info = env.reset(seed=1)
    wall = time.perf_counter() - t0
    rows.append({"measure": "env steps, uniform random actions", "value": steps / wall, "unit": "steps/s",
                 "detail": f"{steps} steps, mean {wall / steps:.2f} s (unreachable ones are skipped)"})
    obs, info = env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, obs, terminated, truncated, info = act_and_step(env, trainer.agent, obs, info)
        if terminated or truncated:
            obs, info = env.reset(seed=1)
    wall = time.perf_counter() - t0
    rows.append({"measure": "env steps, greedy among candidates", "value": steps / wall, "unit": "steps/s",
                 "detail": f"{steps} steps, mean {wall / steps:.2f} s, net inference included"})
    return rows


def measure_inference(reps: int) -> list[dict]:
    """ms per 224×224 observation of each net and of the full models, at 1 and 2 threads."""
    torch.manual_seed(0)
    romannet, pac = RoManNet(16).eval(), RoManNet(16, pac=True).eval()
    rng = np.random.default_rng(0)
    x = heightmap_to_tensor(rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
                            (rng.random((224, 224)) * 0.1).astype(np.float32))
    prev = torch.zeros((1, 1, 224, 224))
    cases = {f"{p.capitalize()}Net": (lambda p=p: romannet.forward_primitive(p, x)) for p in PRIMITIVES}
    cases["RoManNet (3 nets)"] = lambda: romannet(x)
    cases["PAC-RoManNet (3 nets)"] = lambda: pac(x, prev)
    threads, rows = torch.get_num_threads(), []
    try:
        for name, fn in cases.items():
            ms = {}
            for n in (1, 2):
                torch.set_num_threads(n)
                with torch.no_grad():
                    ms[n] = 1000 * timed(fn, reps)
            rows.append({"measure": f"Q maps, {name}", "value": ms[1], "unit": "ms/obs (1 thread)",
                         "ms_2_threads": ms[2], "speedup_2_threads": ms[1] / ms[2],
                         "detail": f"channels 16, blocks 2, median of {reps}"})
    finally:
        torch.set_num_threads(threads)
    return rows


def measure_training(trainer: Trainer, iterations: int, reps: int, rng: np.random.Generator) -> list[dict]:
    """Iterations per hour of the loop and of its learn step (batch of the default size); one
    untimed iteration first, which resets the env (drops and settles the objects)."""
    trainer.step()
    t0 = time.perf_counter()
    for _ in range(iterations):
        trainer.step()
    per_iteration = (time.perf_counter() - t0) / iterations
    batch_size = trainer.config.batch_size
    learn = timed(lambda: trainer.agent.learn(trainer.replay.sample(batch_size, rng)), reps)
    return [
        {"measure": "training iterations (env step + learn)", "value": 3600 / per_iteration, "unit": "iterations/h",
         "detail": f"{iterations} iterations, mean {per_iteration:.2f} s each, batch {batch_size}, 1 thread"},
        {"measure": "learn step alone", "value": 3600 / learn, "unit": "steps/h",
         "detail": f"{learn:.2f} s per batch of {batch_size} (targets, loss, SGD)"},
    ]


def measure_replay(trainer: Trainer) -> list[dict]:
    """Replay bytes per 1,000 transitions in memory and on disk (from the transitions stored so far)."""
    rows = [{"measure": f"replay memory, {name}", "value": RankBasedReplay(1, with_prev_q=pac).bytes_per_transition
             * 1000 / 2**20, "unit": "MiB/1000 transitions", "detail": "preallocated arrays and priorities"}
            for name, pac in (("RoManNet", False), ("PAC-RoManNet", True))]
    with tempfile.TemporaryDirectory() as tmp:
        size = trainer.replay.save(Path(tmp) / "replay.npz").stat().st_size
    n = len(trainer.replay)
    rows.append({"measure": "replay on disk (.npz), RoManNet", "value": size / n * 1000 / 2**20,
                 "unit": "MiB/1000 transitions", "detail": f"compressed npz of {n} transitions, scaled"})
    return rows


def main(argv=None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    p.add_argument("--steps", type=int, default=3, help="env steps and training iterations to time")
    p.add_argument("--reps", type=int, default=5, help="repetitions of each inference / learn timing")
    args = p.parse_args(argv)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        trainer = Trainer(TrainConfig(), out, command="benchmarks/rl.py")  # clutter, 10 toy blocks, 1 thread
        build = time.perf_counter() - t0
        try:
            rows = [{"measure": "trainer + env build", "value": build, "unit": "s",
                     "detail": "ClutterRemoval(10 toy blocks), RoManNet(16), replay"}]
            rows += measure_env(trainer, args.steps, rng)
            rows += measure_training(trainer, args.steps, args.reps, rng)
            rows += measure_replay(trainer)
        finally:
            trainer.close()
    rows += measure_inference(args.reps)
    notes = {"cpu_threads_available": os.cpu_count(), "torch": torch.__version__,
             "load_average_1min": os.getloadavg()[0], "cuda": torch.cuda.is_available()}
    return write_report("rl", rows, args.out, notes)


if __name__ == "__main__":
    main()

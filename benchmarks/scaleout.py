"""Scale-out benchmark: isolated-object episodes (baseline policy) per minute with 1 and 2 workers,
in-process, in spawned local processes, and on a local Ray cluster; and RoManNet training
transitions per minute in one process and with 1 and 2 Ray actors.

    python benchmarks/scaleout.py [--episodes 12] [--transitions 12] [--out benchmarks/results]
Evaluation: baseline in the same run, the in-process, one-worker run of the same seeds; every other
row must reproduce its attempts exactly (`identical`). `episodes_per_min` counts the whole run,
worker start-up included (each worker imports Drake and builds its own diagrams);
`warm_episodes_per_min` counts only the episodes finished after every worker delivered its first one.

Training (the default TrainConfig: clutter, 10 toy blocks, RoManNet 16 channels, batch 4): the
learner does one update per transition (drake_manip.rl.actors), so transitions per minute are
iterations per minute. Baseline in the same run, the single-process trainer (act, then learn);
`transitions_per_min` counts from the start (actors' start-up included), `warm_transitions_per_min`
from the first transition received to the last.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import functools
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import write_report  # noqa: E402

from drake_manip.parallel import run_episodes  # noqa: E402
from drake_manip.protocols.results import outcomes  # noqa: E402
from drake_manip.protocols.runner import run_one  # noqa: E402
from drake_manip.protocols.settings import DEFAULT_WEIGHTS, RunSettings  # noqa: E402
from drake_manip.rl.actors import ActorPool  # noqa: E402
from drake_manip.rl.config import TrainConfig  # noqa: E402
from drake_manip.rl.trainer import Trainer  # noqa: E402

HAS_RAY = importlib.util.find_spec("ray") is not None
BACKENDS = [("in-process", 1, None), ("processes", 2, None), ("ray local", 1, "local"), ("ray local", 2, "local")]


def measure(episodes: int, seed: int) -> list[dict]:
    settings = RunSettings(arm="ur5e", object_set="household", objects=1, clutter=False, base_seed=seed,
                           max_failures=10, weights=DEFAULT_WEIGHTS, X_WC=None, images=None)
    keys = [("baseline", seed + i) for i in range(episodes)]
    rows, reference = [], None
    for backend, workers, address in BACKENDS:
        if address is not None and not HAS_RAY:
            continue
        done_at, t0 = [], time.perf_counter()
        runs = run_episodes(functools.partial(run_one, settings), keys, workers=workers, ray_address=address,
                            progress=lambda key, attempts: done_at.append(time.perf_counter() - t0))
        attempts = outcomes({"attempts": [dc.asdict(a) for run in runs for a in run]})
        reference = reference or attempts
        warm = done_at[-1] - done_at[workers - 1]
        rows.append({"backend": backend, "workers": workers, "episodes": episodes, "wall_s": done_at[-1],
                     "first_result_s": done_at[0], "episodes_per_min": 60 * episodes / done_at[-1],
                     "warm_episodes_per_min": 60 * (episodes - workers) / warm if warm > 0 else None,
                     "speedup": rows[0]["wall_s"] / done_at[-1] if rows else 1.0,
                     "identical": attempts == reference})
    return rows


def measure_training(transitions: int, seed: int, actors: tuple[int, ...]) -> list[dict]:
    """Transitions learnt per minute by the single-process trainer and with each count of `actors`."""
    rows = []
    for count in (None, *actors):
        with tempfile.TemporaryDirectory() as out:
            trainer = Trainer(TrainConfig(seed=seed), out, command="benchmarks/scaleout.py")
            arrivals, t0 = [], time.perf_counter()

            def timed(steps):
                for item in steps:
                    arrivals.append(time.perf_counter() - t0)
                    yield item
            try:
                if count is None:
                    trainer.run(transitions, checkpoint_every=transitions, progress=False,
                                experience=timed(iter(trainer.act, None)))
                else:
                    with ActorPool(trainer, count) as pool:
                        trainer.run(transitions, checkpoint_every=transitions, progress=False,
                                    experience=timed(pool.experience()))
            finally:
                trainer.close()
        n, warm = trainer.iteration, arrivals[-1] - arrivals[0]
        rows.append({"backend": "trainer, in-process" if count is None else "trainer, ray actors",
                     "workers": count or 1, "transitions": n, "wall_s": arrivals[-1],
                     "first_result_s": arrivals[0], "transitions_per_min": 60 * n / arrivals[-1],
                     "warm_transitions_per_min": 60 * (n - 1) / warm if warm > 0 else None,
                     "speedup": rows[0]["wall_s"] / arrivals[-1] if rows else 1.0})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--transitions", type=int, default=12, help="training transitions per trainer row")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    rows = measure(args.episodes, args.seed)
    rows += measure_training(args.transitions, args.seed, (1, 2) if HAS_RAY else ())
    write_report("scaleout", rows, args.out,
                 {"protocol": "isolated, household objects, baseline policy, UR5e",
                  "cpus": os.cpu_count(), "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
                  "training": "TrainConfig defaults: clutter, 10 toy blocks, RoManNet(16, 2 blocks), batch 4",
                  "ray": "installed" if HAS_RAY else "not installed: Ray rows skipped"})


if __name__ == "__main__":
    main()

"""One measure of benchmarks/sim_core.py, run in a subprocess whose `drake_manip` is the tree under
test (PYTHONPATH): prints one JSON line. Uses only what every measured tree has (under the module
names of this tree, else of older ones), and the tree's own way of stepping its station
(`Station.advance` where it exists)."""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

# The tree under test is the one on PYTHONPATH: an editable install of another checkout must not
# supply the modules that tree lacks (its meta-path finder would, after the path's own lookup).
sys.meta_path = [f for f in sys.meta_path if not getattr(f, "__module__", "").startswith("__editable__")]



def _advance(station, simulator, t_end: float) -> None:
    if hasattr(station, "advance"):
        station.advance(simulator, t_end)
    else:
        simulator.AdvanceTo(t_end)


def pick_attempts(attempts: int, seed: int) -> dict:
    """GR-ConvNet pick-and-place attempts in the 10-object grasping clutter: wall and simulated time."""
    from drake_manip.models.inference import GraspDetector
    from drake_manip.models.weights import load_grconvnet
    from drake_manip.scenario import load_scenario
    from drake_manip.station import build_station

    try:
        from drake_manip.protocols.grasping import POLICIES, attempt_pick_and_place, objects_on_table
        from drake_manip.protocols.settings import DEFAULT_AVERAGE_HALF_TURN, DEFAULT_WEIGHTS
    except ModuleNotFoundError:  # a tree from before drake_manip.protocols (e6820e8)
        from drake_manip.evaluation.grasping import POLICIES, attempt_pick_and_place, objects_on_table
        from drake_manip.scenarios._protocol_cli import DEFAULT_AVERAGE_HALF_TURN, DEFAULT_WEIGHTS

    scenario = load_scenario("grasping_cell")
    scenario.objects.count, scenario.objects.seed = 10, seed
    detector = GraspDetector(load_grconvnet(DEFAULT_WEIGHTS), average_half_turn=DEFAULT_AVERAGE_HALF_TURN)
    station = build_station(scenario, with_planner=True, grasp_detector=detector)
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(seed))
    context = simulator.get_context()
    walls, cpus, sims, successes = [], [], [], 0
    while len(walls) < attempts and objects_on_table(station, context):
        t0, c0, s0 = time.perf_counter(), time.process_time(), context.get_time()
        attempt = attempt_pick_and_place(station, simulator, POLICIES["grconvnet"], "grconvnet", 0, len(walls))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        sims.append(context.get_time() - s0)
        successes += bool(attempt.success)
    return {"attempts": len(walls), "successes": successes, "wall_s": float(np.median(walls)),
            "wall_s_mean": float(np.mean(walls)), "cpu_s": float(np.median(cpus)), "sim_s": float(np.median(sims)),
            "real_time_factor": float(np.sum(sims) / np.sum(walls))}


def rl_steps(steps: int, iterations: int) -> dict:
    """ClutterRemoval (10 toy blocks): greedy env steps of an untrained RoManNet among the candidates,
    then `Trainer.run` for `iterations` training iterations (act, step, learn) from a new trainer,
    the first episode's drop and the final checkpoint included, each tree as it trains by default."""
    import tempfile

    import torch

    try:
        from drake_manip.rl.acting import act_and_step
        from drake_manip.rl.config import TrainConfig
        from drake_manip.rl.trainer import Trainer
    except ModuleNotFoundError:  # a tree from before rl/training.py was split (e6820e8)
        from drake_manip.rl.training import TrainConfig, Trainer, act_and_step

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(TrainConfig(), out, command="benchmarks/sim_core.py")
        try:
            env = trainer.env
            obs, info = env.reset(seed=0)
            context = env.simulator.get_context()
            walls, cpus, sims = [], [], []
            for _ in range(steps):
                t0, c0, s0 = time.perf_counter(), time.process_time(), context.get_time()
                _, obs, terminated, truncated, info = act_and_step(env, trainer.agent, obs, info)
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
                sims.append(context.get_time() - s0)
                if terminated or truncated:
                    obs, info = env.reset(seed=1)
        finally:
            trainer.close()
        trainer = Trainer(TrainConfig(), os.path.join(out, "run"), command="benchmarks/sim_core.py")
        try:
            t0 = time.perf_counter()
            trainer.run(iterations, checkpoint_every=iterations, progress=False)
            iteration = (time.perf_counter() - t0) / iterations
        finally:
            trainer.close()
    return {"steps": steps, "wall_s": float(np.median(walls)), "cpu_s": float(np.median(cpus)),
            "sim_s": float(np.median(sims)),
            "real_time_factor": float(np.sum(sims) / np.sum(walls)), "iterations_per_hour": 3600 / iteration}


def late_training(warmup: int, iterations: int, fill: int) -> dict:
    """Training iterations per hour late in a run: `Trainer.run` over `iterations` iterations and
    the checkpoint at their end, from a trainer whose replay holds `fill` transitions (copies of its
    first `warmup` real ones, written out by an untimed checkpoint first), as in the last stretch of
    a 2,500-iteration run, where each checkpoint meets a nearly full buffer."""
    import tempfile

    import torch

    try:
        from drake_manip.rl.config import TrainConfig
        from drake_manip.rl.trainer import Trainer
    except ModuleNotFoundError:  # a tree from before rl/training.py was split (e6820e8)
        from drake_manip.rl.training import TrainConfig, Trainer

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(TrainConfig(), os.path.join(out, "run"), command="benchmarks/sim_core.py")
        try:
            trainer.run(warmup, checkpoint_every=warmup, progress=False)
            replay, n = trainer.replay, len(trainer.replay)
            copies = np.arange(n, fill) % n
            for array in replay._data.values():
                array[n:fill] = array[copies]
            replay._priority[n:fill] = replay._priority[copies]
            replay._size = replay._position = fill
            if hasattr(replay, "_added"):  # trees that save replay parts
                replay._added = fill
            trainer.save()
            t0 = time.perf_counter()
            trainer.run(warmup + iterations, checkpoint_every=warmup + iterations, progress=False)
            elapsed = time.perf_counter() - t0
        finally:
            trainer.close()
    return {"replay_transitions": fill, "iterations": iterations, "iterations_per_hour": 3600 * iterations / elapsed}


def settled(count: int, sim_seconds: float) -> dict:
    """Real-time factor of `count` settled toy blocks in the RL cell, the arm holding still."""
    from drake_manip.scenario import load_scenario
    from drake_manip.station import build_station

    scenario = load_scenario("rl_cell")
    scenario.objects.set, scenario.objects.count = "toy_blocks", count
    station = build_station(scenario)
    simulator = station.create_simulator()
    if count:
        station.spawn_objects(simulator)
    context = simulator.get_context()
    t0 = time.perf_counter()
    _advance(station, simulator, context.get_time() + sim_seconds)
    return {"objects": count, "real_time_factor": sim_seconds / (time.perf_counter() - t0)}


def empty_cycle(cycles: int) -> dict:
    """The arm alone: a pick over the empty basket and the way home in the grasping cell, no objects."""
    from drake_manip.primitives import run_primitive
    from drake_manip.scenario import load_scenario
    from drake_manip.station import build_station

    scenario = load_scenario("grasping_cell")
    scenario.objects.count = 0
    station = build_station(scenario, with_planner=True)
    simulator = station.create_simulator()
    context = simulator.get_context()
    run_primitive(station, simulator, "home")  # warm-up
    t0, s0 = time.perf_counter(), context.get_time()
    for _ in range(cycles):
        run_primitive(station, simulator, "pick", (0.05, -0.5, 0.2), 0.0)
        run_primitive(station, simulator, "home")
    return {"real_time_factor": (context.get_time() - s0) / (time.perf_counter() - t0)}


MEASURES = {"pick_attempts": pick_attempts, "rl_steps": rl_steps, "late_training": late_training,
            "settled": settled, "empty_cycle": empty_cycle}

if __name__ == "__main__":
    name, *args = sys.argv[1:]
    result = MEASURES[name](*(float(a) if "." in a else int(a) for a in args))
    print(json.dumps(result))

"""Replay a RoManNet test run whose simulation failed and trace the plant up to the failure.

    python results/diagnostics/sim_failure_trace.py --weights W --run 8 [--num-objects 10] [--seed 0] \
        [--plant contact_approximation=sap --plant time_step=0.004]
A Simulator monitor records, at every plant step, the fastest free body (translational speed and
angular speed, its position) and the plant's largest generalized speed; when Drake raises, the
steps around the start of the blow-up (the last step whose angular speeds were all below --fast)
are printed, so the body that diverged and what it was doing before are visible. --plant overrides the clutter cell's plant
settings, to see whether another contact approximation or step gets through the same run;
--without-guard turns off the env's ejection guard (drake_manip.ejection), which since it exists
takes such an object out of play before the failure.
"""

from __future__ import annotations

import argparse
import collections
import math
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

from pydrake.systems.framework import EventStatus  # noqa: E402

from drake_manip.envs.clutter import ClutterRemoval  # noqa: E402
from drake_manip.models.romannet import load_romannet  # noqa: E402
from drake_manip.rl.agent import Agent  # noqa: E402
from drake_manip.rl.evaluation import training_reward  # noqa: E402
from drake_manip.rl.training import EVAL_STREAM, act_and_step, episode_seed, reward_spread  # noqa: E402
from drake_manip.scenario import load_scenario, with_plant_settings  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--weights", type=Path, required=True)
    p.add_argument("--run", type=int, required=True)
    p.add_argument("--num-objects", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--keep", type=int, default=5000, help="plant steps remembered before the failure")
    p.add_argument("--show", type=int, default=60, help="steps printed, from a few before the first fast one")
    p.add_argument("--fast", type=float, default=50.0, help="angular speed [rad/s] that counts as fast")
    p.add_argument("--plant", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a plant setting of the rl_cell scenario (repeatable)")
    p.add_argument("--without-guard", action="store_true",
                   help="turn the env's ejection guard off, to see the failure it prevents")
    args = p.parse_args()

    env = ClutterRemoval(args.num_objects, object_seed=args.seed,
                         scenario=with_plant_settings(load_scenario("rl_cell"), args.plant))
    agent = Agent(load_romannet(args.weights), None, spread=reward_spread(training_reward(args.weights)))
    plant = env.station.plant
    bodies = [plant.get_body(i) for i in plant.GetFloatingBaseBodies()]
    history = collections.deque(maxlen=args.keep)
    current = {"action": "reset"}

    def monitor(root_context):
        ctx = plant.GetMyContextFromRoot(root_context)
        rows = []
        for b in bodies:
            V = plant.EvalBodySpatialVelocityInWorld(ctx, b)
            p_WB = plant.EvalBodyPoseInWorld(ctx, b).translation()
            rows.append((np.linalg.norm(V.translational()), np.linalg.norm(V.rotational()), b.model_instance(), p_WB))
        v, w, inst, p_WB = max(rows, key=lambda r: (np.nan_to_num(r[0], nan=np.inf), r[1]))
        history.append((root_context.get_time(), current["action"], plant.GetModelInstanceName(inst), v, w,
                        np.round(p_WB, 3), float(np.max(np.abs(plant.GetVelocities(ctx))))))
        return EventStatus.Succeeded()

    guard = env._guard  # the env installs its ejection guard for every primitive: trace alongside it
    if args.without_guard:  # limits no finite velocity passes: the env parks nothing, Drake raises as before
        guard.max_speed = guard.max_spin = math.inf
    guard.install = lambda simulator: simulator.set_monitor(lambda c: (monitor(c), guard._monitor(c))[1])
    obs, info = env.reset(seed=episode_seed(args.seed, args.run, EVAL_STREAM))
    prev_q, done, step = None, False, 0
    while not done:
        current["action"] = f"step {step}"
        try:
            action, obs, terminated, truncated, info = act_and_step(env, agent, obs, info, prev_q)
        except RuntimeError as error:
            print(f"step {step} failed: {error}")
            print("t [s] | action | fastest body | |v| [m/s] | |w| [rad/s] | p_WB [m] | max |v| of the plant")
            rows = list(history)
            calm = [i for i, r in enumerate(rows) if r[4] < args.fast]  # the blow-up starts after the last calm step
            first = calm[-1] + 1 if calm else 0
            for row in rows[max(0, first - args.show // 2):][:args.show]:
                print(" | ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in row))
            return
        print(f"step {step}: {action.primitive} at ({action.row}, {action.col}) θ={np.degrees(action.theta):.0f}° "
              f"success={info['success']} ejected so far {info['objects_ejected']}", flush=True)
        done, step = terminated or truncated, step + 1
    print("the run ended without a failed simulation:", info["done_reason"])


if __name__ == "__main__":
    main()

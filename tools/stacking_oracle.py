"""Play BlockStacking with a scripted policy that sees the ground truth: what a perfect choice of
pixel and angle achieves in the stacking cell, and why a place fails.

The oracle picks the cube nearest the tallest column (not in it) at its centre and yaw, and places
it at the centre and yaw of that column's top cube, through the env's ordinary actions. Every step
prints the primitive, its success, the stack height from ground truth and from depth, and the
place point's offset from the top cube's centre; the end prints place success and completion.

    python tools/stacking_oracle.py [--episodes 5] [--first-episode 0] [--goal-height 4] [--seed 0]
        [--weights FILE] [--trace] [--explain-depth] [--pick-angle-offset DEG] [--place-angle-offset DEG]

`--weights` plays the greedy RoManNet policy of those weights instead (the evaluation's policy and
episode seeds) and prints the same offsets of its places from the tallest column's top cube, and
the angle it placed at against that cube's yaw: whether a failed place missed the stack or landed
on it and fell. `--trace` follows the column's cubes through every place and the move home after
it, and for a place after which the column is lower says when a column cube first moved (more
than 3 mm), in which planner phase, and where the tool and the held cube were then.
`--explain-depth`, where the depth stack height differs from the truth, prints each level's
largest flat patches and the table seen beyond their sides: what the depth rule rejected.
`--pick-angle-offset` / `--place-angle-offset` turn the oracle's picks / places off the cube's
yaw, to see what a learner's angle choice costs. `--place-fingertip-height` overrides
`planning.PLACE_FINGERTIP_HEIGHT` for this process.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from drake_manip import planning
from drake_manip.envs import BlockStacking
from drake_manip.envs.stacking import BLOCK_SIZE
from drake_manip.models.romannet import angle_bin, load_romannet
from drake_manip.rl.acting import act_and_step, next_prev_q
from drake_manip.rl.agent import Agent
from drake_manip.rl.task_envs import EVAL_STREAM, episode_seed
from drake_manip.success import flat_levels, side_clearance, stack_columns


def cube_yaws(env: BlockStacking) -> np.ndarray:
    """Each cube's yaw (rad, about world z): the heading of its body x axis, or of its y or z axis
    where x stands more upright than 45° (a cube lying on a side); a cube's yaw repeats every π/2."""
    context = env.station.plant.GetMyContextFromRoot(env.simulator.get_context())
    yaws = []
    for body in env._bodies:
        R = body.EvalPoseInWorld(context).rotation().matrix()
        axis = next(R[:, j] for j in range(3) if abs(R[2, j]) < np.sqrt(0.5))
        yaws.append(math.atan2(axis[1], axis[0]))
    return np.array(yaws)


def action_at(env: BlockStacking, primitive: int, p_W: np.ndarray, yaw: float) -> list[int]:
    """The env action at the cell holding p_W with the angle bin nearest yaw."""
    row, col = env.obs_workspace.cell_of(p_W)
    name = ("push", "pick", "place")[primitive]
    return [primitive, int(row), int(col), angle_bin(name, yaw, env.n_angles)]


def explain_depth(depth: np.ndarray, cell_size: float) -> str:
    """Why the depth stack height reads what it does: per level above the first, its two largest
    flat patches, their size against a top's minimum, and the table seen beyond each side."""
    heights, levels, flat = flat_levels(depth, BLOCK_SIZE)
    cells_per_block = BLOCK_SIZE / cell_size
    min_cells = 0.5 * cells_per_block ** 2  # stack_height_from_depth's default face_fraction
    parts = []
    for k in range(int(levels.max()), 1, -1):
        patches, n = ndimage.label(flat & (levels == k))
        sizes = np.bincount(patches.ravel(), minlength=n + 1)[1:]
        for label in np.argsort(sizes)[::-1][:2]:
            if sizes[label] >= 20:
                clear = side_clearance(patches == label + 1, heights, cells_per_block)
                parts.append(f"level {k}: flat patch of {sizes[label]} cells (a top needs {min_cells:.0f}), table "
                             f"beyond top/bottom/left/right {'/'.join(f'{100 * c:.0f}' for c in clear)} % (needs 80)")
    return "; ".join(parts) or "no flat patch of 20 cells above level 1"


def yaw_error(theta: float, yaw: float) -> float:
    """|θ − yaw| in degrees, folded by a cube's quarter-turn symmetry into [0, 45]."""
    d = math.degrees(theta - yaw) % 90.0
    return min(d, 90.0 - d)


def after_every_advance(env: BlockStacking, sample) -> None:
    """Call `sample()` after every simulator advance of the env's steps (chained onto its ejection
    callback, which each advance calls)."""
    park = env._park_ejected

    def park_and_sample() -> None:
        park()
        sample()
    env._park_ejected = park_and_sample


def planner_execution(env: BlockStacking):
    """The planner system, its context, and its execution state now (phases left, hold pose, result)."""
    planner = env.station.diagram.GetSubsystemByName("planner")
    context = planner.GetMyContextFromRoot(env.simulator.get_context())
    return planner, context, context.get_abstract_state(0).get_value()


class ColumnTrace:
    """Samples, after every simulator advance of one env step, the planner's phase and the poses
    of a column's cubes, the held cubes and the tool (hooked in through the env's ejection callback)."""

    MOVED = 0.003  # m: a column cube this far from where the step began has been knocked

    def __init__(self, env: BlockStacking):
        self.env = env
        self.column: list[int] = []
        self.samples: list[tuple] = []
        after_every_advance(env, self._sample)

    def start(self, column: list[int], held: list[int]) -> None:
        self.column, self.held, self.samples, self.at_ease_off = list(column), list(held), [], None
        self.start_p = self.env._positions()[self.column]

    def _sample(self) -> None:
        root = self.env.simulator.get_context()
        _, _, ex = planner_execution(self.env)
        phase = ex.phases[0].name if ex.phases else "idle"
        p_WO = self.env._positions()
        tool_z = self.env.station.tool_frame.CalcPoseInWorld(self.env._plant_context()).translation()[2]
        held_z = min((p_WO[i, 2] for i in self.held), default=float("nan"))
        self.samples.append((phase, p_WO[self.column].copy(), tool_z, held_z))
        if phase == "ease off" and self.at_ease_off is None:
            context = self.env._plant_context()
            q_l, q_r = self.env.station.finger_positions(root)
            held = self.held[0] if self.held else None
            offset = 1000 * np.linalg.norm(p_WO[held, :2] - p_WO[self.column[-1], :2]) if held is not None else np.nan
            R = self.env._bodies[held].EvalPoseInWorld(context).rotation().matrix() if held is not None else np.eye(3)
            tilt = math.degrees(math.acos(min(1.0, np.max(np.abs(R[2])))))
            self.at_ease_off = (f"at ease off: fingers {1000 * q_l:.1f} / {1000 * q_r:.1f} mm from the tool axis, "
                                f"held cube {offset:.1f} mm from the column top's centre, tilted {tilt:.1f}°, "
                                f"its bottom {1000 * (held_z - BLOCK_SIZE / 2 - self.start_p[-1, 2] - BLOCK_SIZE / 2):.1f} mm above the column top")

    def first_knock(self) -> str:
        """In which phase, and with the tool and held cube where, a column cube first moved MOVED."""
        for phase, p, tool_z, held_z in self.samples:
            moved = np.linalg.norm(p - self.start_p, axis=1)
            if moved.max() > self.MOVED:
                level = int(np.argmax(moved)) + 1
                return (f"column cube at level {level} of {len(self.column)} moved {1000 * moved.max():.0f} mm "
                        f"in phase '{phase}' (tool z {tool_z:.3f} m, held cube centre z {held_z:.3f} m, "
                        f"column top centre z {self.start_p[-1, 2]:.3f} m)")
        return "no column cube moved"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--first-episode", type=int, default=0, help="start at this episode of the seed's test scenes")
    p.add_argument("--goal-height", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--place-fingertip-height", type=float, default=planning.PLACE_FINGERTIP_HEIGHT)
    p.add_argument("--weights", type=Path, help="play these RoManNet weights greedily instead of the oracle")
    p.add_argument("--trace", action="store_true", help="say what knocked the column in a failed place")
    p.add_argument("--independent-fingers", action="store_true",
                   help="fingers not coupled (end_effector.coupled_fingers off)")
    p.add_argument("--save-heightmaps", type=Path, metavar="NPZ",
                   help="write every step's depth heightmap, the true and depth stack heights and the cube "
                        "positions (to test the depth stack-height rule on)")
    p.add_argument("--explain-depth", action="store_true",
                   help="where the depth stack height differs from the truth, say why (flat patches per level)")
    p.add_argument("--candidate-inset", type=float, metavar="M",
                   help="with --weights: the learner's picks and places this far (m) inside a cube's outline "
                        "(default: the env's)")
    p.add_argument("--align-picks", action=argparse.BooleanOptionalAction,
                   help="picks turn square to the cube's faces seen in depth (BlockStacking.align_picks; default: "
                        "the env's with --weights, off for the oracle, which picks at the cube's true yaw)")
    p.add_argument("--pick-angle-offset", type=float, default=0.0, metavar="DEG",
                   help="the oracle picks this far off the cube's yaw (degrees)")
    p.add_argument("--place-angle-offset", type=float, default=0.0, metavar="DEG",
                   help="the oracle places this far off the top cube's yaw (degrees)")
    args = p.parse_args(argv)
    pick_offset, place_offset = math.radians(args.pick_angle_offset), math.radians(args.place_angle_offset)
    torch.set_num_threads(1)
    agent = Agent(load_romannet(args.weights, None), None) if args.weights else None
    print(f"policy: {args.weights or 'oracle'}")
    planning.PLACE_FINGERTIP_HEIGHT = args.place_fingertip_height
    print(f"place fingertip height {args.place_fingertip_height} m")
    env = BlockStacking(args.goal_height, 10, coupled_fingers=not args.independent_fingers,
                        candidate_inset=args.candidate_inset,
                        align_picks=args.align_picks if args.align_picks is not None or args.weights else False)
    print(f"coupled fingers: {not args.independent_fingers}, candidate inset {env.candidate_inset} m, "
          f"aligned picks: {env.align_picks}")
    z_table = env.obs_workspace.z_table
    trace = ColumnTrace(env) if args.trace else None
    places = place_successes = completed = failed_simulations = 0
    saved = {"depth": [], "true": [], "depth_rule": [], "positions": []}
    for episode in range(args.first_episode, args.first_episode + args.episodes):
        obs, info = env.reset(seed=episode_seed(args.seed, episode, EVAL_STREAM))
        done, prev_q = False, None
        while not done:
            p_WO, yaws = env._positions(), cube_yaws(env)
            held = env._held()
            reachable = env._in_workspace(p_WO, env.obs_workspace)  # a cube knocked out of the workspace is lost
            in_play = [c for c in stack_columns(p_WO, BLOCK_SIZE, z_table)
                       if all(reachable[c]) and not set(c) & set(held)]
            centre = env.obs_workspace.center_of(112, 112)
            target = max(in_play, key=lambda c: (len(c), -np.linalg.norm(p_WO[c[0], :2] - centre)))
            others = [c[-1] for c in in_play if c is not target and len(c) == 1]
            if agent is None and not held and not others:
                print(f"episode {episode}: no loose cube left in the workspace", flush=True)
                break
            if trace is not None:
                trace.start(target, held)
            try:
                if agent is not None:
                    action, obs, terminated, truncated, info = act_and_step(env, agent, obs, info, prev_q)
                    prev_q = next_prev_q(agent, action)
                elif held:
                    top = target[-1]
                    obs, _, terminated, truncated, info = env.step(action_at(env, 2, p_WO[top], yaws[top] + place_offset))
                else:
                    cube = min(others, key=lambda i: np.linalg.norm(p_WO[i, :2] - p_WO[target[0], :2]))
                    obs, _, terminated, truncated, info = env.step(action_at(env, 1, p_WO[cube], yaws[cube] + pick_offset))
            except RuntimeError as error:  # Drake's contact solve diverged: the episode is lost
                print(f"episode {episode}: simulation failed ({str(error)[:90]})", flush=True)
                failed_simulations += 1
                break
            done = terminated or truncated
            line = (f"episode {episode} action {info['actions']:2d} {info['primitive']:5s} X={int(info['success'])} "
                    f"height true {info['stack_height']} depth {info['stack_height_depth']} "
                    f"planner {info['planner_status']}")
            if info["primitive"] == "pick":
                line += f" lifted {info['lifted_object'] or '-'}"
                if info["lifted_object"]:
                    lifted = [o.name for o in env.station.objects].index(info["lifted_object"])
                    line += f", angle off its yaw by {yaw_error(info['theta'], yaws[lifted]):.0f}°"
            if info["primitive"] == "place":
                places += 1
                place_successes += info["success"]
                offset = np.linalg.norm(np.array(info["p_W"][:2]) - p_WO[target[-1], :2])
                line += (f" place {1000 * offset:.1f} mm from the top cube's centre (column of {len(target)}), "
                         f"angle off by {yaw_error(info['theta'], yaws[target[-1]]):.0f}°")
                if trace is not None:
                    line += f"\n    {trace.at_ease_off}"
                if trace is not None and info["stack_height"] <= len(target):
                    line += f"\n    failed place: {trace.first_knock()}"
            if args.explain_depth and info["stack_height"] != info["stack_height_depth"]:
                line += f"\n    depth reads {info['stack_height_depth']}: {explain_depth(obs['depth'], env.obs_workspace.resolution)}"
            print(line, flush=True)
            if args.save_heightmaps:
                for key, value in (("depth", obs["depth"]), ("true", info["stack_height"]),
                                   ("depth_rule", info["stack_height_depth"]), ("positions", env._positions())):
                    saved[key].append(value)
        if done:
            completed += info["done_reason"] == "task_done"
            print(f"episode {episode} ended: {info['done_reason']} after {info['actions']} actions", flush=True)
    if args.save_heightmaps:
        np.savez_compressed(args.save_heightmaps, cell_size=env.obs_workspace.resolution,
                            **{k: np.asarray(v) for k, v in saved.items()})
        print(f"wrote {len(saved['true'])} heightmaps to {args.save_heightmaps}")
    print(f"\nplaces {place_successes}/{places} successful ({100 * place_successes / max(places, 1):.1f} %), "
          f"{completed}/{args.episodes} episodes completed (goal height {args.goal_height}), "
          f"{failed_simulations} failed simulations")


if __name__ == "__main__":
    main()

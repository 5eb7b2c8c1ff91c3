"""Bytes per transition of a replay checkpoint written plain (np.savez) and compressed
(np.savez_compressed), on heightmaps of ClutterRemoval with 10 toy blocks and random actions.

    python results/diagnostics/replay_checkpoint_size.py [--steps 12]
"""

from __future__ import annotations

import argparse
import io
import os
import time

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

import numpy as np

from drake_manip.envs import ClutterRemoval
from drake_manip.rl.replay import RankBasedReplay, Transition


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=12)
    args = p.parse_args()
    env = ClutterRemoval(10, object_set="toy_blocks")
    buffer = RankBasedReplay(args.steps)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    for i in range(args.steps):
        nxt, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        buffer.add(Transition(obs["color"], obs["depth"], "push", 1, 1, 0.0, float(reward),
                              nxt["color"], nxt["depth"], bool(terminated)))
        obs = env.reset(seed=i + 1)[0] if terminated or truncated else nxt
    state = buffer.state_dict()
    for name, write in (("np.savez", np.savez), ("np.savez_compressed", np.savez_compressed)):
        f = io.BytesIO()
        t0 = time.perf_counter()
        write(f, **state)
        written = time.perf_counter() - t0
        f.seek(0)
        t0 = time.perf_counter()
        dict(np.load(f, allow_pickle=False))
        read = time.perf_counter() - t0
        print(f"{name}: {f.getbuffer().nbytes / len(buffer) / 1e3:.1f} kB per transition, "
              f"write {1e3 * written / len(buffer):.1f} ms, read {1e3 * read / len(buffer):.1f} ms per transition")
    env.close()


if __name__ == "__main__":
    main()

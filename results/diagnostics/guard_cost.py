"""What the ejection guard costs per plant step, against the step itself (30 settled toy blocks).

    python results/diagnostics/guard_cost.py
The guard's check runs once per 8 ms plant step as a Simulator monitor (drake_manip.ejection).
"""

from __future__ import annotations

import os
import time
import timeit

os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

from drake_manip.envs.clutter import ClutterRemoval  # noqa: E402


def main() -> None:
    env = ClutterRemoval(30)
    env.reset(seed=0)
    plant_context = env._plant_context()
    n = 2000
    check = timeit.timeit(lambda: env._guard.too_fast(plant_context), number=n) / n
    context = env.simulator.get_context()
    wall = time.perf_counter()
    env.simulator.AdvanceTo(context.get_time() + 0.4)
    step = (time.perf_counter() - wall) / 50
    print(f"guard check, 30 bodies: {check * 1e6:.0f} us; plant step (8 ms): {step * 1e6:.0f} us; "
          f"ratio {check / step:.2%}")


if __name__ == "__main__":
    main()

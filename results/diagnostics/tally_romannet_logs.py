"""Counts quoted in the README, the clutter card and the issue notes from two diagnostics' kept logs.

    python results/diagnostics/tally_romannet_logs.py picks-by-angle LOG    # romannet_pick_failures.py output
    python results/diagnostics/tally_romannet_logs.py stacking-places LOG   # stacking_oracle.py --weights output

picks-by-angle: picks and failed picks per angle. stacking-places: places by whether the reward
counted them (X) and whether the ground-truth stack grew, and the offsets of the rewarded places
where it did not.
"""

from __future__ import annotations

import argparse
import collections
import re
from pathlib import Path


def picks_by_angle(text: str) -> None:
    picks, failed = collections.Counter(), collections.Counter()
    for angle, outcome in re.findall(r"theta +(\d+) deg -> (\S+)", text):
        picks[angle] += 1
        failed[angle] += outcome != "ok;"
    for angle in sorted(picks, key=int):
        print(f"theta {angle:>3} deg: {picks[angle]} picks, {failed[angle]} failed")


def stacking_places(text: str) -> None:
    height, kinds, offsets = {}, collections.Counter(), []
    pattern = r"episode (\d+) action +\d+ (\w+) +X=(\d) height true (\d+).*?(?:place ([\d.]+) mm.*)?$"
    for episode, primitive, x, true_height, offset in re.findall(pattern, text, re.M):
        grew = int(true_height) > height.get(episode, 0)
        if primitive == "place":
            kinds[("rewarded" if x == "1" else "not rewarded", "true stack grew" if grew else "did not grow")] += 1
            if x == "1" and not grew:
                offsets.append(float(offset))
        height[episode] = int(true_height)
    for (reward, truth), n in sorted(kinds.items()):
        print(f"{reward}, {truth}: {n}")
    print(f"offsets from the tallest column's top cube of the rewarded places that did not grow (mm): {offsets}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tally", choices=("picks-by-angle", "stacking-places"))
    p.add_argument("log", type=Path)
    args = p.parse_args()
    text = args.log.read_text()
    (picks_by_angle if args.tally == "picks-by-angle" else stacking_places)(text)


if __name__ == "__main__":
    main()

"""Counts quoted in the README, the clutter card and the issue notes from two diagnostics' kept logs.

    python results/diagnostics/tally_romannet_logs.py picks-by-angle LOG    # romannet_pick_failures.py output
    python results/diagnostics/tally_romannet_logs.py stacking-places LOG   # stacking_oracle.py --weights output
    python results/diagnostics/tally_romannet_logs.py stacking-oracle LOG   # stacking_oracle.py output (--trace or not)

picks-by-angle: picks and failed picks per angle. stacking-places: places by whether the reward
counted them (X) and whether the ground-truth stack grew, and the offsets of the rewarded places
where it did not. stacking-oracle: action efficiency over the completed episodes, places by the
height of the column placed on, picks after which the true stack was lower, and with `--trace`
the phase each failed place knocked the column in and the fingers' midpoint off the tool axis.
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


def stacking_oracle(text: str) -> None:
    goal = int(re.search(r"\(goal height (\d+)\)", text).group(1))
    done = [int(n) for n in re.findall(r"ended: task_done after (\d+) actions", text)]
    ideal = 2 * (goal - 1)
    print(f"goal height {goal}: {len(done)} episodes completed, {sum(done)} actions for {ideal * len(done)} ideal, "
          f"efficiency {100 * ideal * len(done) / max(sum(done), 1):.1f} %, {done.count(ideal)} in the ideal {ideal}")
    by_column = collections.defaultdict(lambda: [0, 0])
    for x, column in re.findall(r"place X=(\d).*\(column of (\d+)\)", text):
        by_column[int(column)][0] += 1
        by_column[int(column)][1] += x == "0"
    for column, (n, failed) in sorted(by_column.items()):
        print(f"places on a column of {column}: {n}, {failed} failed")
    height, lowering_picks = {}, collections.Counter()
    for episode, primitive, true_height in re.findall(r"episode (\d+) action +\d+ (\w+) +X=\d height true (\d+)", text):
        if primitive == "pick" and int(true_height) < height.get(episode, 0):
            lowering_picks[episode] += 1
        height[episode] = int(true_height)
    print(f"picks after which the true stack was lower, by episode: {dict(lowering_picks)}")
    midpoints = [abs(float(l) - float(r)) / 2 for l, r in re.findall(r"fingers ([\d.]+) / ([\d.]+) mm", text)]
    if midpoints:
        knocks = re.findall(r"at ease off: fingers ([\d.]+) / ([\d.]+) mm.*\n\s+failed place: (.*)", text)
        print(f"fingers' midpoint off the tool axis at ease off: up to {max(midpoints):.1f} mm over {len(midpoints)} places")
        for l, r, knock in knocks:
            print(f"  failed place, midpoint {abs(float(l) - float(r)) / 2:.1f} mm: {knock}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tally", choices=("picks-by-angle", "stacking-places", "stacking-oracle"))
    p.add_argument("log", type=Path)
    args = p.parse_args()
    text = args.log.read_text()
    {"picks-by-angle": picks_by_angle, "stacking-places": stacking_places, "stacking-oracle": stacking_oracle}[args.tally](text)


if __name__ == "__main__":
    main()

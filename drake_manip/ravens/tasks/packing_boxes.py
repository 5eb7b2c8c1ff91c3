"""packing-boxes: pack boxes into a container whose floor they tile.

Ravens' rules: a container at a random pose; its floor, 1 cm in from the walls, is cut in two
again and again (`split_footprint`: a random axis among the sides longer than 10 cm, at a random
place that leaves both parts at least 5 cm, with a 1 cm gap between them) until no side is longer
than 10 cm; each part is a 5 cm tall box, and the boxes lie at random poses on the table. The
reward, in one stage, is the fraction of all the boxes' points (`env.box_points`) whose (x, y) lies
over the container; 20 steps at most. Ravens draws the container's sides in 5-30 cm every episode;
Drake cannot resize bodies between episodes, so the env builds LAYOUTS containers with their boxes,
drawn once (SIZE_SEED) with inner sides in CONTAINER_SIDES (a narrower range, so a layout has a
few boxes to several, not one, and an episode stays short), and each episode uses one, chosen by
the seed. The oracle packs the boxes largest first, each at its part of the floor.
"""

from __future__ import annotations

import numpy as np

from drake_manip.ravens import shapes
from drake_manip.ravens.env import RavensEnv, Stage, nearest_turn, planar, yaw_of

LAYOUTS = 3
SIZE_SEED = 0                  # of the layouts, the same in every env
CONTAINER_SIDES = (0.15, 0.25)  # m, the range of a container's inner sides
MIN_SIDE = 0.05                # m, Ravens' smallest box side
GAP = 0.01                     # m between parts, and between the parts and the walls
BOX_HEIGHT = 0.05
BOX_COLORS = [c for c in shapes.COLORS if c != "brown"]  # the container is brown


def split_footprint(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Ravens' packing split of the rectangle [lo, hi] (xy) into parts (lo, hi), GAP apart."""
    size = hi - lo
    long_axes = np.flatnonzero(size > 2 * MIN_SIDE)
    if len(long_axes) == 0:
        return [(lo, hi)]
    axis = int(rng.choice(long_axes))
    cut = lo[axis] + MIN_SIDE + rng.uniform() * (size[axis] - 2 * MIN_SIDE)
    first_hi, second_lo = hi.copy(), lo.copy()
    first_hi[axis], second_lo[axis] = cut - GAP / 2, cut + GAP / 2
    return split_footprint(lo, first_hi, rng) + split_footprint(second_lo, hi, rng)


def layouts() -> list[tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]]:
    """The LAYOUTS (container inner size xy, [(box centre xy in the container's frame, box size
    xyz)]) of every env, the boxes largest footprint first."""
    rng = np.random.default_rng(SIZE_SEED)
    out = []
    for _ in range(LAYOUTS):
        inner = rng.uniform(*CONTAINER_SIDES, 2)
        parts = split_footprint(-inner / 2 + GAP, inner / 2 - GAP, rng)
        boxes = [((lo + hi) / 2, np.array([*(hi - lo), BOX_HEIGHT])) for lo, hi in parts]
        out.append((inner, sorted(boxes, key=lambda box: -box[1][0] * box[1][1])))
    return out


class PackingBoxes(RavensEnv):
    task = "packing-boxes"
    max_steps = 20

    def models(self):
        self._layouts = layouts()
        containers, boxes, self._members = [], [], []
        for k, (inner, parts) in enumerate(self._layouts):
            containers.append(shapes.container(f"container_{k}", inner))
            first = len(boxes)
            self._members.append(list(range(first, first + len(parts))))
            boxes += [shapes.block(f"box_{k}_{m}", BOX_COLORS[(first + m) % len(BOX_COLORS)], size)
                      for m, (_, size) in enumerate(parts)]
        return boxes, containers

    def _spawn(self, rng):
        self._k = k = int(rng.integers(LAYOUTS))
        members = self._members[k]
        poses = self.drop_poses([self.fixture_specs[k], *(self.object_specs[i] for i in members)], rng)
        for j in range(LAYOUTS):
            if j == k:
                self.fix(j, poses[0])
            else:
                self.park_fixture(j)
        for i in range(len(self.object_specs)):
            if i in members:
                self.set_pose(i, poses[1 + members.index(i)])
            else:
                self.park(i)

    def boxes(self) -> list[tuple[int, np.ndarray]]:
        """(object index, size xyz) of the episode's boxes, largest footprint first."""
        return [(i, size) for i, (_, size) in zip(self._members[self._k], self._layouts[self._k][1])]

    def slot(self, m: int):
        """X_WS: where the episode's box m goes (its centre, its sides along the container's)."""
        centre, size = self._layouts[self._k][1][m]
        X_WC = self.fixture_pose(self._k)
        return planar(*X_WC.multiply([*centre, 0.0])[:2], size[2] / 2, yaw_of(X_WC))

    def packed(self, boxes=None) -> float:
        """The zone reward: the fraction of the points of the episode's `boxes` (positions in
        `boxes()`; default all) over the container's inner footprint."""
        items = self.boxes()
        items = items if boxes is None else [items[m] for m in boxes]
        return self.zone_fraction(items, self.fixture_pose(self._k), self._layouts[self._k][0])

    def stages(self):
        return [Stage(1.0, self.packed)]

    def oracle(self):
        """The largest box not wholly in the container to its slot, turned the shorter way (a box
        is symmetric by a half turn)."""
        boxes = self.boxes()
        m = next((m for m in range(len(boxes)) if self.packed([m]) < 1.0), 0)
        X_WO = self.pose(boxes[m][0])
        return self.action(X_WO, nearest_turn(X_WO, self.slot(m), np.pi))

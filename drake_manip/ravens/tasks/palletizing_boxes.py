"""palletizing-boxes: stack boxes that arrive one at a time onto a pallet, layer by layer.

Ravens' rules: identical boxes stacked 1 cm apart in a 19 cm cube on a 30 × 25 cm pallet, 2 × 3
boxes per layer, every layer turned a quarter from the one below (Ravens: 3 layers, 18 boxes of
9 × 5.7 × 5.7 cm). The boxes come one at a time, at a random pose on the half of the table away
from the pallet, the next one whenever no box is left on that half. The reward, in one stage, is
the fraction of all the boxes' points (`env.box_points`) whose (x, y) lies over the pallet; 30
steps at most for the 18 boxes (fewer in proportion for fewer layers). Here the pallet is a slab
at a random pose on a random half of the table; the oracle fills the layers bottom up, each in an
order drawn at reset (Ravens' order comes from unstacking the boxes at random from the top).
"""

from __future__ import annotations

import numpy as np

from drake_manip.ravens import shapes
from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens.env import RavensEnv, Stage, nearest_turn, planar, yaw_of

LAYERS = 3                      # Ravens' stack height
GRID = (3, 2)                   # boxes across the pallet's x and y in the first layer (the next: (2, 3))
GAP = 0.01                      # m between boxes
STACK = 0.19                    # m, side of the full stack
BOX_SIZE = ((STACK - GAP) / 2, (STACK - 2 * GAP) / 3, (STACK - 2 * GAP) / 3)  # its long side along x
PALLET_SIZE = (0.30, 0.25)
PALLET_THICKNESS = 0.02
PALLET_MARGIN = 0.02            # m, the pallet's bounding circle in from its half of the workspace
STEPS_PER_BOX = 30 / 18         # Ravens' step limit over its box count
FILL_EPS = 0.02                 # m: a box this close to a target's (x, y) fills it


class PalletizingBoxes(RavensEnv):
    task = "palletizing-boxes"

    def __init__(self, render_mode: str | None = None, layers: int = LAYERS):
        if not (isinstance(layers, (int, np.integer)) and 1 <= layers <= LAYERS):
            raise ValueError(f"layers must be an integer in 1..{LAYERS}, got {layers!r}")
        self.layers = int(layers)
        self.n_boxes = self.layers * GRID[0] * GRID[1]
        self.max_steps = int(np.ceil(self.n_boxes * STEPS_PER_BOX))
        super().__init__(render_mode)

    def models(self):
        return [shapes.block(f"box_{i}", "brown", BOX_SIZE) for i in range(self.n_boxes)], \
            [shapes.pallet("pallet", PALLET_SIZE, PALLET_THICKNESS)]

    def _halves(self, side: int):
        """((x, y) min, max) of the pallet's half of the workspace and of the other one."""
        (x0, x1), (y0, y1) = spec.BOUNDS[:2]
        upper, lower = [[x0, 0.0], [x1, y1]], [[x0, y0], [x1, 0.0]]
        return (upper, lower) if side > 0 else (lower, upper)

    def _spawn(self, rng):
        self._side = int(rng.choice([-1, 1]))
        pallet_half, self._arrivals = self._halves(self._side)
        (X_WP,) = self.drop_poses([self.fixture_specs[0]], rng, margin=PALLET_MARGIN, region=pallet_half)
        self.fix(0, X_WP)
        for i in range(self.n_boxes):
            self.park(i)
        self._queue = list(range(self.n_boxes))
        self._order = [(layer, int(k)) for layer in range(self.layers) for k in rng.permutation(GRID[0] * GRID[1])]
        self._bring_box(rng)

    def _arrived(self) -> list[int]:
        """The boxes in play whose centre is on the arrivals' half."""
        return [i for i in range(self.n_boxes) if self.in_play(i) and self._side * self.pose(i).translation()[1] < 0]

    def _bring_box(self, rng) -> bool:
        """Put the next box on the arrivals' half if none is left there; whether one came."""
        if not self._queue or self._arrived():
            return False
        i = self._queue.pop(0)
        (X_WO,) = self.drop_poses([self.object_specs[i]], rng, region=self._arrivals)
        self.unpark(i, X_WO)
        return True

    def _between_steps(self):
        if self._bring_box(self.np_random):
            self.settle()

    def target(self, layer: int, k: int):
        """X_WT of slot k (row-major over the layer's grid) of a layer: the box's centre, its long
        side along the pallet's y in even layers, along x in odd ones."""
        nx, ny = GRID if layer % 2 == 0 else GRID[::-1]
        across_x = BOX_SIZE[1] if layer % 2 == 0 else BOX_SIZE[0]
        across_y = BOX_SIZE[0] if layer % 2 == 0 else BOX_SIZE[1]
        ix, iy = k % nx, k // nx
        p_PT = [(ix - (nx - 1) / 2) * (across_x + GAP), (iy - (ny - 1) / 2) * (across_y + GAP),
                PALLET_THICKNESS / 2 + (layer + 0.5) * BOX_SIZE[2]]
        X_WP = self.fixture_pose(0)
        return planar(*X_WP.multiply(p_PT), yaw_of(X_WP) + (np.pi / 2 if layer % 2 == 0 else 0.0))

    def _fills(self, i: int, X_WT) -> bool:
        p = self.pose(i).translation() - X_WT.translation()
        return bool(np.linalg.norm(p[:2]) <= FILL_EPS and abs(p[2]) <= BOX_SIZE[2] / 2)

    def on_pallet(self) -> float:
        """The zone reward: the fraction of the boxes' points over the pallet."""
        return self.zone_fraction([(i, BOX_SIZE) for i in range(self.n_boxes)], self.fixture_pose(0), PALLET_SIZE)

    def stages(self):
        return [Stage(1.0, self.on_pallet)]

    def oracle(self):
        """The box on the arrivals' half (else one in play that fills no target) to the first free
        target of the order, turned the shorter way (a box is symmetric by a half turn)."""
        targets = [self.target(*slot) for slot in self._order]
        boxes = [i for i in range(self.n_boxes) if self.in_play(i)]
        placed = {i for i in boxes for X in targets if self._fills(i, X)}
        free = [X for X in targets if not any(self._fills(i, X) for i in boxes)] or targets
        loose = self._arrived() or [i for i in boxes if i not in placed] or boxes
        X_WO = self.pose(loose[0])
        return self.action(X_WO, nearest_turn(X_WO, free[0], np.pi))

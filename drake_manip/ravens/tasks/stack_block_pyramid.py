"""stack-block-pyramid: build a pyramid of six blocks on a base zone, 3 + 2 + 1.

Ravens' rules: six 4 cm blocks (purple, blue, green on the bottom row, yellow, orange in the
middle, red on top) and the zone at random poses; the targets, in the zone's frame, are the
bottom row at y = -5, 0, 5 cm, the middle at y = -2.5, 2.5 cm and the top at 0. Three stages
worth 1/2, 1/3 and 1/6: the fraction of a stage's blocks whose (x, y) lies within 1 cm and yaw
within 15 degrees (modulo a quarter turn) of one of the stage's targets. 12 steps at most.
"""

from __future__ import annotations

import numpy as np

from drake_manip.ravens import shapes
from drake_manip.ravens.env import RavensEnv, Stage, nearest_turn, planar, pose_match, yaw_of

COLORS = ("purple", "blue", "green", "yellow", "orange", "red")
LAYERS = ((0, 1, 2), (3, 4), (5,))  # blocks of each stage
TARGETS_Y = ((-0.05, 0.0, 0.05), (-0.025, 0.025), (0.0,))  # m, in the zone's frame
WEIGHTS = (1 / 2, 1 / 3, 1 / 6)
ZONE_SIZE = (0.05, 0.15)
QUARTER = np.pi / 2


class StackBlockPyramid(RavensEnv):
    task = "stack-block-pyramid"
    max_steps = 12

    def models(self):
        return [shapes.block(f"{c}_block", c) for c in COLORS], [shapes.zone("zone", ZONE_SIZE)]

    def _spawn(self, rng):
        poses = self.drop_poses([self.fixture_specs[0], *self.object_specs], rng)
        self.fix(0, poses[0])
        for i, X in enumerate(poses[1:]):
            self.set_pose(i, X)

    def targets(self, layer: int):
        """The world poses of one layer's targets."""
        X_WZ = self.fixture_pose(0)
        return [planar(*X_WZ.multiply([0.0, y, 0.0])[:2], 0.0, yaw_of(X_WZ)) for y in TARGETS_Y[layer]]

    def _placed(self, i: int, layer: int) -> bool:
        return any(pose_match(self.pose(i), X, QUARTER) for X in self.targets(layer))

    def stages(self):
        return [Stage(w, lambda layer=layer: np.mean([self._placed(i, layer) for i in LAYERS[layer]]))
                for layer, w in enumerate(WEIGHTS)]

    def oracle(self):
        """The current stage's first block not in place to its first free target, yaw turned to
        the zone's by the shortest quarter-turn multiple."""
        layer = min(self._stage, len(LAYERS) - 1)
        blocks = [i for i in LAYERS[layer] if not self._placed(i, layer)] or list(LAYERS[layer])
        targets = self.targets(layer)
        free = [X for X in targets if not any(pose_match(self.pose(i), X, QUARTER) for i in LAYERS[layer])] or targets
        X_WO = self.pose(blocks[0])
        return self.action(X_WO, nearest_turn(X_WO, free[0], QUARTER))

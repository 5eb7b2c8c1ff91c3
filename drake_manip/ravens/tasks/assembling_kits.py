"""assembling-kits: put five thin shapes into their pockets on a kit board.

Ravens' rules: a 28 × 20 cm kit at a random pose with five holes at fixed slots, each at a random
yaw; five objects, about 8 cm across, at random poses on the table; an object counts when its
(x, y) is within 1 cm of a hole of its shape and its yaw within 15 degrees of the hole's modulo
the shape's symmetry; the reward is the fraction that count, in one stage; 10 steps at most.
Ravens draws the five shapes from 20 (repeats allowed); here they are the five of
`kit_shapes.SHAPES` (hexagon, disk, plus, L, Z: symmetric by 60°, any turn, 90°, none, 180°),
each once, in slots drawn every episode. The holes are real pockets (`kit_shapes.pocket`). The
oracle puts the objects in one by one, each turned the shortest way to an equivalent yaw.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_manip.ravens import kit_shapes
from drake_manip.ravens.env import RavensEnv, Stage, nearest_turn, planar, pose_match, yaw_of

SHAPES = kit_shapes.SHAPES


class AssemblingKits(RavensEnv):
    task = "assembling-kits"
    max_steps = 10

    def models(self):
        return [kit_shapes.piece(s) for s in SHAPES], [kit_shapes.kit_board(), *map(kit_shapes.pocket, SHAPES)]

    def _spawn(self, rng):
        X_kit, *X_objects = self.drop_poses([self.fixture_specs[0], *self.object_specs], rng)
        self.fix(0, X_kit)
        board_top = X_kit.translation()[2] + kit_shapes.KIT_SIZE[2] / 2
        self._slots = rng.permutation(len(SHAPES))
        for k, shape in enumerate(SHAPES):
            X_WS = self._hole(k, X_kit, board_top, rng.uniform(-np.pi, np.pi))
            offset = [*kit_shapes.pocket_offset(shape), kit_shapes.WALL[1] / 2]
            self.fix(1 + k, X_WS.multiply(RigidTransform(offset)))
            self.set_pose(k, X_objects[k])

    def _hole(self, k: int, X_kit: RigidTransform, z: float, yaw: float) -> RigidTransform:
        """X_WS of shape k's hole, its frame at height z, turned `yaw` from the kit."""
        xy = X_kit.multiply([*kit_shapes.SLOTS_XY[self._slots[k]], 0.0])[:2]
        return planar(*xy, z, yaw_of(X_kit) + yaw)

    def goal(self, k: int) -> RigidTransform:
        """Where object k rests in its pocket: the hole's frame, half a thickness over the board."""
        X_WB = self.fixture_pose(1 + k)
        p_WS = X_WB.multiply([*-kit_shapes.pocket_offset(SHAPES[k]), -kit_shapes.WALL[1] / 2])
        return planar(*p_WS[:2], p_WS[2] + kit_shapes.PIECE_THICKNESS / 2, yaw_of(X_WB))

    def fitted(self, k: int) -> bool:
        """Object k lies in the hole of its shape: 1 cm, 15° modulo its symmetry."""
        return pose_match(self.pose(k), self.goal(k), SHAPES[k].symmetry)

    def stages(self):
        return [Stage(1.0, lambda: float(np.mean([self.fitted(k) for k in range(len(SHAPES))])))]

    def oracle(self):
        """The first object not in its hole, by its suction point, into the hole, turned the
        shortest way to a yaw equivalent to the hole's (not turned if any yaw fits)."""
        k = next((k for k in range(len(SHAPES)) if not self.fitted(k)), 0)
        X_WO, X_WG = self.pose(k), self.goal(k)
        symmetry = SHAPES[k].symmetry
        X_WG = planar(*X_WG.translation(), yaw_of(X_WO)) if symmetry is None else nearest_turn(X_WO, X_WG, symmetry)
        return self.action(X_WO, X_WG, [*SHAPES[k].pick, 0.0])

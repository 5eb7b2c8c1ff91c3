"""sweeping-piles: push a pile of small blocks into a square zone drawn on the table with a spatula.

Ravens' rules: 50 small blocks scattered over a 20 × 20 cm region, a 12 × 12 cm zone at a random
pose; the reward, in one stage, is the fraction of blocks whose (x, y) lies in the zone; 20 steps
at most. The tool is a spatula (`ravens_spatula_cell`: a 10 cm blade in place of the suction cup)
and a step is one push: the action's "pick" pixel is where the push starts, its "place" pixel
where it ends (their θ is not used: the blade is always across the push). The blade comes down at
the start with its edge TABLE_CLEARANCE over the table, goes straight to the end and lifts
(`planning.MotionPlanner._plan_push` with `push_length`). Here the zone is a marker nothing
touches and the pile's region never overlaps it. The oracle pushes the block farthest from the
zone's centre from just behind it to just short of the centre, sweeping what lies on the way.
"""

from __future__ import annotations

import numpy as np

from drake_manip.objects import sample_drop_poses
from drake_manip.planning import PUSH_ABOVE
from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens import shapes
from drake_manip.ravens.env import DROP_TRIES, RavensEnv, Stage, in_zone, planar

BLOCKS = 50
BLOCK_SIZE = 0.012           # m: the cubes' side
# kg/m³: each cube weighs 18 g, the lightest toy block's mass, the least that the cell's "lagged"
# contact at 8 ms keeps stable (objects.HYDROELASTIC_MODULUS_PA); at the cubes' 650 kg/m³ (2.2 g)
# blocks dropped onto one another in the pile shot off at up to 157 m/s.
BLOCK_DENSITY = 0.018 / BLOCK_SIZE**3
PILE_SIZE = 0.20             # m: the square the blocks are scattered over
ZONE_SIZE = (0.12, 0.12)     # m
MARGIN = 0.05                # m: the pile and the zone keep this far in from the workspace's bounds
BEHIND = 0.025               # m: an oracle push starts this far behind its block (blade clear of it)
SHORT = 0.04                 # m: ... and ends this far short of the zone's centre (the swept heap goes on)
MIN_PUSH = 0.01              # m: a shorter push is not simulated


class SweepingPiles(RavensEnv):
    task = "sweeping-piles"
    max_steps = 20
    scenario = "ravens_spatula_cell"

    def models(self):
        blocks = [shapes.block(f"block_{i}", "blue", (BLOCK_SIZE,) * 3, BLOCK_DENSITY) for i in range(BLOCKS)]
        return blocks, [shapes.zone("zone", ZONE_SIZE, "green", collision=False)]

    def _spawn(self, rng):
        c_zone, c_pile = self._centres(rng)
        self.fix(0, planar(*c_zone, 0.0, rng.uniform(-np.pi, np.pi)))
        half = PILE_SIZE / 2
        poses = sample_drop_poses(self.object_specs, c_pile - half, c_pile + half, 0.0, rng, gap=0.0005)
        for i, X_WO in enumerate(poses):
            self.set_pose(i, X_WO)

    @staticmethod
    def _centres(rng) -> tuple[np.ndarray, np.ndarray]:
        """(zone, pile) centres, both MARGIN inside the workspace, their bounding circles apart."""
        apart = PILE_SIZE / np.sqrt(2) + np.hypot(*ZONE_SIZE) / 2
        lo, hi = spec.BOUNDS[:2, 0] + MARGIN, spec.BOUNDS[:2, 1] - MARGIN
        zone_in, pile_in = np.hypot(*ZONE_SIZE) / 2, PILE_SIZE / 2
        for _ in range(DROP_TRIES):
            c_zone = rng.uniform(lo + zone_in, hi - zone_in)
            c_pile = rng.uniform(lo + pile_in, hi - pile_in)
            if np.linalg.norm(c_zone - c_pile) > apart:
                return c_zone, c_pile
        raise ValueError(f"no zone and pile {apart:.2f} m apart found in {DROP_TRIES} draws")

    def inside(self) -> np.ndarray:
        """Which blocks lie in the zone (their centre's (x, y); parked ones are out)."""
        p_WB = np.array([self.pose(i).translation() for i in range(BLOCKS)]).T
        return in_zone(self.fixture_pose(0), ZONE_SIZE, p_WB)

    def stages(self):
        return [Stage(1.0, lambda: float(self.inside().mean()))]

    def oracle(self):
        """From BEHIND the block outside the zone farthest from its centre to SHORT of the centre."""
        c = self.fixture_pose(0).translation()[:2]
        out = [i for i in np.flatnonzero(~self.inside()) if self.in_play(i)] or [0]
        p = np.array([self.pose(i).translation()[:2] for i in out])
        far = p[int(np.argmax(np.linalg.norm(p - c, axis=1)))]
        d = (c - far) / max(np.linalg.norm(c - far), 1e-9)
        theta = float(np.arctan2(d[1], d[0]))
        start, end = (np.clip(spec.xy_to_pixel(q), 0, [spec.HEIGHT - 1, spec.WIDTH - 1])
                      for q in (far - BEHIND * d, c - SHORT * d))
        return {"pick": np.array([*start, theta], np.float32), "place": np.array([*end, theta], np.float32)}

    def _act(self, start: np.ndarray, end: np.ndarray) -> dict:
        """One push with the blade from the start pixel to the end one, then home."""
        xy0, xy1 = spec.pixel_to_xy(start[0], start[1]), spec.pixel_to_xy(end[0], end[1])
        length = float(np.linalg.norm(np.subtract(xy1, xy0)))
        if length < MIN_PUSH:
            return {"push_status": "skipped"}
        theta = float(np.arctan2(xy1[1] - xy0[1], xy1[0] - xy0[0]))
        # The planner puts the blade's edge PUSH_ABOVE over the given surface, at least
        # TABLE_CLEARANCE over the table: this asks for the lowest.
        z = self.station.scenario.workspace.table_height - PUSH_ABOVE
        result = self._run("push", [*xy0, z], theta, symmetric=True, push_length=length)
        if result is None or result.status != "infeasible":
            self._run("home")
        return {"push_status": "simulation_failed" if result is None else result.status}

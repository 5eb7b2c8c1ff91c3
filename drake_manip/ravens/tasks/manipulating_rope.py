"""manipulating-rope: lay a rope along the open side of a three-sided square, end to end between
its two open corners.

Ravens' rules: a rope of beads lies on the table at a random pose, a square outline with one side
open ("U") at another; one target point per bead, evenly spaced from one open corner to the other;
a bead counts when its (x, y) is within 2 cm of its target (either end of the rope may go to
either corner: the better of the two assignments counts); the reward is the fraction of beads
that count, in one stage; 20 steps at most. The oracle picks the bead farthest from its target and
places it there (here: at its place in the rope laid straight along the open side).

Here the rope is LINKS beads, each a free body, joined by SAP ball constraints (point to point,
at the middle of each gap) so every link keeps the cell's loose-body machinery (poses, suction
target, settling); a bead on the cup is held by another ball constraint, from the cup to the
bead's centre, while the cup's seal lasts: the cup's own capped spring is tuned to the held body's
mass and would let the rest of the rope, lifted and dragged, pull the bead off. Picks and places
go LIFT high. The "U" is a marker nothing touches, so the rope never snags on it.
"""

from __future__ import annotations

import numpy as np
import trimesh
from pydrake.math import RigidTransform

from drake_manip.objects import hull_object, object_body
from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens import shapes
from drake_manip.ravens.env import RavensEnv, Stage, planar

LINKS = 15
POS_EPS = 0.02               # m: Ravens' tolerance of this task (as recalled; its default is 1 cm)
BEAD_RADIUS = 0.01           # m: 2 cm beads, as wide as the suction cup
PITCH = 0.022                # m between neighbouring beads' centres (a 2 mm gap)
SLACK = 0.01                 # m: the rope laid straight is this much longer than the open side
SIDE = (LINKS - 1) * PITCH - SLACK  # m: the square's side, from the first target to the last
# kg/m³: 18 g per bead, the lightest the cell's "lagged" contact at 8 ms keeps stable
# (sweeping-piles' cubes); the rope weighs 270 g.
BEAD_DENSITY = 0.018 / (4 / 3 * np.pi * BEAD_RADIUS**3)
HOLD_GAP = 0.002             # m: a held bead's surface below the cup's tip
# m: how high a pick lifts and a place carries a bead (the cell's 15 cm would lift the rope whole
# off the table and drag both its ends in).
LIFT = 0.03
MAX_BEND = 0.12              # rad: the spawned rope turns by up to this much at each joint
ROPE_DRAWS = 1000            # draws of the rope's curve and pose before giving up (cheap: no simulation)
MARGIN = 0.04                # m: the rope and the square keep this far in from the workspace's bounds


def bead(name: str):
    """One link of the rope: a sphere (the hull of an icosphere) of BEAD_RADIUS."""
    points = trimesh.creation.icosphere(subdivisions=1, radius=BEAD_RADIUS).vertices
    # No hydroelastic margin: with one, Drake 1.51 fails on this hull ("mesh field element was degenerate").
    return hull_object(name, "bead", [points], BEAD_DENSITY, shapes.COLORS["blue"], margin=0.0)


def square_outline(name: str = "square"):
    """The three sides of a SIDE square at its frame's centre, open on +y (markers, not touched)."""
    w, h = shapes.MARKER
    a = SIDE / 2
    strips = [((SIDE + 2 * w, w, h), (0.0, -a - w / 2, 0.0)),
              ((w, SIDE, h), (-a - w / 2, 0.0, 0.0)), ((w, SIDE, h), (a + w / 2, 0.0, 0.0))]
    return shapes.fixture(name, "square", strips, "green", collision=False)


class ManipulatingRope(RavensEnv):
    task = "manipulating-rope"
    max_steps = 20

    def models(self):
        return [bead(f"bead_{i}") for i in range(LINKS)], [square_outline()]

    def _before_finalize(self, plant, object_instances):
        """Ball constraints joining neighbouring beads at the middle of their gap, and one from the
        cup's tip to each bead's centre (off until the cup seals on that bead)."""
        beads = [object_body(plant, instance) for instance in object_instances]
        half = np.array([PITCH / 2, 0.0, 0.0])
        for a, b in zip(beads, beads[1:]):
            plant.AddBallConstraint(a, half, b, -half)
        cup = plant.GetBodyByName("cup")
        tip = self._tip_in_cup(plant)
        self._holds = [plant.AddBallConstraint(cup, tip, b, np.zeros(3)) for b in beads]

    @staticmethod
    def _tip_in_cup(plant) -> np.ndarray:
        """p_CP: where a held bead's centre P sits in the cup's body frame C (below the tip T)."""
        X_CT = plant.GetFrameByName("tip").GetFixedPoseInBodyFrame()
        return X_CT.multiply([0.0, 0.0, BEAD_RADIUS + HOLD_GAP])

    def _spawn(self, rng):
        (X_WS,) = self.drop_poses([self.fixture_specs[0]], rng, margin=MARGIN)
        self.fix(0, X_WS)
        for i, X_WB in enumerate(self._rope_poses(rng, X_WS)):
            self.set_pose(i, X_WB)
        self._hold(None)

    def _rope_poses(self, rng, X_WS: RigidTransform) -> list[RigidTransform]:
        """The beads' poses along a random gentle curve (each bead's x along its own stretch of the
        rope, so the joints' points coincide), inside the workspace and clear of the square."""
        lo, hi = spec.BOUNDS[:2, 0] + MARGIN, spec.BOUNDS[:2, 1] - MARGIN
        clear = self.fixture_specs[0].radius + BEAD_RADIUS
        for _ in range(ROPE_DRAWS):
            turns = rng.uniform(-MAX_BEND, MAX_BEND) * (np.arange(LINKS) - (LINKS - 1) / 2)
            yaw = rng.uniform(-np.pi, np.pi) + turns
            d = np.stack([np.cos(yaw), np.sin(yaw)], axis=1) * PITCH / 2
            p = np.cumsum(np.vstack([[0.0, 0.0], d[:-1] + d[1:]]), axis=0)
            p += rng.uniform(lo, hi) - p.mean(axis=0)
            inside = np.all((p >= lo + BEAD_RADIUS) & (p <= hi - BEAD_RADIUS))
            if inside and np.linalg.norm(p - X_WS.translation()[:2], axis=1).min() > clear:
                return [planar(x, y, BEAD_RADIUS + 0.001, t) for (x, y), t in zip(p, yaw)]
        raise ValueError(f"no rope pose clear of the square found in {ROPE_DRAWS} draws")

    def targets(self) -> np.ndarray:
        """p_WG (LINKS, 2): the target points, evenly spaced from the open side's corner at -x (in
        the square's frame) to the one at +x."""
        return self._along_open_side(SIDE)

    def _along_open_side(self, length: float) -> np.ndarray:
        """LINKS points (LINKS, 2) evenly spaced over `length` along the open side, centred on it."""
        u = np.linspace(-length / 2, length / 2, LINKS)
        return np.stack([self.fixture_pose(0).multiply([x, SIDE / 2, 0.0])[:2] for x in u])

    def _beads_xy(self) -> np.ndarray:
        return np.array([self.pose(i).translation()[:2] for i in range(LINKS)])

    def fraction(self) -> float:
        """The reward: the fraction of beads within POS_EPS of their targets, bead 0 at the first
        target or at the last, whichever counts more beads."""
        p, g = self._beads_xy(), self.targets()
        return max(float(np.mean(np.linalg.norm(p - t, axis=1) <= POS_EPS)) for t in (g, g[::-1]))

    def stages(self):
        return [Stage(1.0, self.fraction)]

    def oracle(self):
        """The bead farthest from its place in the rope laid straight along the open side (its
        beads PITCH apart, within SLACK / 2 of their targets, so a place never pulls the rope
        taut), end to end the way round nearer the rope as it lies, to that place (yaw kept)."""
        p, laid = self._beads_xy(), self._along_open_side((LINKS - 1) * PITCH)
        laid = min((laid, laid[::-1]), key=lambda q: np.linalg.norm(p - q, axis=1).sum())
        i = int(np.argmax(np.linalg.norm(p - laid, axis=1)))
        X_WB = self.pose(i)
        return self.action(X_WB, RigidTransform(X_WB.rotation(), [*laid[i], X_WB.translation()[2]]))

    def _run(self, primitive: str, p_W=(0.0, 0.0, 0.0), theta: float = 0.0, **request):
        """The cell's primitive, LIFT high, the cup's bead hold following its seal after every advance."""
        return super()._run(primitive, p_W, theta, pre_height=LIFT, after_advance=lambda: self._hold(self._held()),
                            **request)

    def _hold(self, held: int | None) -> None:
        """Turn on the cup's constraint to bead `held` only (None: all off)."""
        plant, plant_context = self.station.plant, self._plant_context()
        for i, constraint in enumerate(self._holds):
            if plant.GetConstraintActiveStatus(plant_context, constraint) != (i == held):
                plant.SetConstraintActiveStatus(plant_context, constraint, i == held)

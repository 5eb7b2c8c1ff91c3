"""The 11 challenging arrangements (dissertation, chapter 6): clutter removal from hand-made layouts.

Each case is a data file `arrangements/case_NN.txt`, one object a line, `kind x y yaw [z]`:
a toy block kind (objects.TOY_BLOCK_KINDS), its position in the workspace frame K (origin at the
workspace centre on the table top, axes along the world's), the yaw about z in degrees, and
optionally z, the height of the object's bottom above the table (for blocks resting on others).
Blank lines and `#` comments are ignored. The cases hold 4, 5, 3, 5, 5, 6, 3, 6, 6, 5, 4 objects:
tightly packed blocks (about 3 mm apart) and, where the count allows, one isolated block.

The station builds its objects from the scenario's object set, so the env builds a pool of toy
blocks with enough of every kind for its case (`make_objects` cycles through the kinds), puts the
case's blocks at their poses `SPAWN_GAP` above where they rest, parks the rest of the pool, and
lets the scene settle. The task is then clutter removal (`ClutterRemoval`). Each reset moves every
block by a small jitter drawn from its seed (`JITTER`), so that the test runs of a case differ as
they would on a real table instead of repeating one deterministic episode.
"""

from __future__ import annotations

import collections
import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

from drake_manip import objects
from drake_manip.envs.base import ACTIONS_PER_OBJECT
from drake_manip.envs.clutter import ClutterRemoval

CASES_DIR = Path(__file__).parent / "arrangements"
NUM_CASES = 11
SPAWN_GAP = 0.002  # m between each block and where it rests, at spawn
# Largest shift (m, along x and y) and turn (degrees) of a block per reset: two neighbours moving
# towards each other close at most 2 x 0.75 mm plus 0.87 mm of a 10 cm block's corner swing,
# inside the ~3 mm gaps of the packed cases, so no pair starts interpenetrating.
JITTER = (0.00075, 0.5)


@dc.dataclass(frozen=True)
class Placement:
    """One block of a case: kind, position p_KO (x, y) in the workspace frame, yaw, bottom height."""

    kind: str
    xy: tuple[float, float]
    yaw_deg: float
    z: float = 0.0


def case_path(case: int) -> Path:
    """The data file of case `case` (1..11)."""
    if not 1 <= case <= NUM_CASES:
        raise ValueError(f"case must be 1..{NUM_CASES}, got {case}")
    return CASES_DIR / f"case_{case:02d}.txt"


def load_case(case: int) -> list[Placement]:
    """Parse one case file; errors name the file and line."""
    path = case_path(case)
    placements = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        where = f"{path.name}:{number}"
        if fields[0] not in objects.TOY_BLOCK_KINDS or len(fields) not in (4, 5):
            raise ValueError(f"{where}: expected 'kind x y yaw [z]' with kind one of "
                             f"{objects.TOY_BLOCK_KINDS}, got {line!r}")
        try:
            values = [float(v) for v in fields[1:]]
        except ValueError:
            raise ValueError(f"{where}: x, y, yaw and z must be numbers, got {line!r}") from None
        placements.append(Placement(fields[0], (values[0], values[1]), values[2], *values[3:]))
    return placements


def pool_size(layout: list[Placement]) -> int:
    """Toy blocks to build so that every kind appears as often as the layout needs it."""
    most = max(collections.Counter(p.kind for p in layout).values())
    return most * len(objects.TOY_BLOCK_KINDS)


class ChallengingArrangements(ClutterRemoval):
    """Clutter removal from the hand-made layout of test case `case` (1..11).

    The seed given to `reset` draws each block's jitter (uniform within `jitter`, shift in m
    and turn in degrees; (0, 0) gives the authored layout on every seed). Keyword arguments go
    to `PrimitiveEnv`; the action cap defaults to ACTIONS_PER_OBJECT per block of the case.
    """

    def __init__(self, case: int = 1, *, max_actions: int | None = None,
                 jitter: tuple[float, float] = JITTER, **kwargs):
        self.case, self.jitter = case, jitter
        self.layout = load_case(case)
        super().__init__(pool_size(self.layout), object_set="toy_blocks", drop_box=False,
                         max_actions=max_actions or ACTIONS_PER_OBJECT * len(self.layout), **kwargs)
        free = collections.defaultdict(list)
        for i, spec in enumerate(self.station.objects):
            free[spec.kind].append(i)
        self.assignment = [free[p.kind].pop(0) for p in self.layout]  # pool object of each block

    def authored_pose(self, block: int) -> RigidTransform:
        """X_WO where block `block` of the layout rests (its frame at its bounding-box centre)."""
        p = self.layout[block]
        spec = self.station.objects[self.assignment[block]]
        ws = self.obs_workspace
        center = np.array([ws.x_min, ws.y_min]) + ws.size / 2
        resting = ws.z_table + p.z + spec.half_height - 0.001  # half_height carries a 1 mm margin
        return RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(p.yaw_deg)), [*(center + p.xy), resting])

    def _spawn(self, rng: np.random.Generator, options: dict) -> None:
        plant, plant_context = self.station.plant, self._plant_context()
        for i in sorted(set(range(len(self.station.objects))) - set(self.assignment)):
            self._park(i)
        shift, turn = self.jitter
        for block, i in enumerate(self.assignment):
            X_WO = self.authored_pose(block)
            dx, dy = rng.uniform(-shift, shift, size=2)
            R = RotationMatrix.MakeZRotation(np.deg2rad(rng.uniform(-turn, turn))) @ X_WO.rotation()
            plant.SetFreeBodyPose(plant_context, self._bodies[i],
                                  RigidTransform(R, X_WO.translation() + [dx, dy, SPAWN_GAP]))
            plant.SetFreeBodySpatialVelocity(plant_context, self._bodies[i], SpatialVelocity(np.zeros(3), np.zeros(3)))
        instances = [self.station.object_instances[i] for i in self.assignment]
        objects.settle(self.simulator, plant, instances, z_floor=self.obs_workspace.z_table - 0.05)

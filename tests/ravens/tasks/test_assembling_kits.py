"""assembling-kits: the kit's geometry (pockets that fit their shapes and stay apart), the spawn
on the table off the kit, and the reward on hand-placed objects (real Drake cell, rendered
cameras)."""

import itertools

import numpy as np
import pytest

from drake_manip.ravens import heightmap_spec as spec
from drake_manip.ravens import kit_shapes
from drake_manip.ravens.env import in_zone, planar, yaw_of
from drake_manip.ravens.kit_shapes import CLEARANCE, KIT_SIZE, SHAPES, SLOTS_XY, WALL, grown, wall_hulls


def _area(polygon: np.ndarray) -> float:
    """Signed area (positive counter-clockwise), by the shoelace formula."""
    x, y = polygon.T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _reach(shape, grow: float) -> float:
    """The largest distance from the shape's origin of its outline grown by `grow`."""
    return float(np.linalg.norm(grown(shape.outline, grow), axis=1).max())


def test_pockets_grow_the_outlines_and_do_not_reach_into_each_other():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert grown(square, 0.1) == pytest.approx(np.array([[-0.1, -0.1], [1.1, -0.1], [1.1, 1.1], [-0.1, 1.1]]))
    for shape in SHAPES:
        points = shape.outline
        assert (points.min(axis=0) + points.max(axis=0)) / 2 == pytest.approx([0.0, 0.0], abs=1e-12)
        assert _area(points) > 0 and sum(_area(p) for p in shape.parts) == pytest.approx(_area(points))
        assert 0.05 <= np.ptp(points, axis=0).max() <= 0.08  # 5-8 cm across
        assert _area(grown(points, CLEARANCE)) > _area(points)
        walls = np.vstack(wall_hulls(grown(points, CLEARANCE), *WALL))
        assert np.ptp(walls[:, 2]) == pytest.approx(WALL[1])
    # At any yaws, no pocket's walls reach into a neighbour's hole, and every pocket is on the board.
    walls_reach = max(_reach(s, CLEARANCE) + WALL[0] for s in SHAPES)
    hole_reach = max(_reach(s, CLEARANCE) for s in SHAPES)
    spacing = min(np.linalg.norm(a - b) for a, b in itertools.combinations(SLOTS_XY, 2))
    assert walls_reach + hole_reach < spacing
    assert np.all(np.abs(SLOTS_XY) + walls_reach < np.array(KIT_SIZE[:2]) / 2)


def _outline_in_world(env, k):
    X_WO = env.pose(k)
    return X_WO.multiply(np.column_stack([SHAPES[k].outline, np.zeros(len(SHAPES[k].outline))]).T)


def test_objects_spawn_in_the_workspace_off_the_kit_and_pockets_on_it(kits):
    env = kits.unwrapped
    for seed in (0, 7):
        _, info = kits.reset(seed=seed)
        assert info["task_reward"] == 0.0
        X_kit = env.fixture_pose(0)
        slots = set()
        for k in range(len(SHAPES)):
            p_WQ = _outline_in_world(env, k)
            assert np.all((p_WQ[:2].T >= spec.BOUNDS[:2, 0]) & (p_WQ[:2].T <= spec.BOUNDS[:2, 1]))
            assert not in_zone(X_kit, KIT_SIZE[:2], p_WQ).any()
            p_KG = X_kit.inverse().multiply(env.goal(k).translation())
            slots.add(int(np.argmin(np.linalg.norm(SLOTS_XY - p_KG[:2], axis=1))))
            assert np.min(np.linalg.norm(SLOTS_XY - p_KG[:2], axis=1)) == pytest.approx(0.0, abs=1e-9)
            assert p_KG[2] == pytest.approx(KIT_SIZE[2] / 2 + kit_shapes.PIECE_THICKNESS / 2, abs=1e-9)
        assert slots == set(range(len(SHAPES)))  # one shape per slot


def test_reward_counts_objects_in_their_own_hole_at_an_equivalent_yaw(kits):
    kits.reset(seed=1)
    env = kits.unwrapped
    names = [s.name for s in SHAPES]
    hexagon, disk, plus, ell, zee = (names.index(n) for n in ("hexagon", "disk", "plus", "ell", "zee"))
    (stage,) = env.stages()

    def put(k, X_WG, turn=0.0):
        env.set_pose(k, planar(*X_WG.translation(), yaw_of(X_WG) + turn))

    put(hexagon, env.goal(hexagon), np.pi / 3)        # a sixth of a turn: the same hexagon
    put(disk, env.goal(disk), 1.0)                    # any yaw fits the disk
    put(zee, env.goal(zee), np.pi + np.deg2rad(10))   # half a turn, 10° off: inside the 15°
    assert env.fitted(hexagon) and env.fitted(disk) and env.fitted(zee)
    assert stage.fraction() == pytest.approx(3 / 5)
    put(plus, env.goal(plus), np.pi / 4)              # an eighth of a turn off its quarter-turn symmetry
    put(ell, env.goal(ell), np.pi)                    # the L has no symmetry
    assert not env.fitted(plus) and not env.fitted(ell)
    put(disk, env.goal(hexagon))                      # the disk in the hexagon's hole
    assert not env.fitted(disk) and stage.fraction() == pytest.approx(2 / 5)
    X_WG = env.goal(ell)
    env.set_pose(ell, planar(*X_WG.multiply([0.015, 0.0, 0.0])[:2], X_WG.translation()[2], yaw_of(X_WG)))
    assert not env.fitted(ell)                        # 1.5 cm off: outside Ravens' 1 cm
    put(ell, X_WG, np.deg2rad(-12))
    assert env.fitted(ell) and stage.fraction() == pytest.approx(3 / 5)

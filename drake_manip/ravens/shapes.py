"""The objects and fixtures of the Ravens tasks, as `objects.ObjectSpec` models made of boxes.

Sizes follow the Ravens benchmark: 4 cm blocks, an L-shaped block of two 4 cm-wide bars in a
10 cm square, 12 cm bowls. Fixtures and goal zones are loose bodies a task poses and then locks
(`drake_manip.ravens.env`), so every episode can put them somewhere else.
"""

from __future__ import annotations

import numpy as np

from drake_manip.objects import ObjectSpec, box_object

#: Ravens' colour palette (RGBA in [0, 1]).
COLORS = {
    "red": (0.84, 0.22, 0.21, 1.0), "green": (0.30, 0.69, 0.31, 1.0), "blue": (0.13, 0.47, 0.71, 1.0),
    "yellow": (0.93, 0.79, 0.15, 1.0), "purple": (0.58, 0.40, 0.74, 1.0), "orange": (0.95, 0.56, 0.16, 1.0),
    "pink": (0.94, 0.50, 0.70, 1.0), "brown": (0.55, 0.34, 0.29, 1.0), "gray": (0.5, 0.5, 0.5, 1.0),
    "white": (0.95, 0.95, 0.95, 1.0),
}
BLOCK_SIZE = 0.04
BOWL_RADIUS = 0.06
BOWL_RIM_HEIGHT = 0.02
FIXTURE_CLEARANCE = 0.005  # m between the L-shaped block and its fixture's walls, each side
FIXTURE_WALL = (0.01, 0.02)  # thickness, height
MARKER = (0.006, 0.002)  # width, height of a goal zone's strips
CONTAINER_WALL = (0.01, 0.03)  # thickness, height of packing-boxes' container


def fixture(name: str, kind: str, boxes, color: str, collision: bool = True) -> ObjectSpec:
    """A fixture or goal zone made of boxes: rigid, since it is locked where the task puts it
    (without `collision` only drawn: nothing touches it)."""
    return box_object(name, kind, boxes, COLORS[color], rigid=True, collision=collision)


def block(name: str, color: str, size=(BLOCK_SIZE,) * 3, density: float | None = None) -> ObjectSpec:
    """A box-shaped block (a 4 cm cube by default; `density` None: the cubes' of `objects`)."""
    kwargs = {} if density is None else {"density": density}
    return box_object(name, "block", [(tuple(size), (0.0, 0.0, 0.0))], COLORS[color], **kwargs)


#: The L-shaped block's two bars (size, centre) in its frame S: a 10 cm square's bottom and left
#: edges, 4 cm wide, 4 cm tall; S is the centre of that square.
L_BARS = [((0.10, 0.04, 0.04), (0.0, -0.03, 0.0)), ((0.04, 0.06, 0.04), (-0.03, 0.02, 0.0))]


def l_block(name: str, color: str = "red") -> ObjectSpec:
    """The block of block-insertion."""
    return box_object(name, "l_block", L_BARS, COLORS[color])


def _outline_walls(vertices: np.ndarray, thickness: float, height: float) -> list:
    """Boxes along every edge of an axis-aligned counter-clockwise polygon, just outside it (the
    outer corners stay open: nothing the size of a block passes there)."""
    walls = []
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        d = (b - a) / np.linalg.norm(b - a)
        outward = np.array([d[1], -d[0]])  # right of a counter-clockwise edge
        length = np.linalg.norm(b - a)
        centre = (a + b) / 2 + outward * thickness / 2
        size = (length, thickness) if d[0] != 0 else (thickness, length)
        walls.append(((*size, height), (*centre, height / 2)))
    return walls


def insertion_fixture(name: str, color: str = "green") -> ObjectSpec:
    """Walls around the L-shaped block's outline, FIXTURE_CLEARANCE away: the block fits in, its
    frame S at the fixture's own frame when it does."""
    c = FIXTURE_CLEARANCE
    outline = np.array([[-0.05 - c, -0.05 - c], [0.05 + c, -0.05 - c], [0.05 + c, -0.01 + c],
                        [-0.01 + c, -0.01 + c], [-0.01 + c, 0.05 + c], [-0.05 - c, 0.05 + c]])
    walls = _outline_walls(outline, *FIXTURE_WALL)
    return fixture(name, "fixture", walls, color)


def bowl(name: str, color: str) -> ObjectSpec:
    """A shallow square-rimmed bowl: a 2 mm floor inside a rim BOWL_RADIUS from its centre."""
    r, t = BOWL_RADIUS, 0.008
    floor = ((2 * r, 2 * r, 0.002), (0.0, 0.0, 0.001))
    rim = [((2 * r + 2 * t, t, BOWL_RIM_HEIGHT), (0.0, s * (r + t / 2), BOWL_RIM_HEIGHT / 2)) for s in (-1, 1)]
    rim += [((t, 2 * r, BOWL_RIM_HEIGHT), (s * (r + t / 2), 0.0, BOWL_RIM_HEIGHT / 2)) for s in (-1, 1)]
    return fixture(name, "bowl", [floor, *rim], color)


def corner_marker(name: str, size_xy, color: str = "green") -> ObjectSpec:
    """Two strips from a corner C along +x and +y, just outside the box of `size_xy` whose corner
    sits at C (the marker's frame is its bounding-box centre: `corner_of_marker` gives C)."""
    w, h = MARKER
    a, b = size_xy
    strips = [((a + w, w, h), ((a - w) / 2, -w / 2, h / 2)), ((w, b, h), (-w / 2, b / 2, h / 2))]
    return fixture(name, "corner", strips, color)


def zone(name: str, size_xy, color: str = "gray", collision: bool = True) -> ObjectSpec:
    """A flat goal zone MARKER[1] thick (without `collision` a square drawn on the table, that
    pushed objects slide over)."""
    return fixture(name, "zone", [((*size_xy, MARKER[1]), (0.0, 0.0, 0.0))], color, collision)


def pallet(name: str, size_xy, thickness: float, color: str = "gray") -> ObjectSpec:
    """A flat pallet: one slab of `size_xy` (its frame at the slab's centre)."""
    return fixture(name, "pallet", [((*size_xy, thickness), (0.0, 0.0, 0.0))], color)


def container(name: str, inner_xy, wall=CONTAINER_WALL, color: str = "brown") -> ObjectSpec:
    """An open box without a floor: walls of `wall` (thickness, height) just outside an inner
    footprint `inner_xy` centred on the container's frame."""
    a, b = np.asarray(inner_xy, float) / 2
    return fixture(name, "container", _outline_walls(np.array([[-a, -b], [a, -b], [a, b], [-a, b]]), *wall), color)


def corner_of_marker(size_xy) -> np.ndarray:
    """p_BC: the corner C of `corner_marker(size_xy)` in the marker's body frame B."""
    w, h = MARKER
    return np.array([-(size_xy[0] - w) / 2, -(size_xy[1] - w) / 2, -h / 2])

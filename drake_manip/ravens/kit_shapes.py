"""The kit of assembling-kits: five thin shapes, the pockets they fit into, and the kit board.

Each shape is a prism PIECE_THICKNESS thick over a planar outline centred on its bounding box (so
an object's body frame is the outline's frame), built as the union of convex parts. Its pocket is
a ring of walls around the outline grown by CLEARANCE, standing on the kit board: one fixture per
shape, so every episode can put each pocket at its own slot and yaw, as Ravens draws them. The
even-fold shapes are symmetric about their frame's origin, so `symmetry` is a turn about it.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from drake_manip.objects import HYDROELASTIC_MARGIN_M, DENSITY_KG_M3, ObjectSpec, hull_object
from drake_manip.ravens import shapes

PIECE_THICKNESS = 0.015  # m
CLEARANCE = 0.003        # m between a shape's outline and its pocket's walls
WALL = (0.003, 0.006)    # m: thickness and height of a pocket's walls above the board
KIT_SIZE = (0.28, 0.20, 0.005)  # Ravens' kit board
#: Ravens' five slots, (x, y) in the kit's frame.
SLOTS_XY = np.array([[-0.09, 0.045], [0.0, 0.045], [0.09, 0.045], [-0.045, -0.045], [0.045, -0.045]])
POCKET_COLOR = "gray"


@dc.dataclass(frozen=True)
class KitShape:
    """A shape: `outline` (n, 2) counter-clockwise, `parts` convex polygons whose union it is,
    `symmetry` the smallest turn (rad) that maps it onto itself (2π: none; None: any turn, as a
    disk), `pick` the suction point (x, y) on its top face."""

    name: str
    outline: np.ndarray
    parts: tuple[np.ndarray, ...]
    symmetry: float | None
    pick: tuple[float, float]
    color: str


def _rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """The rectangle [x0, x1] × [y0, y1], counter-clockwise."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _regular(n: int, radius: float) -> np.ndarray:
    """A regular n-gon of circumradius `radius`, a vertex on +x."""
    angles = 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _plus(span: float = 0.066, width: float = 0.024) -> KitShape:
    a, w = span / 2, width / 2
    outline = np.array([[-a, -w], [-w, -w], [-w, -a], [w, -a], [w, -w], [a, -w],
                        [a, w], [w, w], [w, a], [-w, a], [-w, w], [-a, w]])
    parts = (_rect(-a, -w, a, w), _rect(-w, w, w, a), _rect(-w, -a, w, -w))
    return KitShape("plus", outline, parts, np.pi / 2, (0.0, 0.0), "blue")


def _ell(side: float = 0.052, width: float = 0.021) -> KitShape:
    s, e = side / 2, -side / 2 + width
    outline = np.array([[-s, -s], [s, -s], [s, e], [e, e], [e, s], [-s, s]])
    parts = (_rect(-s, -s, s, e), _rect(-s, e, e, s))
    return KitShape("ell", outline, parts, 2 * np.pi, ((e - s) / 2, (e - s) / 2), "red")


def _zee(unit: float = 0.02) -> KitShape:
    u = unit
    outline = np.array([[-u / 2, -u], [1.5 * u, -u], [1.5 * u, 0.0], [u / 2, 0.0], [u / 2, u],
                        [-1.5 * u, u], [-1.5 * u, 0.0], [-u / 2, 0.0]])
    parts = (_rect(-u / 2, -u, 1.5 * u, 0.0), _rect(-1.5 * u, 0.0, u / 2, u))
    return KitShape("zee", outline, parts, np.pi, (0.0, 0.0), "yellow")


def _convex(name: str, polygon: np.ndarray, symmetry: float | None, color: str) -> KitShape:
    return KitShape(name, polygon, (polygon,), symmetry, (0.0, 0.0), color)


#: The kit's shapes, one per slot (which slot is drawn every episode).
SHAPES = (
    _convex("hexagon", _regular(6, 0.032), np.pi / 3, "purple"),
    _convex("disk", _regular(16, 0.03), None, "green"),
    _plus(),
    _ell(),
    _zee(),
)


def grown(outline: np.ndarray, distance: float) -> np.ndarray:
    """The outline with every edge moved `distance` outwards (mitred corners), for a pocket."""
    d_next = np.roll(outline, -1, axis=0) - outline
    d_next /= np.linalg.norm(d_next, axis=1, keepdims=True)
    n_next = np.column_stack([d_next[:, 1], -d_next[:, 0]])  # outward: right of a counter-clockwise edge
    n_prev = np.roll(n_next, 1, axis=0)
    miter = (n_prev + n_next) / (1.0 + np.sum(n_prev * n_next, axis=1, keepdims=True))
    return outline + distance * miter


def _prism(polygon: np.ndarray, z0: float, z1: float) -> np.ndarray:
    """The vertices (2n, 3) of a prism over a convex polygon from z0 to z1."""
    n = len(polygon)
    return np.vstack([np.column_stack([polygon, np.full(n, z0)]), np.column_stack([polygon, np.full(n, z1)])])


def wall_hulls(outline: np.ndarray, thickness: float, height: float) -> list[np.ndarray]:
    """One box (its 8 vertices) along every edge of a counter-clockwise outline, just outside it,
    from z = 0 to `height`."""
    hulls = []
    for a, b in zip(outline, np.roll(outline, -1, axis=0)):
        d = (b - a) / np.linalg.norm(b - a)
        out = thickness * np.array([d[1], -d[0]])
        hulls.append(_prism(np.array([a, b, b + out, a + out]), 0.0, height))
    return hulls


def piece(shape: KitShape) -> ObjectSpec:
    """The shape as a pickable object, its frame at the outline's origin, mid-thickness."""
    hulls = [_prism(p, -PIECE_THICKNESS / 2, PIECE_THICKNESS / 2) for p in shape.parts]
    return hull_object(shape.name, "kit_piece", hulls, DENSITY_KG_M3["toy_blocks"], shapes.COLORS[shape.color],
                       margin=HYDROELASTIC_MARGIN_M)


def pocket(shape: KitShape) -> ObjectSpec:
    """The shape's pocket: walls around its outline grown by CLEARANCE (a locked fixture whose
    frame lies over the outline's origin, WALL[1] / 2 above the board)."""
    hulls = wall_hulls(grown(shape.outline, CLEARANCE), *WALL)
    return hull_object(f"{shape.name}_pocket", "pocket", hulls, DENSITY_KG_M3["toy_blocks"],
                       shapes.COLORS[POCKET_COLOR], margin=0.0, rigid=True)


def pocket_offset(shape: KitShape) -> np.ndarray:
    """p_SB (x, y): the pocket fixture's body frame B (its walls' bounding-box centre) from the
    shape's frame S, so a pocket can be posed by its shape's frame."""
    points = np.vstack(wall_hulls(grown(shape.outline, CLEARANCE), *WALL))[:, :2]
    return (points.min(axis=0) + points.max(axis=0)) / 2


def kit_board(name: str = "kit") -> ObjectSpec:
    """The flat board the pockets stand on (its frame at the slab's centre)."""
    return shapes.fixture(name, "kit", [(KIT_SIZE, (0.0, 0.0, 0.0))], "white")

"""Drake-rendered grasp dataset: settled object scenes, RGB-D from the station camera, and grasp
rectangles labelled from the exact scene geometry, written in the Jacquard format.

Scenes. Scene ``i`` is a pure function of ``(config, i)``: a ``SeedSequence([seed, i])`` gives the
number of objects, the object seed, the drop poses, the labeller's samples and whether the scene
is checked physically, so results never depend on how scenes are spread over worker processes.
Each scene builds its own ``grasping_cell`` station (objects are baked into the plant) with the
arm parked out of the camera's view (the preset's `initial_q`), drops the objects on the
table with ``Station.spawn_objects`` and renders colour, depth and labels.

Held-out objects. ``make_objects`` draws every object from one generator seeded with the scene's
``objects.seed``; an object is therefore named by (object seed, position in the scene). The train
split draws object seeds from ``[0, 10^6)``, the test split from ``[10^6, 2·10^6)`` and the
validation split (for choosing the best epoch without looking at the test objects) from
``[2·10^6, 3·10^6)``, so no household or adversarial object of the test or validation split is
ever rendered in training (toy blocks and cubes are fixed shapes: for them the split only changes
layouts).

Labeller (top-down antipodal, the grasp the planner's ``pick`` executes). Every collision piece of
every object is read from the QueryObject (shape and pose X_WG) as an exact convex set: Box and
Convex (Drake's own hull) as half-spaces, Cylinder as a round part between two planes, Sphere as a
ball. One primitive does all the geometry: clipping lines ``p + s·d`` against those sets gives the
entry and exit parameters and the outward normals there. With it:

1. Candidate centres are pixels of the object in the label image, spread by farthest-point
   sampling; each is moved to the object's exact top height z(x, y) (a vertical line) and kept if
   that top point projects onto a pixel that still shows the object (visible, not under another
   object). Each centre gets ``yaws`` evenly spaced yaws with a random offset.
2. The gripper is the plant's own collision boxes (fingers, palm) at full opening, posed in the
   tool frame T, with T placed as ``planning.R_WT_top_down(θ)`` at the tcp height the planner uses
   (``planning.pick_tcp_height``: fingertips the end effector's pick depth below the top at the
   centre, never closer than ``TABLE_CLEARANCE`` to the table). The finger pads sweep lines along
   the grasp axis (a grid over the pad's jaw width and height); the outermost hits on either side are where the closing fingers touch. The centre
   is moved to the midpoint of the two contacts and everything is evaluated again there.
3. A candidate is positive when: both contacts are on the object and no other object lies between
   the open fingers; the grasp is antipodal with friction μ: the outward normals at the contact
   lines lie within the friction cone ``atan(μ)`` about ±axis and about the line joining the two
   contact patches, that line lies in the pads' cone about the axis, and each patch reaches inside
   the pad (not only its outermost jaw lines, where the pad's edge would bear on a face sloping
   away); the contacts lie at least ``clearance`` inside the open fingers (the opening needed,
   contact width plus clearance on each side, fits in the stroke) and are more than the
   planner's minimum grasp width apart; the grasp axis passes within ``com_offset`` of the
   object's centre of mass in the horizontal plane, so that lifting twists the object little
   about the axis (a long box is labelled across its middle, not near its ends, which taught
   the network to grasp long boxes near an end along their length); and the fingers and palm descending vertically to
   that depth touch nothing: the highest point of any object under each box's footprint (points
   4 mm apart looked up in a 2 mm height map of all objects, dilated so that nothing between the
   points is missed) lies below the box's bottom.
4. Up to ``max_grasps_per_object`` positives per object are kept by farthest-point sampling over
   position and grasp angle, and projected into the image with ``grasp.robot_to_image``: width is
   the opening in pixels, jaw length the finger width in pixels, centred on the top point.

Physical check. For a fraction of scenes a station ``with_planner=True`` is built with the same
objects, set to the settled poses of the rendered scene, and some labelled grasps are executed with
``run_primitive("pick")`` from that same state; a label holds when the object rose by 5 cm.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import json
import time
from pathlib import Path

import numpy as np
import scipy.ndimage
from tqdm import tqdm

from drake_manip.camera import back_project, project, transform_points
from drake_manip.datasets.jacquard import write_jacquard_sample
from drake_manip.grasp import GraspRectangle, RobotGrasp, robot_to_image
from drake_manip.parallel import run_episodes
from drake_manip.planning import pick_tcp_height

SPLITS = ("train", "test", "val")
#: Object seeds of a split are drawn from [base, base + OBJECT_SEED_SPAN).
OBJECT_SEED_BASE = {"train": 0, "test": 10**6, "val": 2 * 10**6}
OBJECT_SEED_SPAN = 10**6
HEIGHT_MAP_STEP = 0.002       # m, cell size of the all-objects height map for the approach check
FOOTPRINT_STEP = 0.004        # m, spacing of the points that sample each gripper box's footprint
PAD_LINES = (7, 8)            # closing lines across each pad: jaw direction × height
PAD_INSET = 0.001             # m, lines start this far inside the pad's edges
CONTACT_TOL = 0.001           # m, lines within this of the outermost hit belong to the contact
_EPS = 1e-12


@dc.dataclass(frozen=True)
class SyntheticConfig:
    """What to render and how to label it; every scene is a function of this and its index."""

    object_set: str = "household"
    split: str = "train"
    seed: int = 0
    min_objects: int = 1
    max_objects: int = 4
    difficulty: float = 0.5
    scenario: str = "grasping_cell"
    centres_per_object: int = 32
    yaws: int = 12
    max_grasps_per_object: int = 30
    friction: float = 0.5
    clearance: float = 0.01
    com_offset: float = 0.015
    check_fraction: float = 0.0
    checks_per_scene: int = 1

    def __post_init__(self):
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {self.split!r}")
        if not 1 <= self.min_objects <= self.max_objects:
            raise ValueError(f"need 1 <= min_objects <= max_objects, got {self.min_objects}, {self.max_objects}")
        if not 0.0 <= self.check_fraction <= 1.0:
            raise ValueError(f"check_fraction must be in [0, 1], got {self.check_fraction}")


@dc.dataclass(frozen=True)
class ScenePlan:
    """The random choices of one scene, drawn before anything is built."""

    index: int
    object_seed: int
    count: int
    spawn_seed: np.random.SeedSequence
    label_seed: np.random.SeedSequence
    checked: bool
    check_seed: np.random.SeedSequence

    @property
    def object_id(self) -> str:
        """The Jacquard object id (folder name): the object seed, which names the scene's objects."""
        return f"{self.object_seed:07d}"

    @property
    def image_id(self) -> str:
        """The Jacquard image id ``<n>_<object id>``, n the scene index."""
        return f"{self.index:06d}_{self.object_id}"


def plan_scene(config: SyntheticConfig, index: int) -> ScenePlan:
    """Object seed (inside the split's range), object count and child seeds of scene `index`."""
    spawn, label, check, objects = np.random.SeedSequence([config.seed, index]).spawn(4)
    rng = np.random.default_rng(objects)
    object_seed = OBJECT_SEED_BASE[config.split] + int(rng.integers(OBJECT_SEED_SPAN))
    count = int(rng.integers(config.min_objects, config.max_objects + 1))
    checked = bool(np.random.default_rng(check).random() < config.check_fraction)
    return ScenePlan(index, object_seed, count, spawn, label, checked, check)


# ---------------------------------------------------------------------------------------------
# Exact convex pieces and line clipping.


@dc.dataclass(frozen=True)
class ConvexPiece:
    """One convex collision piece in W: half-spaces A_W·p <= b_W, intersected (when radius is set)
    with the round set |m ∘ (R_WG^T (p - p_WG))| <= radius (m masks the round axes of frame G);
    it lies inside the ball of radius `bound_radius` about p_WS."""

    owner: int
    A_W: np.ndarray
    b_W: np.ndarray
    R_WG: np.ndarray
    p_WG: np.ndarray
    p_WS: np.ndarray
    bound_radius: float
    round_axes: np.ndarray | None = None
    radius: float = 0.0

    def clip(self, p_WO: np.ndarray, d_W: np.ndarray):
        """Lines p_WO + s·d_W (N×3 each, d_W unit): (hit, s_in, s_out, n_in, n_out), the interval
        of s inside the piece and the outward unit normals at its ends (in W)."""
        n = len(p_WO)
        r_OS = self.p_WS - p_WO
        along = np.sum(r_OS * d_W, axis=1)
        near = np.sum(r_OS * r_OS, axis=1) - along**2 <= self.bound_radius**2
        result = (np.zeros(n, dtype=bool), np.full(n, -np.inf), np.full(n, np.inf), np.zeros((n, 3)), np.zeros((n, 3)))
        if near.any():  # only lines through the bounding ball can touch the piece
            for out, value in zip(result, self._clip(p_WO[near], d_W[near])):
                out[near] = value
        return result

    def _clip(self, p_WO: np.ndarray, d_W: np.ndarray):
        n = len(p_WO)
        rows = np.arange(n)
        s_in, s_out = np.full(n, -np.inf), np.full(n, np.inf)
        n_in, n_out = np.zeros((n, 3)), np.zeros((n, 3))
        hit = np.ones(n, dtype=bool)
        if len(self.A_W):
            room = self.b_W - p_WO @ self.A_W.T
            rate = d_W @ self.A_W.T
            with np.errstate(divide="ignore", invalid="ignore"):
                t = room / rate
            upper = np.where(rate > _EPS, t, np.inf)
            lower = np.where(rate < -_EPS, t, -np.inf)
            hit &= ~np.any((np.abs(rate) <= _EPS) & (room < 0), axis=1)
            i_out, i_in = np.argmin(upper, axis=1), np.argmax(lower, axis=1)
            s_out, s_in = upper[rows, i_out], lower[rows, i_in]
            n_out, n_in = self.A_W[i_out], self.A_W[i_in]
        if self.round_axes is not None:
            p_G = (p_WO - self.p_WG) @ self.R_WG * self.round_axes
            d_G = d_W @ self.R_WG * self.round_axes
            a = np.sum(d_G * d_G, axis=1)
            b = np.sum(d_G * p_G, axis=1)
            c = np.sum(p_G * p_G, axis=1) - self.radius**2
            along = a < _EPS
            disc = b * b - a * c
            hit &= np.where(along, c <= 0, disc >= 0)
            root = np.sqrt(np.maximum(disc, 0.0))
            with np.errstate(divide="ignore", invalid="ignore"):
                q_in = np.where(along, -np.inf, (-b - root) / a)
                q_out = np.where(along, np.inf, (-b + root) / a)
            for q, s, normal, tighter in ((q_in, s_in, n_in, q_in > s_in), (q_out, s_out, n_out, q_out < s_out)):
                s[tighter] = q[tighter]
                normal[tighter] = ((p_G[tighter] + q[tighter, None] * d_G[tighter]) / self.radius) @ self.R_WG.T
        hit &= s_in <= s_out
        return hit, s_in, s_out, n_in, n_out


def pieces_of_body(query_object, plant, body, owner: int) -> list[ConvexPiece]:
    """The collision geometry of one object body as exact convex pieces, posed in W."""
    from pydrake.geometry import Box, Convex, Cylinder, Sphere

    inspector = query_object.inspector()
    pieces = []
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry_id)
        X_WG = query_object.GetPoseInWorld(geometry_id)
        R_WG, p_WG = X_WG.rotation().matrix(), X_WG.translation()
        round_axes, radius, p_GS = None, 0.0, np.zeros(3)
        if isinstance(shape, Box):
            half = np.asarray(shape.size()) / 2
            A_G, b_G = np.vstack([np.eye(3), -np.eye(3)]), np.concatenate([half, half])
            bound = float(np.linalg.norm(half))
        elif isinstance(shape, Cylinder):
            A_G, b_G = np.array([[0, 0, 1.0], [0, 0, -1.0]]), np.full(2, shape.length() / 2)
            round_axes, radius = np.array([1.0, 1.0, 0.0]), shape.radius()
            bound = float(np.hypot(radius, shape.length() / 2))
        elif isinstance(shape, Sphere):
            A_G, b_G = np.zeros((0, 3)), np.zeros(0)
            round_axes, radius = np.ones(3), shape.radius()
            bound = radius
        elif isinstance(shape, Convex):
            hull = shape.GetConvexHull()
            A_G = np.array([hull.face_normal(f) for f in range(hull.num_faces())])
            p_GF = np.array([hull.vertex(hull.element(f).vertex(0)) for f in range(hull.num_faces())])
            b_G = np.sum(A_G * p_GF, axis=1)
            p_GV = np.array([hull.vertex(v) for v in range(hull.num_vertices())])
            p_GS = (p_GV.min(axis=0) + p_GV.max(axis=0)) / 2
            bound = float(np.max(np.linalg.norm(p_GV - p_GS, axis=1)))
        else:
            raise TypeError(f"{body.scoped_name()}: no convex labelling model for a {type(shape).__name__}")
        A_W = A_G @ R_WG.T
        pieces.append(ConvexPiece(owner, A_W, b_G + A_W @ p_WG, R_WG, p_WG, X_WG.multiply(p_GS), bound,
                                  round_axes, radius))
    return pieces


def outermost_hits(pieces: list[ConvexPiece], p_WO: np.ndarray, d_W: np.ndarray, reach: float):
    """For lines p_WO + s·d_W, the outermost entry and exit over the pieces that reach into
    |s| < reach, with the normals there: (s_in, s_out, n_in, n_out, owners), where owners maps
    each piece owner to the lines that hit it (s_in = +inf, s_out = -inf on lines hitting none)."""
    n = len(p_WO)
    s_in, s_out = np.full(n, np.inf), np.full(n, -np.inf)
    n_in, n_out = np.zeros((n, 3)), np.zeros((n, 3))
    owners = {}
    for piece in pieces:
        hit, lo, hi, nlo, nhi = piece.clip(p_WO, d_W)
        hit &= (lo < reach) & (hi > -reach)
        owners[piece.owner] = owners.get(piece.owner, np.zeros(n, dtype=bool)) | hit
        better_in, better_out = hit & (lo < s_in), hit & (hi > s_out)
        s_in[better_in], n_in[better_in] = lo[better_in], nlo[better_in]
        s_out[better_out], n_out[better_out] = hi[better_out], nhi[better_out]
    return s_in, s_out, n_in, n_out, owners


def top_heights(pieces: list[ConvexPiece], p_W_xy: np.ndarray, z_floor: float) -> np.ndarray:
    """Highest z of the pieces on vertical lines through xy points (N×2); -inf where none."""
    n = len(p_W_xy)
    origins = np.column_stack([p_W_xy, np.full(n, z_floor)])
    up = np.tile([0.0, 0.0, 1.0], (n, 1))
    z = np.full(n, -np.inf)
    for piece in pieces:
        hit, _, s_out, _, _ = piece.clip(origins, up)
        z[hit] = np.maximum(z[hit], z_floor + s_out[hit])
    return z


class HeightMap:
    """Top heights of all objects on a square grid over their extent, dilated by half a footprint
    sample spacing plus half a cell, so that a lookup at footprint points spaced `sample_step`
    apart sees every cell between them: a conservative "is anything at or above z here" test."""

    def __init__(self, pieces: list[ConvexPiece], z_floor: float, step: float = HEIGHT_MAP_STEP,
                 sample_step: float = FOOTPRINT_STEP):
        radius = int(np.ceil(0.5 * (sample_step + step) / step - 1e-9))
        margin = (radius + 1) * step
        self.lo = np.min([p.p_WS[:2] - p.bound_radius for p in pieces], axis=0) - margin
        self.step = step
        shape = np.ceil((np.max([p.p_WS[:2] + p.bound_radius for p in pieces], axis=0) + margin - self.lo)
                        / step).astype(int) + 1
        z = np.full(shape, -np.inf)
        for piece in pieces:
            c = piece.p_WS[:2]
            i0 = np.floor((c - piece.bound_radius - self.lo) / step).astype(int)
            i1 = np.ceil((c + piece.bound_radius - self.lo) / step).astype(int)
            ii, jj = np.meshgrid(np.arange(i0[0], i1[0] + 1), np.arange(i0[1], i1[1] + 1), indexing="ij")
            ii, jj = ii.ravel(), jj.ravel()
            xy = self.lo + step * np.column_stack([ii, jj])
            z[ii, jj] = np.maximum(z[ii, jj], top_heights([piece], xy, z_floor))
        self.z = scipy.ndimage.maximum_filter(z, size=2 * radius + 1, mode="nearest")

    def max_height(self, p_W_xy: np.ndarray) -> np.ndarray:
        """Height at the cells nearest the points (..., 2); -inf outside the grid."""
        idx = np.rint((p_W_xy - self.lo) / self.step).astype(int)
        inside = np.all((idx >= 0) & (idx < self.z.shape), axis=-1)
        out = np.full(p_W_xy.shape[:-1], -np.inf)
        out[inside] = self.z[idx[inside][:, 0], idx[inside][:, 1]]
        return out


# ---------------------------------------------------------------------------------------------
# The gripper as the plant models it, and the labeller.


@dc.dataclass(frozen=True)
class GripperModel:
    """The open parallel gripper in its tool frame T: collision boxes (finger pads and palm) as
    their footprint grids in T's xy with the T-z of their lowest face, and the pad geometry."""

    footprints_T: list[np.ndarray]  # per box, (K, 2) xy points in T covering its footprint
    bottoms_T: np.ndarray           # per box, T-z of its lowest face (T-z points down at a pick)
    half_opening: float             # inner face of each open finger from the centre plane, m
    pad_x_T: np.ndarray             # jaw-direction offsets of the closing lines, in T
    pad_z_T: np.ndarray             # T-z of the closing lines
    finger_width: float             # along the jaw (T-x), m


def gripper_model(station, context, step: float = FOOTPRINT_STEP) -> GripperModel:
    """Read the open gripper's collision boxes from the plant (context with the fingers open)."""
    from pydrake.geometry import Box

    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    X_TW = station.tool_frame.CalcPoseInWorld(plant_context).inverse()
    query_object = station.diagram.GetOutputPort("query_object").Eval(context)
    inspector = query_object.inspector()
    footprints, bottoms, fingers = [], [], []
    for body_index in plant.GetBodyIndices(station.end_effector):
        body = plant.get_body(body_index)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(geometry_id)
            if not isinstance(shape, Box):
                raise TypeError(f"gripper geometry of {body.name()} is a {type(shape).__name__}, expected boxes")
            X_TG = X_TW @ query_object.GetPoseInWorld(geometry_id)
            corners_G = np.array(np.meshgrid(*[[-h, h] for h in np.asarray(shape.size()) / 2])).reshape(3, -1)
            p_TC = X_TG.multiply(corners_G).T
            lo, hi = p_TC.min(axis=0), p_TC.max(axis=0)
            axes = [np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / step)) + 1)) for i in (0, 1)]
            footprints.append(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2))
            bottoms.append(hi[2])
            if "finger" in body.name():
                fingers.append((lo, hi))
    if len(fingers) != 2:
        raise ValueError(f"expected two finger bodies in {plant.GetModelInstanceName(station.end_effector)}")
    lo, hi = fingers[0]
    half_opening = float(min(abs(lo[1]), abs(hi[1])))
    nx, nz = PAD_LINES
    return GripperModel(
        footprints_T=footprints,
        bottoms_T=np.array(bottoms),
        half_opening=half_opening,
        pad_x_T=np.linspace(lo[0] + PAD_INSET, hi[0] - PAD_INSET, nx),
        pad_z_T=np.linspace(lo[2] + PAD_INSET, hi[2] - PAD_INSET, nz),
        finger_width=float(hi[0] - lo[0]),
    )


@dc.dataclass(frozen=True)
class GraspLabel:
    """One positive top-down grasp: object index, centre on its top p_WG, yaw θ (finger opening
    direction), opening width (m), the contact width it needs (m), and its image rectangle."""

    object_index: int
    p_WG: np.ndarray
    yaw: float
    opening: float
    contact_width: float
    rectangle: GraspRectangle


class AntipodalLabeller:
    """Labels top-down antipodal grasps of every object in one settled scene (module docstring)."""

    def __init__(self, station, context, config: SyntheticConfig):
        from drake_manip.systems.planner import GRASP_MIN_WIDTH

        self.config = config
        self.gripper = gripper_model(station, context)
        self.end_effector = station.scenario.end_effector
        query_object = station.diagram.GetOutputPort("query_object").Eval(context)
        self.pieces = [p for i in range(len(station.objects))
                       for p in pieces_of_body(query_object, station.plant, station.object_body(i), i)]
        self.bodies = [int(station.object_body(i).index()) for i in range(len(station.objects))]
        plant_context = station.plant.GetMyContextFromRoot(context)
        self.p_WScm_xy = np.array([station.plant.CalcCenterOfMassPositionInWorld(plant_context, [instance])[:2]
                                   for instance in station.object_instances]).reshape(-1, 2)
        self.K = station.camera_info.intrinsic_matrix()
        self.X_WC = station.X_WC.GetAsMatrix4()
        self.X_CW = station.X_WC.inverse().GetAsMatrix4()
        self.z_table = station.scenario.workspace.table_height
        self.z_floor = self.z_table - 1.0
        self.min_width = GRASP_MIN_WIDTH
        self.height_map = HeightMap(self.pieces, self.z_floor)

    def label(self, label_image: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> list[GraspLabel]:
        """Positive grasps of every object visible in the rendered label/depth images."""
        p_W = transform_points(self.X_WC, back_project(depth, self.K))
        labels = []
        for k, body in enumerate(self.bodies):
            rows, cols = np.nonzero(label_image == body)
            points = p_W[rows, cols]
            points = points[np.all(np.isfinite(points), axis=1)]
            if len(points) == 0:
                continue
            centres = points[_farthest_points(points[:, :2], self.config.centres_per_object, rng), :2]
            labels += self._label_object(k, centres, label_image, rng)
        return labels

    def _own_pieces(self, k: int) -> list[ConvexPiece]:
        """The collision pieces of object k."""
        return [p for p in self.pieces if p.owner == k]

    def _visible_top(self, k: int, xy: np.ndarray, label_image: np.ndarray):
        """Object k's top height at xy points and whether that top point is seen as object k."""
        z = top_heights(self._own_pieces(k), xy, self.z_floor)
        ok = np.isfinite(z)
        p_C = transform_points(self.X_CW, np.column_stack([xy, np.where(ok, z, self.z_table)]))
        uv = np.rint(project(p_C, self.K))
        h, w = label_image.shape
        inside = ok & np.all(np.isfinite(uv), axis=1)
        inside[inside] &= (uv[inside, 0] >= 0) & (uv[inside, 0] < w) & (uv[inside, 1] >= 0) & (uv[inside, 1] < h)
        seen = np.zeros(len(xy), dtype=bool)
        seen[inside] = label_image[uv[inside, 1].astype(int), uv[inside, 0].astype(int)] == self.bodies[k]
        return z, seen

    def _tcp_z(self, z_surface: np.ndarray) -> np.ndarray:
        """Where the planner's pick puts the tcp for a given surface height."""
        return pick_tcp_height(z_surface, self.z_table, self.end_effector)

    def _contacts(self, k: int, xy: np.ndarray, yaw: np.ndarray, z_surface: np.ndarray, pieces):
        """Close the open fingers at each (xy, yaw, surface z) on `pieces`: the outermost contact
        offsets along the grasp axis (s_minus, s_plus), whether everything between the fingers is
        object k, and whether the two contacts make an antipodal grasp (see below)."""
        g = self.gripper
        a = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])   # T-y: the grasp axis
        b = np.column_stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)])  # T-x
        jaw, height = np.meshgrid(g.pad_x_T, g.pad_z_T, indexing="ij")
        p_WO = (np.column_stack([xy, self._tcp_z(z_surface)])[:, None, :] + jaw.reshape(1, -1, 1) * b[:, None, :]
                - height.reshape(1, -1, 1) * np.array([0.0, 0.0, 1.0]))
        n, m = p_WO.shape[:2]
        d_W = np.repeat(a, m, axis=0)
        s_in, s_out, n_in, n_out, owners = outermost_hits(pieces, p_WO.reshape(-1, 3), d_W, g.half_opening)
        s_in, s_out = s_in.reshape(n, m), s_out.reshape(n, m)
        s_plus, s_minus = s_out.max(axis=1), s_in.min(axis=1)
        others = np.zeros(n * m, dtype=bool)
        for owner, hit in owners.items():
            if owner != k:
                others |= hit
        only_k = np.isfinite(s_plus) & ~others.reshape(n, m).any(axis=1)
        # Each contact is the patch of lines within CONTACT_TOL of the outermost hit; the squeeze
        # acts along the line joining the patch centres, which must lie in the friction cone of
        # the pads (about the axis) and, like the axis, in that of every contact normal.
        at_plus = s_out >= s_plus[:, None] - CONTACT_TOL
        at_minus = s_in <= s_minus[:, None] + CONTACT_TOL
        p_WO = p_WO.reshape(n, m, 3)
        c_plus = _mean_where(p_WO + np.where(at_plus, s_out, 0.0)[..., None] * a[:, None, :], at_plus)
        c_minus = _mean_where(p_WO + np.where(at_minus, s_in, 0.0)[..., None] * a[:, None, :], at_minus)
        squeeze = c_plus - c_minus
        squeeze /= np.maximum(np.linalg.norm(squeeze, axis=1, keepdims=True), _EPS)
        cos_cone = np.cos(np.arctan(self.config.friction))
        antipodal = np.sum(squeeze * a, axis=1) >= cos_cone
        for direction in (a, squeeze):
            antipodal &= np.all((np.einsum("nmi,ni->nm", n_out.reshape(n, m, 3), direction) >= cos_cone)
                                | ~at_plus, axis=1)
            antipodal &= np.all((np.einsum("nmi,ni->nm", n_in.reshape(n, m, 3), -direction) >= cos_cone)
                                | ~at_minus, axis=1)
        # A patch met only by the pad's outermost jaw lines means the object's extreme lies past
        # the pad's side edge: that edge would bear on a face sloping away, and the object turns out.
        nx, nz = len(g.pad_x_T), len(g.pad_z_T)
        for at in (at_plus, at_minus):
            antipodal &= at.reshape(n, nx, nz)[:, 1:-1].any(axis=(1, 2))
        return s_minus, s_plus, only_k, antipodal

    def _approach_free(self, xy: np.ndarray, yaw: np.ndarray, z_surface: np.ndarray) -> np.ndarray:
        """Whether every gripper box descending vertically to the pick depth stays above all objects."""
        tcp_z = self._tcp_z(z_surface)
        free = np.ones(len(xy), dtype=bool)
        for p_T, bottom_T in sorted(zip(self.gripper.footprints_T, self.gripper.bottoms_T), key=lambda b: len(b[0])):
            i = np.flatnonzero(free)  # smallest boxes first: later ones only test what is still free
            c, s = np.cos(yaw[i])[:, None], np.sin(yaw[i])[:, None]
            # T-x = (-sin θ, cos θ), T-y = (cos θ, sin θ) in W for the top-down tool.
            x = xy[i, None, 0] - p_T[None, :, 0] * s + p_T[None, :, 1] * c
            y = xy[i, None, 1] + p_T[None, :, 0] * c + p_T[None, :, 1] * s
            highest = self.height_map.max_height(np.stack([x, y], axis=-1)).max(axis=1)
            free[i] = highest < tcp_z[i] - bottom_T
        return free

    def _label_object(self, k: int, centres: np.ndarray, label_image: np.ndarray, rng) -> list[GraspLabel]:
        """Steps 1-4 of the module docstring for object k from its candidate centres (xy)."""
        cfg = self.config
        offset = rng.uniform(0, np.pi / cfg.yaws)
        yaws = offset + np.pi * np.arange(cfg.yaws) / cfg.yaws - np.pi / 2
        xy = np.repeat(centres, cfg.yaws, axis=0)
        yaw = np.tile(yaws, len(centres))
        z0, seen = self._visible_top(k, xy, label_image)
        xy, yaw, z0 = xy[seen], yaw[seen], z0[seen]
        # Where the closing fingers would centre on object k alone; then the full test there.
        s_minus, s_plus, touched, _ = self._contacts(k, xy, yaw, z0, self._own_pieces(k))
        axis = np.column_stack([np.cos(yaw), np.sin(yaw)])
        xy = xy[touched] + ((s_plus + s_minus) / 2)[touched, None] * axis[touched]
        yaw = yaw[touched]
        z1, seen = self._visible_top(k, xy, label_image)
        xy, yaw, z1 = xy[seen], yaw[seen], z1[seen]
        s_minus, s_plus, only_k, antipodal = self._contacts(k, xy, yaw, z1, self.pieces)
        extent = np.maximum(s_plus, -s_minus)
        fits = extent <= self.gripper.half_opening - cfg.clearance
        wide_enough = s_plus - s_minus > self.min_width
        axis = np.column_stack([np.cos(yaw), np.sin(yaw)])
        to_com = self.p_WScm_xy[k] - xy
        near_com = np.abs(axis[:, 0] * to_com[:, 1] - axis[:, 1] * to_com[:, 0]) <= cfg.com_offset
        good = only_k & antipodal & fits & wide_enough & near_com
        good[good] = self._approach_free(xy[good], yaw[good], z1[good])
        if not good.any():
            return []
        xy, yaw, z1 = xy[good], yaw[good], z1[good]
        opening, contact_width = 2 * (extent[good] + cfg.clearance), (s_plus - s_minus)[good]
        features = np.column_stack([xy, 0.01 * np.cos(2 * yaw), 0.01 * np.sin(2 * yaw)])
        keep = _farthest_points(features, cfg.max_grasps_per_object, rng)
        return [self._grasp_label(k, np.array([*xy[i], z1[i]]), yaw[i], opening[i], contact_width[i]) for i in keep]

    def _grasp_label(self, k, p_WG, yaw, opening, contact_width) -> GraspLabel:
        """The label with its image rectangle: opening and finger width projected at p_WG."""
        image = robot_to_image(RobotGrasp(p_WG, yaw, opening), self.K, self.X_WC)
        jaw = robot_to_image(RobotGrasp(p_WG, yaw + np.pi / 2, self.gripper.finger_width), self.K, self.X_WC)
        rectangle = dc.replace(image, length=jaw.width).rectangle()
        return GraspLabel(k, p_WG, float(yaw), float(opening), float(contact_width), rectangle)


def _mean_where(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean over axis 1 of values (n, m, 3) where mask (n, m) is set (zeros where none is)."""
    return np.sum(values * mask[..., None], axis=1) / np.maximum(mask.sum(axis=1), 1)[:, None]


def _farthest_points(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of up to `count` rows spread out by greedy farthest-point sampling (random start)."""
    chosen = [int(rng.integers(len(points)))]
    distance = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < min(count, len(points)):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)


# ---------------------------------------------------------------------------------------------
# Scenes: build, render, label, check, write.


@dc.dataclass
class SyntheticScene:
    """One rendered, labelled scene: images, the objects' bodies, names and settled poses X_WO."""

    plan: ScenePlan
    rgb: np.ndarray
    depth: np.ndarray
    label_image: np.ndarray
    object_names: list[str]
    object_kinds: list[str]
    object_bodies: list[int]
    X_WO: list[np.ndarray]
    grasps: list[GraspLabel]

    @property
    def rectangles(self) -> np.ndarray:
        """All grasp rectangles of the scene, corners (N, 4, 2)."""
        return np.array([g.rectangle.corners for g in self.grasps]).reshape(-1, 4, 2)


def scene_scenario(config: SyntheticConfig, plan: ScenePlan):
    """The configured scenario with the scene's objects, dropped straight onto the table."""
    from drake_manip.scenario import load_scenario

    scenario = load_scenario(config.scenario)
    obj = scenario.objects
    obj.set, obj.count, obj.seed, obj.difficulty, obj.drop_box = (
        config.object_set, plan.count, plan.object_seed, config.difficulty, False)
    return scenario


def _require_clear_view(station, label_image: np.ndarray) -> None:
    """Fail loudly if any part of the robot shows in the image (the labels assume it does not)."""
    plant = station.plant
    robot = [int(b) for m in (station.arm.model_instance, station.end_effector) for b in plant.GetBodyIndices(m)]
    seen = np.isin(label_image, robot)
    if seen.any():
        raise RuntimeError(f"the robot covers {int(seen.sum())} pixels of the camera image; park it out of view")


def render_scene(config: SyntheticConfig, index: int) -> SyntheticScene:
    """Build scene `index`, drop its objects, render RGB-D and label its grasps."""
    from drake_manip.station import build_station

    plan = plan_scene(config, index)
    station = build_station(scene_scenario(config, plan))
    simulator = station.create_simulator()
    station.spawn_objects(simulator, np.random.default_rng(plan.spawn_seed))
    context = simulator.get_context()
    diagram = station.diagram
    rgb = np.array(diagram.GetOutputPort("color_image").Eval(context).data[..., :3])
    depth = np.array(diagram.GetOutputPort("depth_image").Eval(context).data[..., 0], dtype=np.float32)
    label_image = np.array(diagram.GetOutputPort("label_image").Eval(context).data[..., 0])
    _require_clear_view(station, label_image)
    labeller = AntipodalLabeller(station, context, config)
    grasps = labeller.label(label_image, depth, np.random.default_rng(plan.label_seed))
    plant_context = station.plant.GetMyContextFromRoot(context)
    return SyntheticScene(
        plan=plan, rgb=rgb, depth=depth, label_image=label_image,
        object_names=[s.name for s in station.objects], object_kinds=[s.kind for s in station.objects],
        object_bodies=labeller.bodies,
        X_WO=[station.object_body(i).EvalPoseInWorld(plant_context).GetAsMatrix4()
              for i in range(len(station.objects))],
        grasps=grasps,
    )


def check_scene(config: SyntheticConfig, scene: SyntheticScene, count: int | None = None) -> list[dict]:
    """Execute up to `count` (default config.checks_per_scene) labelled grasps, each from the
    settled scene, on a planner station; one record per grasp with `lifted` the verdict."""
    from pydrake.math import RigidTransform

    from drake_manip.success import object_lifted
    from drake_manip.objects import settle
    from drake_manip.primitives import run_primitive
    from drake_manip.station import build_station

    count = config.checks_per_scene if count is None else count
    if not scene.grasps or count <= 0:
        return []
    rng = np.random.default_rng(scene.plan.check_seed)
    chosen = rng.choice(len(scene.grasps), size=min(count, len(scene.grasps)), replace=False)
    station = build_station(scene_scenario(config, scene.plan), with_planner=True)
    simulator = station.create_simulator()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for i, X_WO in enumerate(scene.X_WO):
        plant.SetFreeBodyPose(plant_context, station.object_body(i), RigidTransform(X_WO))
    settle(simulator, plant, station.object_instances, max_time=0.5)
    settled = simulator.get_context().Clone()
    records = []
    for g in (scene.grasps[i] for i in chosen):
        simulator.get_mutable_context().SetTimeStateAndParametersFrom(settled)
        simulator.Initialize()
        body = station.object_body(g.object_index)
        z_before = body.EvalPoseInWorld(plant.GetMyContextFromRoot(simulator.get_context())).translation()[2]
        outcome = run_primitive(station, simulator, "pick", tuple(g.p_WG), g.yaw)
        z_after = body.EvalPoseInWorld(plant.GetMyContextFromRoot(simulator.get_context())).translation()[2]
        result = outcome.result
        records.append(dict(
            image_id=scene.plan.image_id, object=scene.object_names[g.object_index],
            p_WG=[round(float(v), 5) for v in g.p_WG], yaw=round(g.yaw, 5), opening=round(g.opening, 5),
            status=result.status, message=result.message, grasped=bool(result.grasped),
            rise=round(float(z_after - z_before), 5),
            lifted=result.status != "infeasible" and object_lifted(z_before, z_after),
        ))
    return records


def write_scene(root: Path | str, scene: SyntheticScene) -> None:
    """Write one scene as ``root/<object id>/<index>_<object id>_*`` (Jacquard layout)."""
    plan = scene.plan
    write_jacquard_sample(Path(root) / plan.object_id, plan.image_id, scene.rgb, scene.depth, scene.rectangles)


def scene_record(scene: SyntheticScene, checks: list[dict]) -> dict:
    """What summary.json keeps of a scene."""
    counts = np.bincount([g.object_index for g in scene.grasps], minlength=len(scene.object_names))
    return dict(
        index=scene.plan.index, image_id=scene.plan.image_id, object_seed=scene.plan.object_seed,
        objects=[dict(name=name, kind=kind, grasps=int(count))
                 for name, kind, count in zip(scene.object_names, scene.object_kinds, counts)],
        grasps=len(scene.grasps), checked=scene.plan.checked, checks=checks,
    )


def _make_scene(root: Path, config: SyntheticConfig, index: int) -> dict:
    """Render, write and (when drawn) check one scene; runs in a worker process."""
    scene = render_scene(config, index)
    write_scene(root, scene)
    checks = check_scene(config, scene) if scene.plan.checked else []
    return scene_record(scene, checks)


def generate_dataset(root: Path | str, config: SyntheticConfig, scenes: int, workers: int | None = None,
                     progress: bool = True) -> dict:
    """Render scenes 0..scenes-1 into `root` with `workers` processes (``parallel.run_episodes``:
    each scene is an episode keyed by its index); writes and returns the summary (split, object
    seeds, grasp counts, physical agreement, throughput)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with tqdm(total=scenes, desc="Rendering scenes", disable=not progress) as bar:
        records = run_episodes(functools.partial(_make_scene, root, config), range(scenes), workers=workers,
                               progress=lambda index, record: bar.update())
    wall = time.perf_counter() - start
    summary = summarize(config, records, wall, workers or 1)
    (root / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def summarize(config: SyntheticConfig, records: list[dict], wall: float, workers: int) -> dict:
    """The dataset's summary.json: configuration, split and object seeds, label counts, the
    physical agreement of the checked labels and the measured throughput."""
    per_object = [o["grasps"] for r in records for o in r["objects"]]
    checks = [c for r in records for c in r["checks"]]
    feasible = [c for c in checks if c["status"] != "infeasible"]
    base = OBJECT_SEED_BASE[config.split]
    return dict(
        format="jacquard",
        config=dc.asdict(config),
        split=config.split,
        object_seed_range=[base, base + OBJECT_SEED_SPAN],
        object_seeds=[r["object_seed"] for r in records],
        scenes=len(records),
        grasps=int(sum(r["grasps"] for r in records)),
        grasps_per_object=dict(mean=float(np.mean(per_object)) if per_object else 0.0,
                               min=int(min(per_object, default=0)), max=int(max(per_object, default=0)),
                               objects_without_grasps=int(sum(n == 0 for n in per_object))),
        physical_check=dict(
            scenes_checked=sum(r["checked"] for r in records), grasps_executed=len(checks),
            infeasible=len(checks) - len(feasible), lifted=sum(c["lifted"] for c in feasible),
            agreement=(sum(c["lifted"] for c in feasible) / len(feasible)) if feasible else None,
        ),
        throughput=dict(workers=workers, wall_s=round(wall, 2),
                        scenes_per_s=round(len(records) / wall, 4) if wall > 0 else None),
        scene_records=records,
    )

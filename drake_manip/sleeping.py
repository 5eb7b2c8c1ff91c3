"""Sleeping objects: a loose object at rest, away from the tool and from anything moving, is locked
(Drake's `RigidBody.Lock`), so the contact solver drops its six velocities, and its contacts with
other sleepers and with the fixtures are filtered out (a transient collision filter in the context),
so they are not computed at all; it is unlocked again as soon as the tool, a held object or a
moving object comes near it.

In a 10-object clutter cell most of the contact solve is spent on objects that lie still in the
pile or in the basket while the arm works elsewhere: with them locked, an arm motion that touches
nothing ran 4.6x faster than with them free (0.92x against 4.2x real time). A sleeping object keeps
its pose exactly and its velocity is zero, which is what an object at rest has; waking it only
returns its DOFs to the solve. Nothing sleeps while the `Sleeper` is not updated between advances,
so a station without one behaves as before.

What "near" means is generous on purpose: a sleeper is woken when the end effector's box (grown by
the distance the tool covers in LOOKAHEAD_S, plus WAKE_MARGIN) or the bounding sphere of a moving
object (likewise grown) reaches its own bounding sphere. An object must rest for REST_TIME_S
before it sleeps, so one tipping over or rolling slowly is never frozen mid-way.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.tree import BodyIndex

REST_SPEED = 0.005   # m/s: an object slower than this (origin, and spin times its radius) is at rest
WAKE_SPEED = 0.02    # m/s: an awake object faster than this wakes the sleepers it may reach
REST_TIME_S = 0.25   # s: how long an object must have been at rest before it sleeps
WAKE_MARGIN = 0.02   # m: added to the reach of the tool and of moving objects
LOOKAHEAD_S = 0.1    # s: the reach grows by what the tool or a moving object covers in this time
PARKED_Y = 4.0       # m: objects beyond this y are in the parking row (`objects.park`), never woken


class Sleeper:
    """Locks and unlocks a station's loose objects between simulator advances (`update`).

    `tool_box` (centre p_TB, half extents) is the box in the tool frame T that holds the end
    effector (gripper palm and open fingers, or the suction cup). The sleeper keeps only how long
    each object has been at rest; whether an object sleeps is the context's own lock state, which
    a `drake_manip.snapshot.Snapshot` restores (and then calls `resync` for the collision filter).
    """

    def __init__(self, station, tool_box: tuple[np.ndarray, np.ndarray]):
        plant = self._plant = station.plant
        self._scene_graph = station.scene_graph
        self._tool_frame = station.tool_frame
        self._bodies = [station.object_body(i) for i in range(len(station.objects))]
        self._radius = np.array([np.hypot(s.radius, s.half_height) for s in station.objects])
        self._p_TB, self._half = (np.asarray(v, dtype=float) for v in tool_box)
        # With Drake 1.51's "similar" approximation, SAP fails to converge on a cell with no contact
        # at all once the arm holds still (the RL cell, empty or with every object locked, 28 ms
        # after a hold): one awake object keeps a contact in the problem.
        self._keep_awake = 1 if station.scenario.plant.contact_approximation == "similar" else 0
        self._rest_since = np.full(len(self._bodies), np.inf)
        self._last_time = -np.inf
        self._geometries = [list(plant.GetCollisionGeometriesForBody(b)) for b in self._bodies]
        bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
        self._fixtures = [g for b in bodies if plant.IsAnchored(b) for g in plant.GetCollisionGeometriesForBody(b)]
        self._filter_id = None  # the declaration in force; a context set back to before it no longer holds it
        self._filtered: frozenset[int] = frozenset()
        self.locks = 0   # how many times an object was put to sleep (for benchmarks and tests)
        self.wakes = 0

    def asleep(self, root_context) -> list[int]:
        """Indices of the objects sleeping now (locked in the cell; parked objects are not asleep)."""
        plant_context = self._plant.GetMyContextFromRoot(root_context)
        p_WO = self._positions(plant_context)
        return [i for i, b in enumerate(self._bodies) if b.is_locked(plant_context) and p_WO[i, 1] < PARKED_Y]

    def wake_all(self, root_context) -> None:
        """Unlock every sleeping object (call before changing the scene around them, e.g. lifting
        the drop box away)."""
        plant_context = self._plant.GetMyMutableContextFromRoot(root_context)
        for i in self.asleep(root_context):
            self._bodies[i].Unlock(plant_context)
            self.wakes += 1
        self._rest_since[:] = np.inf
        self._filter(root_context, [], restored=True)

    def resync(self, root_context) -> None:
        """After a context was set back (a snapshot restored): forget rest times and filter contact
        exactly for the objects locked now."""
        self._rest_since[:] = np.inf
        self._last_time = root_context.get_time()
        self._filter(root_context, self.asleep(root_context), restored=True)

    def update(self, root_context) -> None:
        """Wake the sleepers something may reach, then put to sleep the objects that have rested
        REST_TIME_S out of reach of the tool and of every moving object."""
        if root_context.get_time() < self._last_time:  # a context was set back without `resync`
            self.resync(root_context)
        t = self._last_time = root_context.get_time()
        plant_context = self._plant.GetMyMutableContextFromRoot(root_context)
        if not self._bodies:
            return
        p_WO = self._positions(plant_context)
        speed = self._speeds(plant_context)
        locked = np.array([b.is_locked(plant_context) for b in self._bodies])
        in_cell = p_WO[:, 1] < PARKED_Y
        # What may reach a resting object soon: the end effector's box and each moving object's
        # bounding sphere, grown by what they cover in LOOKAHEAD_S.
        X_WT = self._tool_frame.CalcPoseInWorld(plant_context)
        tool_speed = np.linalg.norm(self._tool_frame.CalcSpatialVelocityInWorld(plant_context).translational())
        p_BO = X_WT.inverse().multiply(p_WO.T).T - self._p_TB
        tool_gap = np.linalg.norm(np.maximum(np.abs(p_BO) - self._half, 0.0), axis=1) - tool_speed * LOOKAHEAD_S
        movers = ~locked & in_cell & (speed > WAKE_SPEED)
        reach = self._radius[movers] + speed[movers] * LOOKAHEAD_S
        mover_gap = np.linalg.norm(p_WO[:, None, :] - p_WO[None, movers, :], axis=2) - reach[None, :]
        gap = np.minimum(tool_gap, mover_gap.min(axis=1, initial=np.inf)) - self._radius - WAKE_MARGIN
        threatened = gap < 0.0
        for i in np.flatnonzero(locked & in_cell & threatened):
            self._bodies[i].Unlock(plant_context)
            self.wakes += 1
        resting = ~locked & in_cell & (speed < REST_SPEED)
        self._rest_since[~resting] = np.inf
        self._rest_since[resting] = np.minimum(self._rest_since[resting], t)
        due = np.flatnonzero(resting & ~threatened & (t - self._rest_since >= REST_TIME_S))
        awake = int(np.count_nonzero(~locked & in_cell))
        for i in due[:max(0, awake - self._keep_awake)]:
            self._bodies[i].Lock(plant_context)
            self._rest_since[i] = np.inf
            self.locks += 1
        self._filter(root_context, self.asleep(root_context), restored=False)

    def _filter(self, root_context, sleeping: list[int], restored: bool) -> None:
        """Exclude contact among the sleeping objects and the fixtures (nothing but the sleepers
        changed); the earlier declaration goes first."""
        if frozenset(sleeping) == self._filtered and not restored:
            return
        manager = self._scene_graph.collision_filter_manager(
            self._scene_graph.GetMyMutableContextFromRoot(root_context))
        if self._filter_id is not None:
            manager.RemoveDeclaration(self._filter_id)  # False, and nothing done, where it is not in this context
            self._filter_id = None
        if sleeping:
            ids = [g for i in sleeping for g in self._geometries[i]] + self._fixtures
            self._filter_id = manager.ApplyTransient(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
        self._filtered = frozenset(sleeping)

    def _positions(self, plant_context) -> np.ndarray:
        return np.array([b.EvalPoseInWorld(plant_context).translation() for b in self._bodies]).reshape(-1, 3)

    def _speeds(self, plant_context) -> np.ndarray:
        """Per object: the larger of its origin's speed and its spin times its bounding radius."""
        out = np.empty(len(self._bodies))
        for i, b in enumerate(self._bodies):
            V = b.EvalSpatialVelocityInWorld(plant_context)
            out[i] = max(np.linalg.norm(V.translational()), np.linalg.norm(V.rotational()) * self._radius[i])
        return np.where(np.isfinite(out), out, np.inf)

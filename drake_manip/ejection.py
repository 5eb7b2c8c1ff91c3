"""Catch an object the contact solve throws out of the cell before its state turns non-finite.

Now and then a light block squeezed between the fingers and its neighbours is shot off at
several m/s by a contact solve that went wrong for a step (not a physical impulse): with the
8 ms "lagged" approximation 26 blocks in 316 greedy clutter actions, with "similar" (the RL cell's)
1 in 317. In free flight its angular speed then grows without bound (the step integrates the
gyroscopic term explicitly) until SceneGraph rejects a NaN pose, about 0.4 s later. Objects in
our cells do not move that fast otherwise: free fall from the table to the floor 0.75 m below
ends at 3.8 m/s, and the arm pushes and carries far slower. `EjectionGuard` is a Simulator monitor that stops
`AdvanceTo` at the first step where an object moves faster than `max_speed` or spins faster than
`max_spin`; the caller then takes it out of play (`ejected` says which), as an object that left
the cell, instead of losing the episode.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus

MAX_SPEED_M_S = 4.0       # origin speed above which an object counts as ejected
MAX_SPIN_RAD_S = 200.0    # angular speed above which it does (10 m/s at 5 cm from its origin)


class EjectionGuard:
    """Watches the free `bodies` of `plant` at every step of a simulator it is installed on."""

    def __init__(self, plant, bodies, *, max_speed: float = MAX_SPEED_M_S, max_spin: float = MAX_SPIN_RAD_S):
        if max_speed <= 0 or max_spin <= 0:
            raise ValueError(f"max_speed and max_spin must be positive, got {max_speed}, {max_spin}")
        self._plant = plant
        self._bodies = list(bodies)
        # A free body's generalized velocities are w_WB then v_WB, both expressed in the world.
        starts = np.array([b.floating_velocities_start_in_v() for b in self._bodies], dtype=int)
        self._v_index = starts[:, None] + np.arange(6)
        self.max_speed, self.max_spin = max_speed, max_spin

    def install(self, simulator) -> None:
        """Make `simulator` stop at the first step where a watched body is too fast."""
        simulator.set_monitor(self._monitor)

    def too_fast(self, plant_context) -> np.ndarray:
        """Per watched body: faster than the limits, or its velocity is not finite (a locked body's
        velocity is zero: Drake zeroes it on Lock)."""
        V = self._plant.GetVelocities(plant_context)[self._v_index]
        w_WB, v_WB = V[:, :3], V[:, 3:]
        return ~((np.linalg.norm(v_WB, axis=1) <= self.max_speed) & (np.linalg.norm(w_WB, axis=1) <= self.max_spin))

    def ejected(self, root_context) -> list[int]:
        """Indices (into `bodies`) of the bodies over the limits now."""
        return [int(i) for i in np.flatnonzero(self.too_fast(self._plant.GetMyContextFromRoot(root_context)))]

    def _monitor(self, root_context) -> EventStatus:
        if np.any(self.too_fast(self._plant.GetMyContextFromRoot(root_context))):
            return EventStatus.ReachedTermination(None, "an object moves faster than the ejection limits")
        return EventStatus.Succeeded()

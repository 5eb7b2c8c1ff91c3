"""Metrics of the multi-step tasks (dissertation, chapter 6): completion rate, pick success, action efficiency.

An episode (a test run) is an :class:`EpisodeLog`: the primitive and success flag X of every step,
why it ended, and its ideal number of actions. Over a set of runs:

- completion rate: the fraction of runs that finished the task. The dissertation counts a run as
  complete unless it ended with 10 consecutive failed attempts; our envs also cap the number of
  actions, and a run stopped by that cap did not finish the task either, so only runs whose env
  said ``task_done`` count as complete;
- pick success: successful picks / pick attempts, summed over the completed runs;
- action efficiency: ideal / actual number of actions, per completed run, averaged over them
  (ideal: the number of objects for clutter tasks, 2·(goal − 1) for stacking; :func:`ideal_actions`).

Metrics over no completed run are NaN (undefined, not zero). :func:`learning_curve` gives the
rolling action success and action efficiency of a training run (Fig. 6.11b of the dissertation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: `done_reason` of an episode that finished its task (see drake_manip.envs.base).
TASK_DONE = "task_done"
SIMULATION_FAILED = "simulation_failed"  # the run's simulation raised (not a task outcome)


@dataclass
class EpisodeLog:
    """One episode: per-step primitive names and success flags, the env's `done_reason` (empty
    while running), the ideal number of actions for the task it started with, the objects the
    env took out as ejected by the contact solve (`drake_manip.ejection`), for suction bin picking
    the objects lying outside both bins (None where the env or an older file does not say) and,
    when its simulation failed, the error Drake raised."""

    ideal_actions: int
    primitives: list[str] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    done_reason: str = ""
    error: str = ""
    ejected: int = 0
    recoveries: list[dict] = field(default_factory=list)  # the env's (drake_manip.recovery), spawn included
    outside_bins: int | None = None

    def record(self, primitive: str, success: bool, done_reason: str = "", ejected: int = 0,
               recoveries: list[dict] = (), outside_bins: int | None = None) -> None:
        """Append one step (and the episode's end reason, when the step ended it; `ejected`,
        `recoveries` and `outside_bins` are the env's counts after it)."""
        self.primitives.append(primitive)
        self.successes.append(bool(success))
        self.done_reason = done_reason
        self.ejected = int(ejected)
        self.recoveries = list(recoveries)
        self.outside_bins = None if outside_bins is None else int(outside_bins)

    @property
    def actions(self) -> int:
        return len(self.primitives)

    @property
    def completed(self) -> bool:
        return self.done_reason == TASK_DONE

    @property
    def picks(self) -> int:
        return sum(p == "pick" for p in self.primitives)

    @property
    def successful_picks(self) -> int:
        return sum(p == "pick" and s for p, s in zip(self.primitives, self.successes))

    @property
    def efficiency(self) -> float:
        """ideal / actual actions of a completed episode; NaN if it did not complete."""
        return self.ideal_actions / self.actions if self.completed and self.actions else math.nan

    def to_dict(self) -> dict:
        return {"ideal_actions": self.ideal_actions, "primitives": list(self.primitives),
                "successes": list(self.successes), "done_reason": self.done_reason,
                "ejected": self.ejected, "recoveries": list(self.recoveries),
                **({"outside_bins": self.outside_bins} if self.outside_bins is not None else {}),
                **({"error": self.error} if self.error else {})}

    @classmethod
    def from_dict(cls, d: dict) -> EpisodeLog:
        return cls(int(d["ideal_actions"]), list(d["primitives"]), [bool(s) for s in d["successes"]],
                   str(d["done_reason"]), str(d.get("error", "")), int(d.get("ejected", 0)),
                   list(d.get("recoveries", [])), d.get("outside_bins"))


def ideal_actions(task: str, *, objects: int = 0, goal_height: int = 0, transfers: int = 1) -> int:
    """The fewest actions that finish a task: one pick per object for clutter removal and the
    arrangements; a pick and a place per added block for stacking (2·(goal − 1)); a pick and a
    place per object and transfer for suction bin picking."""
    if task in ("clutter", "arrangements"):
        return objects
    if task == "stacking":
        return 2 * (goal_height - 1)
    if task == "suction":
        return 2 * objects * transfers
    raise ValueError(f"unknown task {task!r}; expected clutter, arrangements, stacking or suction")


def completion_rate(runs: list[EpisodeLog]) -> float:
    """Fraction of runs that finished the task (NaN for no runs)."""
    return sum(r.completed for r in runs) / len(runs) if runs else math.nan


def pick_success(runs: list[EpisodeLog]) -> float:
    """Successful picks / pick attempts over the completed runs (NaN if they made no pick)."""
    done = [r for r in runs if r.completed]
    attempts = sum(r.picks for r in done)
    return sum(r.successful_picks for r in done) / attempts if attempts else math.nan


def action_efficiency(runs: list[EpisodeLog]) -> float:
    """Mean ideal / actual actions over the completed runs (NaN if none completed)."""
    done = [r.efficiency for r in runs if r.completed and r.actions]
    return float(np.mean(done)) if done else math.nan


def summarize(runs: list[EpisodeLog]) -> dict:
    """The three metrics plus the counts they come from."""
    return {"runs": len(runs), "completed": sum(r.completed for r in runs),
            "completion_rate": completion_rate(runs), "pick_success": pick_success(runs),
            "action_efficiency": action_efficiency(runs),
            "actions": sum(r.actions for r in runs), "picks": sum(r.picks for r in runs),
            "simulation_failures": sum(r.done_reason == SIMULATION_FAILED for r in runs),
            "recoveries": sum(len(r.recoveries) for r in runs),
            "recovered": sum(x["recovered"] for r in runs for x in r.recoveries),
            "objects_ejected": sum(r.ejected for r in runs)}


def learning_curve(successes, completed_ideal, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Rolling action success and action efficiency after each training iteration.

    ``successes[t]`` is the success flag of iteration t's primitive; ``completed_ideal[t]`` the ideal
    action count of an episode that completed at iteration t (0 if none did). Over the last
    ``window`` iterations (fewer at the start), action success is the mean flag and efficiency is
    Σ ideal actions of the episodes completed there / actions taken there: ideal / actual, as the
    per-run metric, but defined at every iteration (capped at 1: an episode completed in the
    window may have begun before it).
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    successes = np.asarray(successes, dtype=np.float64)
    completed_ideal = np.asarray(completed_ideal, dtype=np.float64)
    if successes.shape != completed_ideal.shape or successes.ndim != 1:
        raise ValueError(f"expected two 1-D arrays of one length, got {successes.shape} and {completed_ideal.shape}")

    def rolling_sum(x: np.ndarray) -> np.ndarray:
        c = np.concatenate(([0.0], np.cumsum(x)))
        t = np.arange(1, x.size + 1)
        return c[t] - c[np.maximum(t - window, 0)]

    count = np.minimum(np.arange(1, successes.size + 1), window)
    return rolling_sum(successes) / count, np.minimum(rolling_sum(completed_ideal) / count, 1.0)

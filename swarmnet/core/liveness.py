"""Liveness of a run from its true states (pure numpy): who reached the goal, when, and stalls.

A swarm can be safe and still never arrive: one UAV caught at a tree, the rest waiting for it
(issue 12). These metrics say so in ``metrics.json`` instead of only in a plot:

- ``reached_at_s``: per UAV, the first time it was within the goal's tolerance;
- ``all_reached_at_s``: the first time every UAV still flying was within it at once;
- ``longest_stall_s``: the longest time the swarm's centroid took to get ``progress_m``
  (1 m) closer to the goal, counted only while the swarm was not all there. A stall still
  going at the end of the run lasts until the end.

Arrays follow ``metrics.Trajectory``: positions (T, N, 3), NaN where a UAV is absent, and
``t`` the time of each state (the end of its loop).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np

from swarmnet.core.types import Vec3

PROGRESS_M = 1.0
"""How much closer to the goal the centroid must get for the swarm to count as moving."""


def goal_liveness(
    positions: np.ndarray,
    t: np.ndarray,
    uav_ids: Sequence[int],
    goal: Vec3,
    tolerance: float,
) -> tuple[dict[str, object], dict[str, object]]:
    """The ``goal`` keys ``reached_at_s`` (by UAV id), ``all_reached_at_s``, and ``progress``."""
    distances = goal_distances(positions, goal)
    there = all_there(distances, tolerance)
    firsts = reached_at(distances, t, tolerance)
    everyone = float(t[int(np.argmax(there))]) if there.any() else None
    goal_keys: dict[str, object] = {
        "reached_at_s": {str(uid): _tidy(f) for uid, f in zip(uav_ids, firsts, strict=True)},
        "all_reached_at_s": _tidy(everyone),
    }
    stall = longest_stall(centroid_distance(positions, goal), there, t)
    return goal_keys, {"longest_stall_s": _tidy(stall)}


def _tidy(seconds: float | None) -> float | None:
    """Times are multiples of the loop period: 46.3, not 463 * 0.1 = 46.300000000000004."""
    return None if seconds is None else round(seconds, 6)


def goal_distances(positions: np.ndarray, goal: Vec3) -> np.ndarray:
    """(T, N) distance of every UAV to the goal each loop (NaN where absent)."""
    return np.linalg.norm(positions - np.asarray(goal, dtype=float), axis=2)


def reached_at(distances: np.ndarray, t: np.ndarray, tolerance: float) -> list[float | None]:
    """Per UAV, the first time its goal distance was within ``tolerance`` (None if never)."""
    within = distances <= tolerance  # NaN compares False: an absent UAV is not there
    first = np.argmax(within, axis=0)
    return [float(t[k]) if within[k, i] else None for i, k in enumerate(first.tolist())]


def all_there(distances: np.ndarray, tolerance: float) -> np.ndarray:
    """(T,) whether every UAV present that loop was within ``tolerance`` (False if none is)."""
    present = np.isfinite(distances)
    within = distances <= tolerance
    return np.all(within | ~present, axis=1) & np.any(present, axis=1)


def all_reached_at(distances: np.ndarray, t: np.ndarray, tolerance: float) -> float | None:
    """The first time every UAV still flying was within ``tolerance`` at once (None if never)."""
    there = all_there(distances, tolerance)
    return float(t[int(np.argmax(there))]) if there.any() else None


def centroid_distance(positions: np.ndarray, goal: Vec3) -> np.ndarray:
    """(T,) distance of the centroid of the UAVs present each loop to the goal (NaN if none)."""
    present = np.isfinite(positions[..., 0])
    counts = present.sum(axis=1)
    sums = np.where(present[..., None], positions, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = sums / counts[:, None]
    return np.linalg.norm(centroid - np.asarray(goal, dtype=float), axis=1)


def longest_stall(
    centroid_dist: np.ndarray,
    there: np.ndarray,
    t: np.ndarray,
    progress_m: float = PROGRESS_M,
) -> float:
    """Longest stall of a whole run (see ``StallTracker``), 0.0 if it never stalled."""
    tracker = StallTracker(progress_m)
    for tk, dk, th in zip(t.tolist(), centroid_dist.tolist(), there.tolist(), strict=True):
        tracker.update(tk, dk, th)
    return tracker.longest_s


class StallTracker:
    """The longest stall so far, fed one state at a time (the run's metric and the dashboard).

    From every state ``a`` at which the swarm is not all at the goal, a stall lasts until the
    first later state at which the centroid is ``progress_m`` closer to the goal than at
    ``a``, or the swarm is all there; while neither has happened it is still open and lasts
    up to the newest state. So a swarm that never moves stalls from its first state to its
    last, and an oscillating one (closer, farther, closer) stalls all along.

    Each state is opened once and closed once: the open ones wait in a heap by distance (the
    farthest close first) and the earliest still open is found in a heap by time, with
    closed entries skipped when they come up. O(log T) per state.
    """

    def __init__(self, progress_m: float = PROGRESS_M) -> None:
        if not progress_m > 0:
            raise ValueError(f"progress_m: must be > 0, got {progress_m!r}")
        self.progress_m = progress_m
        self._by_distance: list[tuple[float, int, float]] = []  # (-distance, id, t)
        self._by_time: list[tuple[float, int]] = []  # (t, id)
        self._open: set[int] = set()
        self._next_id = 0
        self._closed_longest = 0.0
        self._now: float | None = None

    def update(self, t: float, distance: float, there: bool) -> None:
        """Take in the state at time ``t``: the centroid's goal ``distance`` (NaN: no UAV)."""
        self._now = t
        if math.isnan(distance):
            distance = math.inf
        if there:
            self._close_all(t)
            return
        while self._by_distance and -self._by_distance[0][0] - self.progress_m >= distance:
            _, ident, opened_at = heapq.heappop(self._by_distance)
            self._open.discard(ident)
            self._closed_longest = max(self._closed_longest, t - opened_at)
        ident = self._next_id
        self._next_id += 1
        heapq.heappush(self._by_distance, (-distance, ident, t))
        heapq.heappush(self._by_time, (t, ident))
        self._open.add(ident)

    def _close_all(self, t: float) -> None:
        earliest = self.open_since
        if earliest is not None:
            self._closed_longest = max(self._closed_longest, t - earliest)
        self._by_distance.clear()
        self._by_time.clear()
        self._open.clear()

    @property
    def open_since(self) -> float | None:
        """When the oldest stall still open began (None if none is open)."""
        while self._by_time and self._by_time[0][1] not in self._open:
            heapq.heappop(self._by_time)
        return self._by_time[0][0] if self._by_time else None

    @property
    def current_s(self) -> float:
        """How long the oldest stall still open has lasted up to the newest state."""
        since = self.open_since
        return 0.0 if since is None or self._now is None else self._now - since

    @property
    def longest_s(self) -> float:
        """The longest stall so far, an open one counted up to the newest state."""
        return max(self._closed_longest, self.current_s)


class GoalWatch:
    """Arrivals and stalls of a live run, fed state by state (the dashboard's goal line).

    ``arrive`` takes one UAV's state as it comes; ``swarm`` the newest positions of every UAV
    still flying, once per new loop. The same definitions as the run's ``metrics.json``.
    """

    def __init__(self, goal: Vec3, tolerance: float, progress_m: float = PROGRESS_M) -> None:
        self.goal = goal
        self.tolerance = tolerance
        self.reached_at: dict[int, float] = {}
        self.all_reached_at: float | None = None
        self.stall = StallTracker(progress_m)

    def arrive(self, uav_id: int, t: float, position: Vec3) -> None:
        """One UAV's state at ``t``: its first time within the tolerance is its arrival."""
        if uav_id not in self.reached_at and math.dist(position, self.goal) <= self.tolerance:
            self.reached_at[uav_id] = t

    def swarm(self, t: float, positions: Sequence[Vec3]) -> None:
        """The positions of every UAV flying at ``t``: the centroid's progress, all there."""
        if not positions:
            return
        n = len(positions)
        centroid = tuple(sum(p[axis] for p in positions) / n for axis in range(3))
        there = all(math.dist(p, self.goal) <= self.tolerance for p in positions)
        if there and self.all_reached_at is None:
            self.all_reached_at = t
        self.stall.update(t, math.dist(centroid, self.goal), there)

"""The one evaluation of a flight: safety events, obstacle distances, reach graphs, metrics.

``swarm sim`` (loop by loop), the recorder process (loop by loop, for ``run.mcap``'s events)
and the assembly of a ``swarm run`` (after the run, from the truth messages) all evaluate a
trajectory here, so the same flight gives the same ``metrics.json`` numbers whichever command
flew it (``tests/acceptance/test_sim_run_agree.py``).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmnet.core import liveness
from swarmnet.core import metrics as m
from swarmnet.core.batch_distance import NearGrid, nearest_distance_batch
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.pairs import close_pairs
from swarmnet.errors import SafetyError
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.reach import reach_matrix
from swarmnet.radio.schedule import ScheduleCursor, apply_event
from swarmnet.scenario import Scenario

OBSTACLE_RANGE_M = 10.0
"""Obstacle distances are tracked up to this far; beyond, a UAV counts as clear (inf), and
``min_obstacle_distance_m`` is null if no UAV ever came this close (docs/metrics.md)."""

_NO_ROWS = np.zeros(0, dtype=np.int64)

_REACH_BLOCK = 256
"""Loops per vectorized reach computation (bounds the (loops, N, N, 3) temporary)."""


@dataclass(frozen=True, slots=True)
class SafetyEvent:
    """A collision (``uav_id`` with UAV ``other``) or a penetration (of obstacle ``other``)."""

    t: float
    kind: str
    """``collision`` or ``penetration``."""
    uav_id: int
    other: int

    def as_dict(self) -> dict[str, Any]:
        """The event as ``swarm sim`` and the recorder write it (``/swarm/events``)."""
        what = "with UAV" if self.kind == "collision" else "obstacle"
        return {
            "t": self.t,
            "kind": self.kind,
            "uav_id": self.uav_id,
            "detail": f"{what} {self.other}",
        }


@dataclass
class SafetyCheck:
    """Finds collisions and obstacle penetrations loop by loop, each pair reported once."""

    scenario: Scenario
    collided: set[tuple[int, int]] = field(default_factory=set)
    """(uav, uav) pairs that came closer than two UAV radii."""
    penetrating: set[tuple[int, int]] = field(default_factory=set)
    """(uav, obstacle index) pairs with the UAV's centre within a radius of the surface."""

    def __post_init__(self) -> None:
        self.field = ObstacleField(self.scenario.obstacles)
        self.radius = self.scenario.uav_radius_m
        self._near = NearGrid(self.field, self.radius)

    def loop(
        self,
        t: float,
        ids: Sequence[int],
        positions: np.ndarray,
        pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, list[SafetyEvent]]:
        """(N,) obstacle distances of one loop's (N, 3) ``positions`` and its new events.

        A NaN position (no sample) is skipped and has distance inf. Penetrations come first,
        UAV by UAV, then collisions, pair by pair. ``pairs``: this loop's
        ``core.pairs.close_pairs`` for some ``h >= 2 * uav_radius_m``, if already found.
        """
        # All UAVs' distances at once: FCL's numbers, about one FCL call a UAV.
        distance = nearest_distance_batch(self.field, positions, OBSTACLE_RANGE_M)
        inside = np.flatnonzero(distance < self.radius)
        return distance, self._events(t, ids, positions, inside, pairs)

    def events(
        self,
        t: float,
        ids: Sequence[int],
        positions: np.ndarray,
        pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        near: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[SafetyEvent]:
        """``loop``'s events alone: the same events, without every UAV's distance.

        ``near``: this loop's ``near(positions)``, if already found.
        """
        rows, distance = self.near(positions) if near is None else near
        return self._events(t, ids, positions, rows[distance < self.radius], pairs)

    def near(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of (N, 3) ``positions`` that may be within ``uav_radius_m`` of an obstacle
        and their distances (``loop``'s numbers); every other row certainly is not.

        Only the UAVs a ``NearGrid`` cannot clear (within a few cm of an obstacle's bounding
        box: a few in a forest) get their distance measured, the same FCL query as ``loop``.
        """
        if not len(self.field):  # free space: no grid lookup (0.1 ms a loop at 1000 UAVs)
            return _NO_ROWS, np.zeros(0)
        rows = self._near.rows(positions)
        if not rows.size:
            return rows, np.zeros(0)
        return rows, nearest_distance_batch(self.field, positions[rows], OBSTACLE_RANGE_M)

    def _events(
        self,
        t: float,
        ids: Sequence[int],
        positions: np.ndarray,
        inside: np.ndarray,
        pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    ) -> list[SafetyEvent]:
        """The new events: penetrations of the rows ``inside`` (ascending), then collisions."""
        events: list[SafetyEvent] = []
        for i in inside.tolist():
            p = positions[i].tolist()
            for hit in self.field.within((p[0], p[1], p[2]), self.radius):
                if (ids[i], hit.index) not in self.penetrating:
                    self.penetrating.add((ids[i], hit.index))
                    events.append(SafetyEvent(t, "penetration", ids[i], hit.index))
        near_i, near_j, apart = close_pairs(positions, 2 * self.radius) if pairs is None else pairs
        close = apart < 2 * self.radius
        for i, j in zip(near_i[close].tolist(), near_j[close].tolist(), strict=True):
            if (ids[i], ids[j]) not in self.collided:
                self.collided.add((ids[i], ids[j]))
                events.append(SafetyEvent(t, "collision", ids[i], ids[j]))
        return events


def obstacle_distances(scenario: Scenario, positions: np.ndarray) -> tuple[np.ndarray, SafetyCheck]:
    """(T, N) obstacle distances of a whole trajectory, and the check that walked it."""
    check = SafetyCheck(scenario)
    distance = np.full(positions.shape[:2], math.inf)
    dt = scenario.swarm.loop_period_s
    for k in range(len(positions)):
        distance[k], _ = check.loop((k + 1) * dt, scenario.uav_ids, positions[k])
    return distance, check


def reach_graphs(scenario: Scenario, positions: np.ndarray) -> np.ndarray:
    """(T, N, N) radio-reach graph of every loop from true positions (NaN: reaches nobody).

    The scenario's radio schedule is replayed on a fresh channel, so loop k's graph reflects
    the partitions, blackouts and parameters in force at loop k (events with
    ``t_s <= k * dt``): what the relay applied to that loop's frames.
    """
    channel = RadioChannel(scenario.radio, scenario.seed)
    cursor = ScheduleCursor(scenario.schedule)
    dt = scenario.swarm.loop_period_s
    loops, n = positions.shape[:2]
    reach = np.zeros((loops, n, n), dtype=bool)
    ids = scenario.uav_ids
    start = 0
    for k in range(loops + 1):
        due = cursor.due(k * dt) if k < loops and cursor.pending else []
        if due or k == loops:
            for a in range(start, k, _REACH_BLOCK):
                b = min(k, a + _REACH_BLOCK)
                reach[a:b] = reach_matrix(channel, positions[a:b], ids)
            for event in due:
                # An event the relay refused is refused here too, and changes nothing.
                with contextlib.suppress(ValueError):
                    apply_event(channel, event)
            start = k
    return reach


def compute_metrics(
    scenario: Scenario, trajectory: m.Trajectory, penetrating_pairs: int
) -> dict[str, Any]:
    """The ``metrics.json`` of DESIGN §6 from a whole trajectory (``radio``/``timing`` by caller).

    The dense reference: it needs ``trajectory.reach`` and builds every pair's distance over
    the whole run, (T, N (N - 1) / 2) floats. The runners stream instead
    (``swarmnet.evaluator.Evaluator``: O(N * neighbours) a loop) and give the same numbers
    (``tests/unit/test_evaluator.py``).
    """
    if trajectory.reach is None:
        raise ValueError("compute_metrics needs trajectory.reach (evaluation.reach_graphs)")
    positions = trajectory.positions
    min_pair, n_collisions = m.collisions(positions, scenario.uav_radius_m)
    finite = trajectory.obstacle_distance[np.isfinite(trajectory.obstacle_distance)]
    return metrics_dict(
        scenario,
        positions,
        trajectory.velocities,
        min_pair_distance_m=min_pair,
        collisions=n_collisions,
        min_obstacle_distance_m=float(finite.min()) if finite.size else None,
        obstacle_penetrations=penetrating_pairs,
        lattice=m.lattice_stats(positions, scenario.swarm.separation.distance_m),
        swarm=m.swarm_metrics(trajectory),
    )


def metrics_dict(
    scenario: Scenario,
    positions: np.ndarray,
    velocities: np.ndarray,
    *,
    min_pair_distance_m: float | None,
    collisions: int,
    min_obstacle_distance_m: float | None,
    obstacle_penetrations: int,
    lattice: dict[str, float | None],
    swarm: dict[str, float | int | None],
) -> dict[str, Any]:
    """``metrics.json`` from the pair, obstacle and reach figures and the (T, N, 3) states."""
    start = tuple(np.mean(scenario.initial_positions, axis=0))
    goal = scenario.goal.position if scenario.goal else None
    goal_keys: dict[str, object] = {}
    progress = None
    if scenario.goal is not None:
        # The states' times, for as many loops as were flown (an interrupted run has fewer).
        t = np.arange(1, len(positions) + 1) * scenario.swarm.loop_period_s
        goal_keys, progress = liveness.goal_liveness(
            positions, t, scenario.uav_ids, scenario.goal.position, scenario.goal.tolerance_m
        )
    return {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "uavs": len(scenario.uav_ids),
        "fidelity": scenario.fidelity,
        "clock": "sim",
        "duration_s": scenario.duration_s,
        "loops": scenario.loops,
        "min_pair_distance_m": min_pair_distance_m,
        "collisions": collisions,
        "min_obstacle_distance_m": min_obstacle_distance_m,
        "obstacle_penetrations": obstacle_penetrations,
        "lattice": lattice,
        "goal": (
            m.goal_metrics(positions, scenario.goal.position, scenario.goal.tolerance_m) | goal_keys
            if scenario.goal
            else None
        ),
        "progress": progress,
        **swarm,
        "side_split": m.side_split(
            positions,
            scenario.obstacles,
            (start[0], start[1], start[2]),
            goal,
            scenario.swarm.separation.distance_m,
        ),
        "mean_speed_mps": float(np.linalg.norm(velocities[-1], axis=1).mean()),
        "trajectory_sha256": m.trajectory_sha256(positions, velocities),
        "radio": None,
        "timing": None,
        # A run's verdict (``swarmnet.runtime.verdict``) replaces these four from what it
        # received; in one process every sample is there and nothing can fail by itself.
        "faults": [],
        "coverage": coverage(positions),
        "aborted": None,
        "infrastructure": [],
        "security": None,
    }


def coverage(positions: np.ndarray) -> float:
    """Fraction of (loop, UAV) cells of (T, N, 3) ``positions`` holding a sample (not NaN)."""
    seen = np.isfinite(positions).all(axis=-1)
    return round(float(seen.mean()), 6) if seen.size else 1.0


def check_safety(metrics: dict[str, Any]) -> None:
    """Raise ``SafetyError`` (exit code 1) if the flight collided or penetrated an obstacle."""
    if metrics["collisions"] or metrics["obstacle_penetrations"]:
        raise SafetyError(
            f"{metrics['collisions']} collision(s), "
            f"{metrics['obstacle_penetrations']} obstacle penetration(s)"
        )

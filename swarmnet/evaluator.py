"""The streaming evaluation of a flight: ``metrics.json`` loop by loop, O(N * neighbours) a loop.

``Evaluator(scenario)`` takes each loop's true states as they are flown and keeps only what
the metrics need:

- the (T, N, 3) positions and velocities and neighbour counts (O(T * N): liveness, goal,
  side split and the trajectory hash read them at the end); a loop only asks about the
  obstacle distances of the UAVs that may penetrate an obstacle (``SafetyCheck.near``).
  ``min_obstacle_distance_m`` is found at the end from a closed-form lower bound of every
  UAV-loop, FCL asked only where the bound does not rule the minimum out
  (``_min_obstacle_distance``); the (T, N) distances themselves are measured, in batches of
  many loops (``_measure``), only if ``trajectory.obstacle_distance`` is read;
- per loop, the pairs closer than ``max(d, 2 r)`` found with a grid (``core.pairs``): their
  minimum (the all-time minimum pair distance), the pairs that collided, and, over the final
  quarter, the lattice edges (pairs within ``d``);
- per loop of the final quarter, the radio-reach edges (pairs within the radio's range,
  replaying its schedule) reduced at once to that loop's order, components and connectivity.

Nothing of size N^2 * T is ever built. ``finish()`` gives the dict ``compute_metrics`` gives
from the whole trajectory, number for number: up to ``DENSE_LIMIT`` UAVs the reach reductions
are ``core.metrics``' own dense functions on the same matrix (every world: bit for bit,
``tests/unit/test_evaluator.py``); above it the edge-list forms of ``core.graph_metrics``.

Use (``swarm sim``, the batched simulator, and a run's assembly all do this)::

    ev = Evaluator(scenario)
    for k in range(scenario.loops):
        ...fly loop k...
        events = ev.loop(k, (k + 1) * dt, ids, positions, velocities, neighbour_counts)
    metrics = ev.finish()
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmnet.core import graph_metrics as g
from swarmnet.core import metrics as m
from swarmnet.core.batch_distance import nearest_distance_batch, nearest_floor_batch
from swarmnet.core.pairs import close_pairs, min_pair_distance, pair_distance
from swarmnet.evaluation import OBSTACLE_RANGE_M, SafetyCheck, SafetyEvent, metrics_dict
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.schedule import ScheduleCursor, apply_event
from swarmnet.reach_edges import DENSE_LIMIT, ReachCandidates, reach_edges
from swarmnet.scenario import Scenario

_DISTANCE_ROWS = 1 << 16
"""UAV-loops whose obstacle distances are measured in one batch (bounds its temporaries to
some tens of MB)."""

_FIRST_ROWS = 16
"""UAV-loops of the lowest bounds measured first by ``_min_obstacle_distance``: their least
distance bounds the rest (in a flight, a handful of UAV-loops then remain)."""


class Evaluator:
    """Evaluates one flight loop by loop; see the module docstring for what it keeps."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.ids = scenario.uav_ids
        self.column = {uid: i for i, uid in enumerate(self.ids)}
        loops, n = scenario.loops, len(self.ids)
        self.positions = np.full((loops, n, 3), np.nan)
        self.velocities = np.full((loops, n, 3), np.nan)
        self.obstacle_distance = np.full((loops, n), math.inf)
        self.neighbour_counts = np.zeros((loops, n), dtype=np.int32)
        self.safety = SafetyCheck(scenario)
        self.loops_done = 0
        self._measured = 0
        """Loops before this one have their obstacle distances (``_measure``)."""
        self._near_found: list[tuple[int, np.ndarray, np.ndarray]] = []
        """(loop, rows, distances) measured by the safety check since the last ``_measure``."""
        self._dt = scenario.swarm.loop_period_s
        self._separation = scenario.swarm.separation.distance_m
        self._pair_h = max(self._separation, 2.0 * scenario.uav_radius_m)
        self._min_pair = math.inf
        self._final = m.final_slice(loops).start
        self._edges: list[np.ndarray] = []
        self._channel = RadioChannel(scenario.radio, scenario.seed)
        self._cursor = ScheduleCursor(scenario.schedule)
        self._orders: list[float | None] = []
        self._components: list[int] = []
        self._connectivity: list[float] = []
        self._fiedler: np.ndarray | None = None
        self._reach_candidates = ReachCandidates()
        self._last_graph: tuple[np.ndarray, np.ndarray, int, float] | None = None
        """The last dense loop's reach edges (i, j), components and connectivity."""

    def loop(
        self,
        k: int,
        t_end: float,
        ids: Sequence[int],
        positions: np.ndarray,
        velocities: np.ndarray,
        neighbour_counts: Sequence[int] | np.ndarray,
    ) -> list[SafetyEvent]:
        """Take loop ``k``'s true states (ending at ``t_end``) and return its new safety events.

        ``positions``/``velocities`` are (len(ids), 3): UAV ``ids[i]`` in row i, any subset
        of the scenario's UAVs in any order (the absent ones count as not sampled, NaN).
        Loops come in increasing ``k``; a skipped loop is a loop without samples. Events
        are those of ``SafetyCheck.loop`` (each pair once per run).
        """
        if not self.loops_done <= k < self.scenario.loops:
            raise ValueError(f"loop {k} out of order (next {self.loops_done})")
        if ids is self.ids or (len(ids) == len(self.ids) and tuple(ids) == self.ids):
            # Every UAV in the scenario's order (the simulator's case): rows as they come.
            self.positions[k] = positions
            self.velocities[k] = velocities
            self.neighbour_counts[k] = neighbour_counts
        else:
            cols = np.fromiter((self.column[uid] for uid in ids), dtype=np.intp, count=len(ids))
            self.positions[k, cols] = positions
            self.velocities[k, cols] = velocities
            self.neighbour_counts[k, cols] = neighbour_counts
        row = self.positions[k]
        h = self._pair_h
        if k < self._final and self._min_pair < h:
            # Before the final quarter (no lattice edges) only pairs that collide or come
            # closer than any pair has can change a number: 1.6 -> 0.4 ms at 1000 UAVs.
            h = max(2.0 * self.scenario.uav_radius_m, self._min_pair)
        pairs = close_pairs(row, h)
        near = self.safety.near(row)
        events = self.safety.events(t_end, self.ids, row, pairs, near)
        if near[0].size:
            # Kept: inside an obstacle FCL need not give the same depth twice (test_batch_
            # distance), and these are the numbers the events were decided on.
            self._near_found.append((k, *near))
        self._pairs(k, row, pairs)
        self._reach(k, row)
        self.loops_done = k + 1
        return events

    def _measure(self) -> None:
        """The obstacle distances of the loops taken since the last call, in batches.

        ``SafetyCheck.loop``'s numbers (``nearest_distance_batch``: FCL's, row by row the
        scalar query's), measured many loops at once: the batch's array steps are paid once
        for thousands of rows instead of every loop (at 9 UAVs they cost more than FCL).
        """
        a, b = self._measured, self.loops_done
        if b > a and len(self.safety.field):
            step = max(1, _DISTANCE_ROWS // max(1, len(self.ids)))
            for c in range(a, b, step):
                d = min(b, c + step)
                rows = self.positions[c:d].reshape(-1, 3)
                found = nearest_distance_batch(self.safety.field, rows, OBSTACLE_RANGE_M)
                self.obstacle_distance[c:d] = found.reshape(d - c, -1)
        for k, rows, distance in self._near_found:
            self.obstacle_distance[k, rows] = distance
        self._near_found.clear()
        self._measured = b

    def _min_obstacle_distance(self) -> float | None:
        """The least finite value ``trajectory.obstacle_distance`` holds (None if none), with
        FCL asked about few UAV-loops.

        Every UAV-loop not measured yet gets its ``nearest_floor_batch`` (closed forms, no
        FCL): its distance is never below it. The ``_FIRST_ROWS`` lowest bounds are measured;
        their least distance ``best`` (with the near UAVs' kept ones) then rules out every
        UAV-loop whose bound is above it, and the few left are measured too: the minimum
        of the same numbers as the whole array, bit for bit.
        """
        measured = self.obstacle_distance[: self._measured]
        finite = measured[np.isfinite(measured)]
        best = float(finite.min()) if finite.size else math.inf
        a, b = self._measured, self.loops_done
        field, n = self.safety.field, len(self.ids)
        if b == a or not len(field):
            return best if math.isfinite(best) else None
        for _k, _rows, distance in self._near_found:
            if distance.size:
                best = min(best, float(distance.min()))
        step = max(1, _DISTANCE_ROWS // max(1, n))
        bound = np.concatenate(
            [
                nearest_floor_batch(field, self.positions[c : min(b, c + step)].reshape(-1, 3),
                                    OBSTACLE_RANGE_M)
                for c in range(a, b, step)
            ]
        )  # fmt: skip
        for k, rows, _distance in self._near_found:
            bound[(k - a) * n + rows] = math.inf  # their kept numbers are in best already
        order = np.argsort(bound, kind="stable")
        first = order[:_FIRST_ROWS]
        first = first[np.isfinite(bound[first])]
        best = min(best, self._measured_min(first, a))
        rest = order[_FIRST_ROWS:]
        rest = rest[(bound[rest] <= best) & np.isfinite(bound[rest])]  # all while best is inf
        best = min(best, self._measured_min(rest, a))
        return best if math.isfinite(best) else None

    def _measured_min(self, at: np.ndarray, a: int) -> float:
        """The least of ``nearest_distance_batch`` over the UAV-loops ``at`` (flat indices
        of the loops from ``a``), inf if none is finite."""
        if at.size == 0:
            return math.inf
        rows = self.positions[a:].reshape(-1, 3)
        best = math.inf
        for c in range(0, at.size, _DISTANCE_ROWS):
            found = nearest_distance_batch(
                self.safety.field, rows[at[c : c + _DISTANCE_ROWS]], OBSTACLE_RANGE_M
            )
            found = found[np.isfinite(found)]
            if found.size:
                best = min(best, float(found.min()))
        return best

    def _pairs(self, k: int, row: np.ndarray, pairs: tuple[np.ndarray, ...]) -> None:
        d = pairs[2]
        if d.size:
            self._min_pair = min(self._min_pair, float(d.min()))
        elif not self._min_pair < self._pair_h:
            # No pair within reach this loop and none ever: only an exact search can tell.
            closest = min_pair_distance(row, self._pair_h)
            if not math.isnan(closest):
                self._min_pair = min(self._min_pair, closest)
        if k >= self._final:
            self._edges.append(d[d < self._separation])

    def _reach(self, k: int, row: np.ndarray) -> None:
        # The schedule's events with t_s <= k * dt shape loop k's graph (as reach_graphs).
        if self._cursor.pending:
            for event in self._cursor.due(k * self._dt):
                with contextlib.suppress(ValueError):  # refused by the relay: changes nothing
                    apply_event(self._channel, event)
        if k < self._final:
            return
        i, j = reach_edges(self._channel, row, self.ids, self._reach_candidates)
        n = len(self.ids)
        velocities = self.velocities[k]
        if n <= DENSE_LIMIT:
            reach = np.zeros((n, n), dtype=bool)
            reach[i, j] = reach[j, i] = True
            self._orders.append(m.order_grouped(velocities, reach))
            last = self._last_graph
            if last is None or not (np.array_equal(last[0], i) and np.array_equal(last[1], j)):
                # A new graph (a flock's mostly stays the same for many loops): its
                # components (an integer, scipy's) and lambda_2 (the dense eigensolver, up to
                # 10 ms at 100 UAVs); the same graph gives the same numbers again.
                last = (i, j, g.components(n, i, j), m.connectivity(reach))
                self._last_graph = last
            self._components.append(last[2])
            self._connectivity.append(last[3])
            return
        self._orders.append(g.order(velocities, i, j))
        self._components.append(parts := g.components(n, i, j))
        value, vector = g.connectivity(n, i, j, self._fiedler, parts)
        self._fiedler = vector if vector is not None else self._fiedler
        self._connectivity.append(value)

    @property
    def trajectory(self) -> m.Trajectory:
        """The states taken so far as a ``Trajectory`` (``reach`` None: it was streamed);
        its ``obstacle_distance`` is measured when first read."""
        k = self.loops_done

        def obstacle_distance() -> np.ndarray:
            self._measure()
            return self.obstacle_distance[:k]

        return m.Trajectory(
            self.positions[:k],
            self.velocities[:k],
            obstacle_distance,
            self.neighbour_counts[:k],
        )

    def finish(self) -> dict[str, Any]:
        """The ``metrics.json`` dict of the whole run (``radio``/``timing`` set by the caller).

        Every loop of the scenario must have been taken (the loop count decides the final
        quarter); an interrupted run evaluates a scenario cut to the loops flown.
        """
        if self.loops_done != self.scenario.loops:
            raise ValueError(f"{self.loops_done} of {self.scenario.loops} loops evaluated")
        n = len(self.ids)
        edges = np.concatenate(self._edges) if self._edges else np.zeros(0)
        lattice: dict[str, float | None] = {"edge_mean_m": None, "edge_std_m": None}
        if n >= 2 and edges.size:
            lattice = {"edge_mean_m": float(edges.mean()), "edge_std_m": float(edges.std())}
        min_pair: float | None = None
        if n >= 2:
            min_pair = self._min_pair if math.isfinite(self._min_pair) else math.nan
        valid_orders = [o for o in self._orders if o is not None]
        swarm = {
            "order": float(np.mean(valid_orders)) if valid_orders else None,
            "union": float(
                np.mean([(n - c) / (n - 1) if n > 1 else 1.0 for c in self._components])
            ),
            "connectivity": float(np.mean(self._connectivity)),
            "components": self._components[-1],
        }
        return metrics_dict(
            self.scenario,
            self.positions,
            self.velocities,
            min_pair_distance_m=min_pair,
            collisions=len(self.safety.collided),
            min_obstacle_distance_m=self._min_obstacle_distance(),
            obstacle_penetrations=len(self.safety.penetrating),
            lattice=lattice,
            swarm=swarm,
        )


__all__ = ["DENSE_LIMIT", "Evaluator", "pair_distance", "reach_edges"]

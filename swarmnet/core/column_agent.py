"""``SwarmAgent`` with its neighbour table as columns, heard a batch at a time (issue 13).

A realtime UAV of a large swarm takes in a radio batch of N - 1 entries a loop (63 at 64 UAVs).
``SwarmAgent`` checks and stores them one ``Odometry`` at a time (~1.6 µs an entry of Python
call chains) and rebuilds its neighbour list entry by entry; here the table is numpy columns
(``swarmnet.core.neighbour_table``), a batch of distinct senders is heard in one vectorized
pass (``hear_rows``, fed by the transport's column decoding, no ``Odometry`` per entry), and
the neighbour list comes from the columns. The rules are ``SwarmAgent``'s, on the same float64
values with the same operations: ``tests/property/test_neighbour_table.py`` holds the two
agents equal (table, receive times, lateness, refusals, events, reach-guard records,
neighbours with their stalled flags) for any batches.

numpy's per-call cost (~1 µs) is more than the per-entry Python saves below ~30 entries, so
only realtime processes of swarms of ``COLUMNS_FROM_UAVS`` or more use this agent
(``swarmnet.runtime.uav``); ``swarm sim``, lockstep and smaller swarms run ``SwarmAgent``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping

import numpy as np

from swarmnet.core.agent import NeighbourEvent, SwarmAgent
from swarmnet.core.flocking import StepResult
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.neighbour_table import NeighbourTable
from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.params import SwarmParams
from swarmnet.core.reach_guard_columns import ColumnGuard
from swarmnet.core.staleness import adapt
from swarmnet.core.types import Odometry, Vec3

COLUMNS_FROM_UAVS = 32
"""Swarms of this many UAVs and more: a realtime UAV hears as columns (batches of 31+)."""


class TableView(Mapping[int, Odometry]):
    """The neighbour table read as ``{id: Odometry}`` (ascending ids; built on access)."""

    def __init__(self, table: NeighbourTable) -> None:
        self._table = table

    def __getitem__(self, uav_id: int) -> Odometry:
        i = self._table.slot(uav_id)
        if i < 0:
            raise KeyError(uav_id)
        return self._table.odometry(i)

    def __contains__(self, uav_id: object) -> bool:
        return isinstance(uav_id, int) and self._table.slot(uav_id) >= 0

    def __iter__(self) -> Iterator[int]:
        return iter(self._table.ids.tolist())

    def __len__(self) -> int:
        return len(self._table)


class ColumnAgent(SwarmAgent):
    """``SwarmAgent`` over a columnar neighbour table (module docstring)."""

    def __init__(
        self,
        uav_id: int,
        params: SwarmParams,
        field: ObstacleField | None,
        goal: Vec3 | None,
        altitude_limits: tuple[float, float],
    ) -> None:
        super().__init__(uav_id, params, field, goal, altitude_limits)
        self.rows = NeighbourTable(params.neighbour_timeout_s, params.loop_period_s)
        """The table's columns (``swarmnet.core.neighbour_table``)."""
        self.table = TableView(self.rows)  # type: ignore[assignment]

    @classmethod
    def like(cls, agent: SwarmAgent) -> ColumnAgent:
        """A column agent with ``agent``'s set-up (before it heard anything)."""
        return cls(agent.uav_id, agent.params, agent.field, agent.goal, agent.altitude_limits)

    @property
    def received(self) -> dict[int, float]:
        """When each table entry was taken in (the receiver's ``now``)."""
        return dict(zip(self.rows.ids.tolist(), self.rows.received.tolist(), strict=True))

    @received.setter
    def received(self, value: dict[int, float]) -> None:
        """Only ``__init__`` of the base class sets it (the columns are the record)."""
        assert not value, "the columns hold it"  # SwarmAgent.__init__'s empty dict

    @property
    def late(self) -> dict[int, float]:
        """Table entries that came more than a loop after their delivery time: lateness, s."""
        rows = self.rows
        mask = rows.late > 0.0
        return dict(zip(rows.ids[mask].tolist(), rows.late[mask].tolist(), strict=True))

    @late.setter
    def late(self, value: dict[int, float]) -> None:
        """Only ``__init__`` of the base class sets it (the columns are the record)."""
        assert not value, "the columns hold it"  # SwarmAgent.__init__'s empty dict

    def hear(self, odom: Odometry, now: float, late_s: float = 0.0) -> None:
        """``SwarmAgent.hear`` for one entry (as a batch of one)."""
        self.hear_rows(OdometryRows.of([odom]), now, np.array([late_s]))

    def hear_rows(
        self, rows: OdometryRows, now: float, late: np.ndarray | None = None
    ) -> np.ndarray:
        """``hear`` for every row in order, at once, each with its lateness, s (``late``;
        zeros if ``None``). Returns the ids taken into the table, in row order."""
        if late is None:
            late = np.zeros(len(rows))
        own = rows.ids == self.uav_id
        if own.any():
            keep = ~own
            rows, late = rows.take(keep), late[keep]
        if not len(rows):
            return rows.ids
        guard = self.guard
        if isinstance(guard, ColumnGuard):
            guard.note_rows(rows, now)  # also what the table refuses as stale: it bounds too
        elif guard is not None:
            for odom in rows.odometry():
                guard.note(odom, now)
        taken, joined = self.rows.hear(rows, now, late, self.rejected)
        for nid in joined:
            self.events.append(NeighbourEvent(now, "joined", self.uav_id, nid))
        return taken

    def prune(self, now: float) -> None:
        """``SwarmAgent.prune`` (progress records stay, in the table's ``kept``)."""
        for nid in self.rows.prune(now):
            self.events.append(NeighbourEvent(now, "lost", self.uav_id, nid))

    def neighbours(self, own: Odometry, now: float | None = None) -> list[Neighbour]:
        """``SwarmAgent.neighbours`` from the columns: carried forward, m/loop, by id, with
        the stalled tracking on the reported positions."""
        table = self.rows
        if not len(table):
            return []
        ids = table.ids.tolist()
        offsets = table.carried(own.position, own.stamp).tolist()
        velocities = (table.velocity * self.params.loop_period_s).tolist()
        goal = self.goal
        if goal is not None and now is not None:
            c = self.params.cohesion
            stalled = table.stalled(
                goal, math.dist(own.position, goal), now, c.progress_m, c.patience_s, c.behind_m
            ).tolist()
        else:
            stalled = [False] * len(ids)
        return [
            Neighbour(nid, tuple(o), tuple(v), s)
            for nid, o, v, s in zip(ids, offsets, velocities, stalled, strict=True)
        ]

    def decide(self, own: Odometry, now: float) -> StepResult:
        """``SwarmAgent.decide``; with a kernel (``swarmnet.core.kernel_step``) the step is fed
        from the columns, without a ``Neighbour`` per row: the same offsets, velocities,
        stalled flags, late-data rule and reach guard, the same numbers."""
        step = self.kernel
        if step is None:
            return super().decide(own, now)
        self.prune(now)
        table = self.rows
        params = self.params
        per_loop = params.loop_period_s
        goal = self.goal
        if len(table):
            offsets = table.carried(own.position, own.stamp)
            velocities = table.velocity * per_loop
            if goal is not None:
                c = params.cohesion
                stalled = table.stalled(
                    goal, math.dist(own.position, goal), now, c.progress_m, c.patience_s,
                    c.behind_m,
                )  # fmt: skip
            else:
                stalled = np.zeros(len(table), np.bool_)
            late = table.late > 0.0
            is_late = bool(late.any())
        else:
            offsets = velocities = np.zeros((0, 3))
            stalled = np.zeros(0, np.bool_)
            is_late = False
        if is_late or self.lag_s > per_loop:
            # ``SwarmAgent.decide``'s late neighbours: by id, each offset as the step sees it.
            stale = (
                zip(map(tuple, offsets[late].tolist()), table.late[late].tolist(), strict=True)
                if is_late
                else ()
            )
            params = adapt(params, stale, self.lag_s)
        v = own.velocity
        velocity = (v[0] * per_loop, v[1] * per_loop, v[2] * per_loop)
        result = step.step(
            own.position, velocity, table.ids, offsets, velocities, stalled, params, self.sides
        )
        return self._kept(result, own.position, now)

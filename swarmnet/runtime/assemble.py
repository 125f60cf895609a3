"""A multi-process run's true states, put back together from ``TruthState`` messages.

Each UAV process publishes its true state after loop k as ``TruthState(seq=k)``; the launcher
files them into the same (T, N, 3) arrays ``swarm sim`` builds, with NaN where a sample never
came (a UAV that died, a message lost under load), and computes ``metrics.json`` with the
one evaluation of ``swarmnet.evaluation``, so both runners report the same keys the same way.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import numpy as np

from swarmnet.evaluator import Evaluator
from swarmnet.runtime.timing import run_timing
from swarmnet.scenario import Scenario
from swarmnet.transport.messages import RadioStats, TruthState, UavStats


class TrajectoryAssembler:
    """Files truth messages into (loops, N) arrays; UAVs in ``scenario.uav_ids`` order."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.column = {uid: i for i, uid in enumerate(scenario.uav_ids)}
        loops, n = scenario.loops, len(scenario.uav_ids)
        self.positions = np.full((loops, n, 3), np.nan)
        self.velocities = np.full((loops, n, 3), np.nan)
        self.neighbour_counts = np.zeros((loops, n), dtype=np.int32)
        self.seen = np.zeros((loops, n), dtype=bool)
        self.latest: dict[int, TruthState] = {}
        """The newest truth of every UAV (for status lines and the dashboard)."""
        self.conflicts = 0
        """Second truths of a (UAV, loop) that differ from the first (kept): a UAV sends one per
        loop, so these mean a second sender on its key (docs/security.md)."""

    def add(self, truth: TruthState) -> bool:
        """File one message; False if it is outside the run (unknown UAV, loop out of range) or
        repeats a (UAV, loop) already filed (the first one stays)."""
        col = self.column.get(truth.uav_id)
        k = truth.seq
        if col is None or not 0 <= k < self.scenario.loops:
            return False
        if self.seen[k, col]:
            if (tuple(self.positions[k, col]), tuple(self.velocities[k, col])) != (
                truth.position,
                truth.velocity,
            ):
                self.conflicts += 1
            return False
        self.positions[k, col] = truth.position
        self.velocities[k, col] = truth.velocity
        self.neighbour_counts[k, col] = truth.neighbours or 0
        self.seen[k, col] = True
        prev = self.latest.get(truth.uav_id)
        if prev is None or prev.seq < k:
            self.latest[truth.uav_id] = truth
        return True

    def loops_done(self) -> int:
        """Loops for which at least one UAV has reported (the run's progress)."""
        rows = np.flatnonzero(self.seen.any(axis=1))
        return int(rows[-1]) + 1 if rows.size else 0

    def missing(self) -> int:
        """Samples never received (UAV x loop)."""
        return int((~self.seen).sum())


def run_metrics(
    scenario: Scenario,
    assembled: TrajectoryAssembler,
    *,
    clock: str,
    radio: RadioStats | None,
    uav_stats: Iterable[UavStats],
    loops: int | None = None,
) -> dict[str, Any]:
    """``metrics.json`` of a multi-process run: ``swarm sim``'s keys, ``timing`` and ``clock``.

    ``loops``: only the first ``loops`` loops (an interrupted run): the metrics then describe
    what was flown, as if the scenario had lasted that long (``duration_s`` and ``loops`` say
    so), and ``interrupted`` is true.
    """
    positions, velocities = assembled.positions, assembled.velocities
    counts = assembled.neighbour_counts
    if loops is not None:
        scenario = replace(scenario, duration_s=loops * scenario.swarm.loop_period_s)
        positions, velocities = positions[:loops], velocities[:loops]
        counts = counts[:loops]
    evaluator = Evaluator(scenario)
    dt = scenario.swarm.loop_period_s
    for k in range(len(positions)):
        evaluator.loop(k, (k + 1) * dt, scenario.uav_ids, positions[k], velocities[k], counts[k])
    out = evaluator.finish()
    if loops is not None:
        out["interrupted"] = True
    out["clock"] = clock
    if radio is not None:
        counters = dict(radio.counters)
        counters["rejected"] = sum(c for _, c in radio.rejects)
        out["radio"] = counters
    out["timing"] = run_timing(uav_stats)
    return out

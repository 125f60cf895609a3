"""Timing figures of a multi-process run: loop overruns and odometry ages.

Each UAV process counts its loops and overruns and bins the age of every neighbour odometry it
receives (sender's stamp to delivery in the receiving process, in the run's simulated time, so
in lockstep the age is the radio's simulated delay and in realtime it is the real latency of
radio tick + transport + scheduling). The bins are fixed and shared, so the launcher sums the
histograms of all UAVs and reads run-wide percentiles from the sum, which per-UAV percentiles
could not give.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmnet.transport.messages import UavStats

_LO_MS, _HI_MS, _BINS = 0.01, 100_000.0, 160
AGE_BIN_EDGES_MS: tuple[float, ...] = tuple(
    _LO_MS * (_HI_MS / _LO_MS) ** (i / (_BINS - 1)) for i in range(_BINS)
)
"""Log-spaced edges, 0.01 ms to 100 s (~10.6 % wide bins); bin 0 holds ages below the first
edge, bin ``i`` ages in ``[edge[i-1], edge[i])``, the last bin everything above."""
N_AGE_BINS = _BINS + 1
_EDGES = np.array(AGE_BIN_EDGES_MS)


def age_bin(age_ms: float) -> int:
    """The histogram bin of ``age_ms`` (negative ages, from clock skew, count as ~0)."""
    if not age_ms >= _LO_MS:  # also NaN
        return 0
    if age_ms >= _HI_MS:
        return N_AGE_BINS - 1
    i = 1 + int(math.log(age_ms / _LO_MS) / math.log(_HI_MS / _LO_MS) * (_BINS - 1))
    # Float rounding at an edge: step to the bin whose range really holds the value.
    while i > 1 and age_ms < AGE_BIN_EDGES_MS[i - 1]:
        i -= 1
    while i < _BINS and age_ms >= AGE_BIN_EDGES_MS[i]:
        i += 1
    return i


@dataclass
class AgeHistogram:
    """Counts of message ages in the fixed ``AGE_BIN_EDGES_MS`` bins (ms)."""

    counts: list[int] = field(default_factory=lambda: [0] * N_AGE_BINS)

    def add(self, age_ms: float) -> None:
        """Count one age (ms) in its bin."""
        self.counts[age_bin(age_ms)] += 1

    def merge(self, counts: Sequence[int]) -> None:
        """Add another histogram's bin counts (extra bins are ignored)."""
        for i, c in enumerate(counts[:N_AGE_BINS]):
            self.counts[i] += c

    @property
    def total(self) -> int:
        """How many ages were counted."""
        return sum(self.counts)

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile (0..100) in ms, interpolated inside its bin; None if empty."""
        total = self.total
        if total == 0:
            return None
        rank = q / 100.0 * total
        seen = 0
        for i, c in enumerate(self.counts):
            if c and seen + c >= rank:
                lo = 0.0 if i == 0 else AGE_BIN_EDGES_MS[i - 1]
                hi = AGE_BIN_EDGES_MS[min(i, _BINS - 1)]
                return lo + (hi - lo) * max(0.0, rank - seen) / c
            seen += c
        return AGE_BIN_EDGES_MS[-1]


@dataclass
class LoopTiming:
    """One UAV process's counters, reported in ``UavStats``."""

    loops: int = 0
    overruns: int = 0
    ages: AgeHistogram = field(default_factory=AgeHistogram)

    def loop_done(self, late: bool) -> None:
        """Count one control loop, and an overrun if it ended ``late``."""
        self.loops += 1
        self.overruns += int(late)

    def heard(self, ages_ms: Iterable[float]) -> None:
        """Count the ages (ms) of the neighbour states a loop used."""
        # ``age_bin`` by bisection (one C call an age, same bins: bisect_right counts the
        # edges <= age): every delivery of every loop comes through here.
        counts, edges, lo = self.ages.counts, AGE_BIN_EDGES_MS, _LO_MS
        for a in ages_ms:
            counts[bisect_right(edges, a) if a >= lo else 0] += 1

    def heard_array(self, ages_ms: np.ndarray) -> None:
        """``heard`` for an array of ages (the same bins: ``searchsorted`` to the right is
        ``bisect_right``)."""
        if not len(ages_ms):
            return
        bins = np.searchsorted(_EDGES, ages_ms, side="right")
        if not ages_ms.min() >= _LO_MS:  # also NaN: bin 0, as ``heard``
            bins[~(ages_ms >= _LO_MS)] = 0
        counts = self.ages.counts
        for i in bins.tolist():
            counts[i] += 1


_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0

RX_WINDOW_S = 0.03
"""Realtime: how long after its broadcast a UAV collects deliveries at least before it steps
(``swarm uav --rx-window``); the radio times its batches by the step phases it gives."""


def step_phase_s(rx_window_s: float, loop_period_s: float, uav_id: int) -> float:
    """Realtime: how long after its broadcast at ``t_k`` UAV ``uav_id`` steps.

    At least ``rx_window_s`` (its collection window, capped at half the period), and spread
    over the rest of the first half of the period by id (golden-ratio steps, so any number of
    UAVs lands evenly). If every UAV stepped at ``t_k + rx_window_s``, all of them would wake
    and want a core at that instant: with 20 processes on 2 cores the last started 3-5 ms
    late, and the radio's entries due in those ms were delivered as late (the end-to-end
    delay excess p99 of ``tests/integration/test_radio_runtime.py`` came from the 30-36 ms
    after the stamp alone). Real UAVs are not phase-locked either. Stepping later only
    lengthens the window, so nothing heard in time today is heard late.
    """
    window = min(rx_window_s, loop_period_s / 2.0)
    spread = loop_period_s / 2.0 - window
    return window + spread * ((uav_id * _GOLDEN) % 1.0)


def run_timing(stats: Iterable[UavStats]) -> dict[str, Any]:
    """``metrics.json``'s ``timing`` from the newest ``UavStats`` of every UAV."""
    loops = overruns = 0
    ages = AgeHistogram()
    for s in stats:
        loops += s.loops
        overruns += s.overruns
        ages.merge(s.age_hist)
    return {
        "loop_overrun_ratio": overruns / loops if loops else None,
        "odom_age_p50_ms": ages.percentile(50),
        "odom_age_p99_ms": ages.percentile(99),
        "loops": loops,
        "overruns": overruns,
        "odom_samples": ages.total,
    }

"""Join a radio's decision log with its UAVs' probe logs: what the channel decided, what came.

``swarm radio --decision-log FILE`` writes every channel decision (sender, receiver, seq,
stamp, ..., delivery time or drop reason) and ``swarm uav --probe-log FILE`` every odometry
the UAV got (``uav_truth.PROBE_COLUMNS``: when its batch reached the process and when it was
delivered to the node). Joined on (sender, receiver, seq) they give the delay excess end to
end, how far ahead entries reached their receiver, and proof that the transport lost nothing.
Used by the end-to-end test (tests/integration/test_radio_runtime.py) and by
benchmarks/bench_radio_e2e.py. Assumes no duplication is configured (a key arriving twice is
reported, not joined).
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LinkSeq = tuple[int, int, int]
"""(sender, receiver, seq): one frame on one directed link."""


@dataclass(frozen=True)
class ProbeJoin:
    """A decision log joined with probe logs: per frame, what was decided and what came."""

    decided: int
    """Decisions for frames stamped up to the horizon."""
    dropped: Mapping[str, int]
    """Of those, dropped by the channel, by reason."""
    scheduled: Mapping[LinkSeq, float]
    """Frames the channel delivered: their delivery time."""
    received: Mapping[LinkSeq, float]
    """Frames that reached the receiving process (Zenoh handler time)."""
    delivered: Mapping[LinkSeq, float]
    """...and when they were delivered to the node."""
    twice: tuple[LinkSeq, ...]
    """Frames that arrived more than once."""

    @property
    def missing(self) -> set[LinkSeq]:
        """Delivered by the channel but never arrived: lost in transport."""
        return set(self.scheduled) - set(self.delivered)

    @property
    def unexpected(self) -> set[LinkSeq]:
        """Arrived, but the channel never delivered them."""
        return set(self.delivered) - set(self.scheduled)

    def _joined(self) -> list[LinkSeq]:
        return [k for k in self.scheduled if k in self.delivered]

    def excess_ms(self) -> np.ndarray:
        """Delivered minus scheduled, per joined frame, ms."""
        keys = self._joined()
        return np.array([self.delivered[k] - self.scheduled[k] for k in keys]) * 1e3

    def lead_ms(self) -> np.ndarray:
        """Scheduled minus received (how far ahead of its time it came), per frame, ms."""
        keys = self._joined()
        return np.array([self.scheduled[k] - self.received[k] for k in keys]) * 1e3


def _rows(path: Path) -> Iterable[list[str]]:
    with path.open(newline="") as f:
        reader = csv.reader(f)
        next(reader, None)
        yield from reader


def join_logs(decision_log: Path, probe_logs: Mapping[int, Path], horizon_s: float) -> ProbeJoin:
    """Join the radio's ``decision_log`` with each receiver's probe log (receiver id -> path).

    Frames stamped after ``horizon_s`` are left out: near the end of a run they may fall due
    after their receiver has finished.
    """
    decided = 0
    dropped: Counter[str] = Counter()
    scheduled: dict[LinkSeq, float] = {}
    for s, r, seq, stamp, _arrived, _decided, outcome in _rows(decision_log):
        if float(stamp) > horizon_s:
            continue
        decided += 1
        if outcome[:1].isdigit():
            # Duplication would list several times; the first is the one a join can check.
            scheduled[(int(s), int(r), int(seq))] = float(outcome.split()[0])
        else:
            dropped[outcome] += 1
    received: dict[LinkSeq, float] = {}
    delivered: dict[LinkSeq, float] = {}
    twice: list[LinkSeq] = []
    for receiver, path in probe_logs.items():
        for s, seq, stamp, _batch, _due, got, handed in _rows(path):
            if float(stamp) > horizon_s:
                continue
            key = (int(s), receiver, int(seq))
            if key in delivered:
                twice.append(key)
                continue
            received[key] = float(got)
            delivered[key] = float(handed)
    return ProbeJoin(decided, dict(dropped), scheduled, received, delivered, tuple(twice))

"""A UAV process's side of the radio: batches in, neighbour odometry out at its delivery time.

``RadioInbox`` takes in each ``RxBatch`` the radio put for this UAV, holds what was sent
ahead until its delivery time (``swarmnet.radio.release.ReleaseQueue``), and hands out what is
due, each with how late it came, counting its age (``LoopTiming``) and, measuring, writing it
to the probe. A realtime batch due in full on arrival (every batch of a capacity run: no
configured delay) goes straight through without the hold's heap
(``ReleaseQueue.pass_through``: the same entries in the same order, at a fraction of the
per-entry work; issue 13).

In a realtime loop (``live``) the Zenoh handler takes each batch in itself (``on_batch``,
under ``lock``) instead of waking the loop for it: what is due on arrival is delivered then,
into ``early``, which the loop collects when it wakes anyway; the handler wakes the loop only
for an entry due before the loop's planned wake-up (``plan``), which the loop must deliver at
its time. At capacity that is one wake-up a loop fewer (and a thread hand-off): the radio puts
one batch a loop shortly before the step, all of it late on arrival.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np

from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.types import Odometry
from swarmnet.node import UavNode
from swarmnet.radio.release import ReleaseQueue
from swarmnet.runtime.lost_link import LinkWatch
from swarmnet.runtime.timing import LoopTiming
from swarmnet.runtime.uav_truth import ProbeRow
from swarmnet.transport.messages import RxBatch
from swarmnet.transport.rx_rows import RxRows

Heard = list[tuple[Odometry, float]]
"""Delivered odometry, each with how much later than its delivery time it came, s."""
Chunk = tuple[OdometryRows, np.ndarray] | Heard
"""Delivered odometry as columns with each entry's lateness against its delivery time, s (a
batch passed through), or as pairs (released from the hold, a few at each wake-up)."""


def as_columns(heard: list[Chunk]) -> tuple[OdometryRows, np.ndarray] | None:
    """Everything in ``heard``, in its order, as one batch of columns (``None``: nothing).

    Pairs released at successive wake-ups become columns together, in one go (per wake-up,
    numpy's per-call cost made a 20-UAV loop's hearing 9 times slower)."""
    rows: list[OdometryRows] = []
    late: list[np.ndarray] = []
    pairs: Heard = []
    for chunk in heard:
        if isinstance(chunk, tuple):
            if pairs:
                _add_pairs(pairs, rows, late)
                pairs = []
            rows.append(chunk[0])
            late.append(chunk[1])
        else:
            pairs.extend(chunk)
    if pairs:
        _add_pairs(pairs, rows, late)
    if not rows:
        return None
    return OdometryRows.concat(rows), late[0] if len(late) == 1 else np.concatenate(late)


def hear_all(node: UavNode, heard: list[Chunk], t: float, *, columns: bool) -> float:
    """The node takes in a realtime loop's deliveries at ``t`` (and ``heard`` empties): as one
    batch of columns (``columns``: a ``ColumnAgent``), else entry by entry. Returns the largest
    lateness among them, s (0 without any)."""
    if columns:
        batch = as_columns(heard)
        heard.clear()
        if batch is None:
            return 0.0
        rows, lateness = batch
        node.hear_rows(rows, t, lateness)
        return float(lateness.max())
    pairs: Heard = []
    for chunk in heard:  # pairs only: a small swarm's batches are decoded as objects
        assert isinstance(chunk, list)
        pairs.extend(chunk)
    heard.clear()
    node.hear_late(pairs, t)
    return max((late for _, late in pairs), default=0.0)


def _add_pairs(pairs: Heard, rows: list[OdometryRows], late: list[np.ndarray]) -> None:
    rows.append(OdometryRows.of([o for o, _l in pairs]))
    late.append(np.array([late_s for _o, late_s in pairs], np.float64))


@dataclass(frozen=True, slots=True)
class Rx:
    """A batch as it reached the process (realtime: as columns, ``RxRows``)."""

    batch: RxBatch | RxRows
    received: float
    """Simulated time the batch reached the Zenoh handler."""


@dataclass
class RadioInbox:
    """Holds and delivers what the radio sends one UAV (module docstring)."""

    held: ReleaseQueue
    """Odometry received, not yet delivered: what a realtime radio sent ahead waits here for
    its time; a lockstep batch (no delivery times) passes straight through. Bounded
    (``inbox_guard.bounded_hold``)."""
    link: LinkWatch
    timing: LoopTiming
    neighbour_timeout_s: float
    probe: list[ProbeRow] | None = field(default=None)
    """Measurement: every delivery (``uav_truth.PROBE_COLUMNS``), when kept."""
    live: bool = False
    """The realtime loop runs: batches are taken in by the handler (``on_batch``)."""
    lock: threading.Lock = field(default_factory=threading.Lock)
    """Held by whoever touches the hold, ``early``, the link watch or the planned wake-up
    (the handler's thread and the loop)."""
    early: list[Chunk] = field(default_factory=list)
    """Delivered by the handler, not yet collected by the loop."""
    wake_at: float = math.inf
    """When the loop next wakes up by itself (simulated s)."""

    def on_batch(self, rx: Rx, now: float) -> bool:
        """Take ``rx`` in at ``now`` (the handler's thread); True if the loop must wake up:
        something held is due before it would."""
        with self.lock:
            if self.pass_through(rx, now, self.early):
                return False
            self.take_in(rx)
            due = self.held.next_due()
            return due is not None and due < self.wake_at

    def plan(self, deadline: float) -> float:
        """When the loop waits until (its ``deadline``, or the earliest held entry's time)."""
        with self.lock:
            due = self.held.next_due()
            self.wake_at = deadline if due is None else min(deadline, due)
            return self.wake_at

    def collect(self, now: float, heard: list[Chunk]) -> None:
        """Add to ``heard`` what the handler delivered and what is due by ``now``."""
        with self.lock:
            if self.early:
                heard.extend(self.early)
                self.early.clear()
            released = self.deliver(now)
            if released:
                heard.append(released)  # as columns at the step (as_columns), not per wake-up

    def take_in(self, rx: Rx) -> None:
        """Hold ``rx``'s entries until their delivery times."""
        batch = rx.batch
        self.link.heard(rx.received, batch.stamp)
        if isinstance(batch, RxRows):
            odometry, due = batch.batch()
            self.held.push(odometry, due, batch.seq, rx.received)
        else:
            self.held.push(batch.odometry, batch.due, batch.seq, rx.received)

    def pass_through(self, rx: Rx, now: float, heard: list[Chunk]) -> bool:
        """Deliver ``rx`` into ``heard`` at once if it is due in full by ``now`` and nothing
        else held is (then as ``take_in`` + ``deliver(now)`` would); False: ``take_in`` it."""
        batch = rx.batch
        if not isinstance(batch, RxRows):
            return self._pass_objects(rx, batch, now, heard)
        rows = batch.rows
        passed = self.held.pass_through_rows(rows.ids, batch.due, rx.received, now)
        if passed is None:
            return False
        order, due = passed
        if order is not None:
            rows = rows.take(order)
        self.link.heard(rx.received, batch.stamp)
        age = now - rows.stamp
        self.timing.heard_array(age[age <= self.neighbour_timeout_s] * 1e3)
        if self.probe is not None:
            self.probe.extend(
                (u, q, st, batch.seq, d, rx.received, now)
                for u, q, st, d in zip(
                    rows.ids.tolist(), rows.seq.tolist(), rows.stamp.tolist(), due.tolist(),
                    strict=True,
                )
            )  # fmt: skip
        heard.append((rows, now - due))
        return True

    def _pass_objects(self, rx: Rx, batch: RxBatch, now: float, heard: list[Chunk]) -> bool:
        """``pass_through`` for a batch of ``Odometry`` objects (a small one)."""
        passed = self.held.pass_through(batch.odometry, batch.due, rx.received, now)
        if passed is None:
            return False
        self.link.heard(rx.received, batch.stamp)
        self._count(now, [o for o, _due in passed])
        if self.probe is not None:
            self.probe.extend(
                (o.uav_id, o.seq, o.stamp, batch.seq, due, rx.received, now) for o, due in passed
            )
        heard.append([(o, now - due) for o, due in passed])
        return True

    def deliver(self, now: float) -> Heard:
        """The held odometry due by ``now``, counted in the ages (and the probe) as
        delivered, each with how late it is against its delivery time, s."""
        released = self.held.pop_due(now)
        if not released:
            return []
        self._count(now, [r.odometry for r in released])
        if self.probe is not None:
            self.probe.extend(
                (r.odometry.uav_id, r.odometry.seq, r.odometry.stamp, r.batch_seq,
                 r.due, r.received, now)
                for r in released
            )  # fmt: skip
        return [(r.odometry, now - r.due) for r in released]

    def _count(self, now: float, delivered: list[Odometry]) -> None:
        # Ages of what the agent takes in: an entry older than the neighbour timeout (a
        # frozen radio's backlog) is refused as stale by the agent, never flown on.
        timeout = self.neighbour_timeout_s
        self.timing.heard((now - o.stamp) * 1e3 for o in delivered if now - o.stamp <= timeout)

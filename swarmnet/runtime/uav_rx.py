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

from swarmnet.core.types import Odometry
from swarmnet.radio.release import ReleaseQueue
from swarmnet.runtime.lost_link import LinkWatch
from swarmnet.runtime.timing import LoopTiming
from swarmnet.runtime.uav_truth import ProbeRow
from swarmnet.transport.messages import RxBatch

Heard = list[tuple[Odometry, float]]
"""Delivered odometry, each with how much later than its delivery time it came, s."""


@dataclass(frozen=True, slots=True)
class Rx:
    """A batch as it reached the process."""

    batch: RxBatch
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
    early: Heard = field(default_factory=list)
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

    def collect(self, now: float, heard: Heard) -> None:
        """Add to ``heard`` what the handler delivered and what is due by ``now``."""
        with self.lock:
            if self.early:
                heard.extend(self.early)
                self.early.clear()
            heard.extend(self.deliver(now))

    def take_in(self, rx: Rx) -> None:
        """Hold ``rx``'s entries until their delivery times."""
        self.link.heard(rx.received, rx.batch.stamp)
        self.held.push(rx.batch.odometry, rx.batch.due, rx.batch.seq, rx.received)

    def pass_through(self, rx: Rx, now: float, heard: Heard) -> bool:
        """Deliver ``rx`` into ``heard`` at once if it is due in full by ``now`` and nothing
        else held is (then as ``take_in`` + ``deliver(now)`` would); False: ``take_in`` it."""
        batch = rx.batch
        passed = self.held.pass_through(batch.odometry, batch.due, rx.received, now)
        if passed is None:
            return False
        self.link.heard(rx.received, batch.stamp)
        self._count(now, [o for o, _due in passed])
        if self.probe is not None:
            self.probe.extend(
                (o.uav_id, o.seq, o.stamp, batch.seq, due, rx.received, now) for o, due in passed
            )
        heard.extend([(o, now - due) for o, due in passed])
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

"""The receiver's half of the radio: hold sent-ahead odometry until its delivery time.

A realtime radio decides every frame at its next emulator tick and sends each receiver *one*
batch per tick with the delivery time of every entry (``RxBatch.due``), instead of waking up
for every single delivery and putting it the moment it falls due. The receiving process keeps
the entries here and releases each at its time. That is how EMANE splits the work (the
emulator instance at each node applies the delay), and it takes the transport out of the
delay: a message configured for 50 ms reaches the application at 50 ms plus the receiver's
own wake-up lateness, not plus two Zenoh hops through a router and the scheduling of two more
processes on a busy machine (docs/radio.md, "Where the delay is applied").

An entry whose time has already passed on arrival (a delay shorter than the radio's tick plus
the transport) is released at once; ``late`` counts those. A batch without ``due`` (lockstep,
``swarm sim``, or a radio run with ``--release-at radio``) is released on arrival.

Pure: no clock, no I/O. The owner passes ``now`` and decides when to wake up
(``next_due``); ties are released in arrival order, so a FIFO link stays FIFO.

Bounded against a sender that lies (docs/security.md): an entry due more than ``max_ahead_s``
after it arrived, from a sender outside ``senders``, or beyond ``per_sender`` entries held for
its sender, is refused and counted in ``rejected`` by reason; one sender can no longer fill the
hold and starve the others (64 batches of 1024 entries due at 1e10 used to blind a UAV).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from swarmnet.core.types import Odometry

MAX_HELD = 65_536
"""Most entries held at once; entries beyond it are dropped and counted in ``overflow`` (a
radio sending far ahead must not grow a receiver without bound)."""

REJECT_REASONS = ("due_far", "unknown_sender", "sender_full", "overflow")

RELEASE_SLACK_S = 1e-9
"""Entries due this little after ``now`` go out with it: float rounding of a tick time must not
hold an entry to the next one (the relay's own slack, so both hand over at the same ticks)."""


class Released(NamedTuple):
    """One odometry handed to the application, with when it was due and when it came (a
    tuple: made for every entry of every batch, it costs half what a frozen dataclass does)."""

    odometry: Odometry
    due: float
    """The delivery time the radio decided (the arrival time for a batch without ``due``)."""
    received: float
    """When its batch reached this process."""
    batch_seq: int


def _due_of(pair: tuple[Odometry, float]) -> float:
    return pair[1]


@dataclass
class ReleaseQueue:
    """Sent-ahead entries, released in (due, arrival) order."""

    max_ahead_s: float = math.inf
    """Refuse entries due later than this after their arrival."""
    per_sender: int = MAX_HELD
    """Most entries held at once for one sender (``Odometry.uav_id``)."""
    senders: frozenset[int] | None = None
    """The senders that exist (the scenario's UAVs); ``None`` takes any."""
    _heap: list[tuple[float, int, Released]] = field(default_factory=list)
    _ready: list[tuple[float, int, Released]] = field(default_factory=list)
    """Entries due by the time they arrived (every entry without a configured delay): they
    skip the heap, since the next ``pop_due`` releases them all (sorted with what the heap
    releases, so the order is the heap's)."""
    _order: itertools.count[int] = field(default_factory=itertools.count)
    _held_by: dict[int, int] = field(default_factory=dict)
    late: int = 0
    """Entries that arrived after their delivery time (released at once)."""
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))
    """Entries refused on arrival, by reason (``overflow``: ``MAX_HELD`` were already held)."""

    def __len__(self) -> int:
        return len(self._heap) + len(self._ready)

    @property
    def overflow(self) -> int:
        """Entries refused because the queue was full."""
        return self.rejected["overflow"]

    def push(
        self, odometry: Sequence[Odometry], due: Sequence[float], batch_seq: int, received: float
    ) -> None:
        """Hold a batch's entries (``RxBatch.odometry``, ``.due``, ``.seq``), which reached this
        process at ``received``; an empty ``due`` means "deliver on arrival"."""
        due = due or (received,) * len(odometry)
        held_by, rejected = self._held_by, self.rejected
        latest = received + self.max_ahead_s
        senders, per_sender = self.senders, self.per_sender
        heap, ready, order, push = self._heap, self._ready, self._order, heapq.heappush
        late = 0
        for entry_odometry, at in zip(odometry, due, strict=True):
            sender = entry_odometry.uav_id
            held = held_by.get(sender, 0)
            if at > latest:
                rejected["due_far"] += 1
            elif senders is not None and sender not in senders:
                rejected["unknown_sender"] += 1
            elif held >= per_sender:
                rejected["sender_full"] += 1
            elif len(heap) + len(ready) >= MAX_HELD:
                rejected["overflow"] += 1
            else:
                held_by[sender] = held + 1
                entry = (at, next(order), Released(entry_odometry, at, received, batch_seq))
                if at <= received:
                    late += at < received
                    ready.append(entry)
                else:
                    push(heap, entry)
        self.late += late

    def _may_pass(
        self, ids: list[int], latest_due: float | None, received: float, now: float
    ) -> bool:
        """Whether a batch from senders ``ids`` may skip the heap (``pass_through``'s
        conditions): room, nothing held due by ``now``, every delivery (the latest at
        ``latest_due``; ``None``: on arrival) due by then and not too far ahead, every sender
        known and within its share."""
        n = len(ids)
        if not n or self._ready or n + len(self._heap) > MAX_HELD:
            return False
        limit = now + RELEASE_SLACK_S
        heap = self._heap
        if heap and heap[0][0] <= limit:
            return False
        if latest_due is not None and latest_due > min(limit, received + self.max_ahead_s):
            return False
        distinct = set(ids)
        senders = self.senders
        if senders is not None and not senders.issuperset(distinct):
            return False
        most = 1 if len(distinct) == n else max(Counter(ids).values())  # of one sender
        if heap:  # the heap holds later entries of some senders: their shares are partly used
            held_by = self._held_by
            most += max(held_by.get(sender, 0) for sender in distinct)
        return most <= self.per_sender

    def pass_through(
        self, odometry: Sequence[Odometry], due: Sequence[float], received: float, now: float
    ) -> list[tuple[Odometry, float]] | None:
        """``push`` then ``pop_due(now)`` in one step, as (odometry, due) pairs, when that is
        all those two would do: every entry due by ``now``, nothing else due, every sender
        known and within its share. Else ``None``, and nothing happened (call ``push``).

        A realtime UAV's every batch at capacity: entries with no configured delay are late
        on arrival, so held and released by the same look; this skips the heap, the order
        counter and a ``Released`` per entry (issue 13). Same entries, same order (by due
        time, ties in arrival order: a stable sort), same ``late`` count.
        """
        n = len(odometry)
        if due and len(due) != n:
            return None
        ids = [o.uav_id for o in odometry]
        if not self._may_pass(ids, max(due) if due else None, received, now):
            return None
        if not due:
            due = (received,) * n
        self.late += sum(at < received for at in due)
        pairs = list(zip(odometry, due, strict=True))
        if min(due) != max(due):
            pairs.sort(key=_due_of)
        return pairs

    def pass_through_rows(
        self, ids: np.ndarray, due: np.ndarray, received: float, now: float
    ) -> tuple[np.ndarray | None, np.ndarray] | None:
        """``pass_through`` for a batch as columns (senders ``ids``, delivery times ``due``,
        empty for "on arrival"): ``None`` as there, else the release order (``None``: as
        they came) and the delivery times in that order (issue 13: a realtime UAV's batch
        without an ``Odometry`` per entry). Same conditions, same ``late`` count."""
        n = len(ids)
        if len(due) and len(due) != n:
            return None
        latest = float(due.max()) if len(due) else None
        if not self._may_pass(ids.tolist(), latest, received, now):
            return None
        if not len(due):
            due = np.full(n, received)
        first, last = float(due.min()), float(due.max())
        if first < received:
            self.late += int(np.count_nonzero(due < received))
        if first != last:
            order = np.argsort(due, kind="stable")  # list.sort by due is stable too
            return order, due[order]
        return None, due

    def next_due(self) -> float | None:
        """The earliest delivery time held, or ``None`` when nothing is held."""
        heap, ready = self._heap, self._ready
        if ready:
            first = min(ready)[0]
            return min(first, heap[0][0]) if heap else first
        return heap[0][0] if heap else None

    def pop_due(self, now: float) -> list[Released]:
        """Every entry due by ``now``, earliest first."""
        heap, ready = self._heap, self._ready
        limit = now + RELEASE_SLACK_S
        due = []
        while heap and heap[0][0] <= limit:
            due.append(heapq.heappop(heap))
        if ready:
            # Due on arrival, so by ``now`` unless the owner asks about an earlier moment.
            if max(ready)[0] <= limit:
                due += ready
                self._ready = []
            else:
                due += [e for e in ready if e[0] <= limit]
                self._ready = [e for e in ready if e[0] > limit]
            due.sort()  # (time, arrival order): unique, so the entries are never compared
        held_by = self._held_by
        out = [entry for _at, _order, entry in due]
        for entry in out:
            held_by[entry.odometry.uav_id] -= 1
        return out

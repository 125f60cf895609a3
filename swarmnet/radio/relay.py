"""The radio emulator's relay: every UAV broadcast in, per-receiver batches out.

Bus-generic: ``swarm sim`` runs it on a ``MemoryBus`` and ``swarm radio`` on a ``ZenohBus``,
so both make the same decisions from the same seeded ``RadioChannel``.

Frames that arrive between two ticks are only *queued* on arrival; ``tick(now)`` first decides
them all, in (stamp, sender) order against the newest true position of every receiver, then
delivers everything due by ``now``: one put per receiver per tick. Deciding at the tick, not on
arrival, makes the outcome independent of the order in which frames reached the relay, which
differs between an in-process loop and a set of processes.

Two ways to hand deliveries over (``send_ahead``):

at the radio (default; ``swarm sim``, lockstep)
    deliveries wait in per-receiver queues and go out in the first ``tick``/``deliver`` at or
    after their time, each batch stamped with that time;
ahead (realtime ``swarm radio``)
    each tick puts every receiver's newly decided deliveries at once, with their delivery
    times in ``RxBatch.due``; the receiver's ``swarmnet.radio.release.ReleaseQueue`` holds them
    until then. Same decisions, same times, one put per receiver per tick, and the transport
    no longer adds to the delay. With ``coalesce`` (``swarmnet.radio.coalesce``) a receiver's
    entries that are late already wait at the radio until shortly before it steps, so it gets
    one batch a loop instead of one per tick in which frames came in.

Scheduled radio events (``swarmnet.radio.schedule``) are applied here too, so every runner applies
them the same way: an event at ``t_s`` takes effect before the first frame stamped
``>= t_s`` is decided (and, with no frame, at the first tick at or after ``t_s``). Live
control (``apply``) takes effect at the next tick.

Per-link counters (``links``): for every directed link (sender, receiver) the relay counts
``sent``, ``delivered`` and each drop reason, the same keys as ``RadioChannel.counters``; their
sums are the channel's totals when the relay is the channel's only user.

The deciding itself (floods bounded, rounds of one frame per sender against every receiver,
the per-link counts) is ``swarmnet.radio.relay_decide``; when held entries go out with
``coalesce``, ``swarmnet.radio.coalesce``. This module takes frames in and hands deliveries
over.
"""

from __future__ import annotations

import heapq
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from swarmnet.core.types import Odometry, Vec3
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.coalesce import Fresh, HeldBatch, OneBatchPerLoop, coalesced
from swarmnet.radio.links import LinkCounts
from swarmnet.radio.relay_decide import LINK_KEYS, DecisionHook, decide_segment, without_floods
from swarmnet.radio.schedule import RadioEvent, ScheduleCursor, apply_event
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.base import Bus, Subscription
from swarmnet.transport.messages import RxBatch, TxFrame
from swarmnet.transport.rejects import RejectCounter

# Deliveries due up to this much after the tick time still go out with it: float rounding
# of ``k * dt`` must not push a zero-delay message to the next tick.
_DUE_SLACK_S = 1e-9

_NO_ROW = b""
"""The wire record of a frame handed over in process (never encoded)."""

MAX_FRAMES_PER_TICK = 32
"""Frames one sender may have decided in one tick, the newest (an honest UAV broadcasts once a
loop and the radio ticks several times a loop; 32 covers a radio stalled for 32 loops, whose
older frames are stale by then); the rest are refused as ``flood``. With ``senders`` this
bounds the work a flood makes; batches beyond ``MAX_BATCH`` entries are split, where 1,062
entries used to take the radio out of the run (docs/security.md)."""

RadioEventHook = Callable[[float, RadioEvent, str | None, str], None]
"""Called as ``hook(t, event, error, source)`` after an event was applied (``error`` None) or
refused; ``source`` is ``"schedule"`` or the tag given to ``apply``."""


@dataclass
class RadioRelay:
    """Receives ``tx/odom`` frames, applies the channel, puts ``rx`` batches."""

    bus: Bus
    channel: RadioChannel
    run: str
    rejects: RejectCounter = field(default_factory=RejectCounter)
    positions: dict[int, Vec3] = field(default_factory=dict)
    """Newest true position of every UAV heard so far (the PHY header)."""
    _pending: list[TxFrame] = field(default_factory=list)
    _due: dict[int, list[tuple[float, int, Odometry, bytes]]] = field(default_factory=dict)
    """Per receiver: (deliver at, arrival order, odometry, its wire row), a heap."""
    _batch_seq: dict[int, int] = field(default_factory=dict)
    _order: int = 0
    """Tie-break of equal delivery times: frame order, then receiver, then copy."""
    on_frame: Callable[[TxFrame], None] | None = field(default=None, kw_only=True)
    """Called (on the bus's thread, after the frame is queued) for every accepted frame; the
    lockstep radio uses it to know when all frames of a tick are in. Must not block."""
    schedule: tuple[RadioEvent, ...] = field(default=(), kw_only=True)
    """Scheduled radio events (``Scenario.schedule``), applied by frame stamp."""
    on_event: RadioEventHook | None = field(default=None, kw_only=True)
    """Called on the tick's thread for every scheduled or live event applied (or refused)."""
    on_decision: DecisionHook | None = field(default=None, kw_only=True)
    """Called as ``on_decision(frame, receiver, delivery)`` for every decision (measurements)."""
    on_put: Callable[[RxBatch], None] | None = field(default=None, kw_only=True)
    """Called after every batch put (measurements)."""
    hand_over: Callable[[RxBatch], None] | None = field(default=None, kw_only=True)
    """In-process receivers (``swarm sim``): called with each batch instead of putting its
    encoded bytes on the bus. Saves encoding and decoding every delivered row (a fifth of a
    9-UAV simulation); the receivers get what the bytes would have said, since every
    odometry was validated when its frame was decoded and the codec is lossless
    (tests/property/test_codec_fuzz.py; lockstep runs, which do go through the bytes, give
    the simulator's trajectory hash)."""
    send_ahead: bool = field(default=False, kw_only=True)
    """Put deliveries as soon as they are decided, with their times in ``RxBatch.due``, for the
    receiver to hold (see the module docstring); ``False``: put them when they fall due."""
    senders: frozenset[int] | None = field(default=None, kw_only=True)
    """The UAVs of the run (``Scenario.uav_ids``): frames of any other are refused
    (``unknown_sender``); ``None`` relays every sender."""
    receivers: frozenset[int] | None = field(default=None, kw_only=True)
    """Decide and deliver only for these receivers (one shard of a sharded radio, which still
    hears every frame); ``None``: every UAV heard. A link's decisions depend only on its own
    state and counter-based draws (``swarmnet.radio.draws``), so K shards together make the
    decisions one relay makes."""
    frames_per_tick: int | None = field(default=None, kw_only=True)
    """At most this many frames of one sender decided per tick, the newest (the radio and
    ``swarm sim`` use ``MAX_FRAMES_PER_TICK``); ``None``: no bound."""
    coalesce: OneBatchPerLoop | None = field(default=None, kw_only=True)
    """With ``send_ahead``: hold late entries for a receiver until shortly before it steps
    (``swarmnet.radio.coalesce``); ``None``: put every tick's decisions at once."""
    _held: dict[int, HeldBatch] = field(default_factory=dict)
    _last_put: dict[int, float] = field(default_factory=dict)
    _sub: Subscription | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _live: list[tuple[RadioEvent, str]] = field(default_factory=list)
    _cursor: ScheduleCursor = field(init=False)

    _counts: LinkCounts = field(init=False)

    def __post_init__(self) -> None:
        self._cursor = ScheduleCursor(self.schedule)
        self._counts = LinkCounts(self.channel.links, len(LINK_KEYS))

    @property
    def links(self) -> dict[tuple[int, int], list[int]]:
        """Per directed link (sender, receiver): counts in ``LINK_KEYS`` order."""
        return self._counts.as_dict()

    def start(self) -> None:
        """Subscribe to every UAV's broadcasts."""
        self._sub = self.bus.subscribe(keys.all_tx_odom(self.run), self._on_frame)

    def close(self) -> None:
        """End the subscription (idempotent)."""
        if self._sub is not None:
            self._sub.close()
            self._sub = None

    def _on_frame(self, key: str, payload: bytes) -> None:
        # Runs on the bus's thread for Zenoh: decode, validate and queue only.
        frame = self.rejects.decode(key, payload, TxFrame)
        if frame is not None and self.senders is not None and frame.uav_id not in self.senders:
            self.rejects.record(validate.Rejected("unknown_sender", f"UAV {frame.uav_id}"), key)
            frame = None
        if frame is not None:
            with self._lock:
                self._pending.append(frame)
            if self.on_frame is not None:
                self.on_frame(frame)

    def apply(self, event: RadioEvent, source: str = "live") -> None:
        """Queue a live change (``swarm radio ctl``); it takes effect at the next ``tick``.

        Thread-safe. ``event.t_s`` is ignored: live changes happen when they happen.
        ``source`` is handed to ``on_event`` (the radio passes ``ctl <seq>``).
        """
        with self._lock:
            self._live.append((event, source))

    def _apply(self, t: float, event: RadioEvent, source: str) -> None:
        try:
            apply_event(self.channel, event)
        except ValueError as err:
            if self.on_event is not None:
                self.on_event(t, event, str(err), source)
            return
        if self.on_event is not None:
            self.on_event(t, event, None, source)

    def _apply_due(self, t: float) -> None:
        for event in self._cursor.due(t):
            self._apply(max(t, event.t_s), event, "schedule")

    def next_due(self) -> float | None:
        """The earliest time a queued delivery is due (``None`` if nothing is queued).

        A realtime radio wakes up at this time rather than at its next grid tick, so a
        delivery goes out when the channel scheduled it, not up to a tick period later.
        """
        due = [q[0][0] for q in self._due.values() if q]
        return min(due) if due else None

    def link_rows(self) -> list[tuple[int, int, tuple[int, ...]]]:
        """Per-link counters as sorted ``(sender, receiver, counts in LINK_KEYS order)``."""
        return [(s, r, tuple(c)) for (s, r), c in sorted(self.links.items())]

    def forget(self, uav_id: int) -> None:
        """Stop delivering to and from a UAV that left (its liveliness token went away)."""
        self.positions.pop(uav_id, None)
        self._due.pop(uav_id, None)
        self._held.pop(uav_id, None)

    def quiet(self, receivers: Iterable[int], since: float) -> list[int]:
        """``receivers`` (sorted) that got no batch after ``since``: a realtime radio's
        heartbeat goes to these only (the others heard it recently)."""
        last = self._last_put
        return sorted(r for r in receivers if last.get(r, -np.inf) <= since)

    def tick(self, now: float, *, always_deliver: Iterable[int] = ()) -> int:
        """Decide the queued frames, then deliver what is due by ``now``; returns puts made.

        Receivers in ``always_deliver`` get a batch even when nothing is due (an empty one):
        in lockstep the batch is each UAV's cue that tick ``now`` is decided.
        """
        with self._lock:
            pending, self._pending = self._pending, []
            live, self._live = self._live, []
        for event, source in live:
            self._apply(now, event, source)
        pending.sort(key=lambda f: (f.stamp, f.uav_id, f.seq))
        pending = without_floods(pending, self.frames_per_tick, self.rejects)
        for frame in pending:
            self.positions[frame.uav_id] = frame.true_position
        share = self.receivers
        receivers = sorted(self.positions if share is None else share.intersection(self.positions))
        receiver_pos = np.array([self.positions[r] for r in receivers], np.float64).reshape(-1, 3)
        found: list[tuple[np.ndarray, ...]] = []  # (receiver index, at, order, frame) arrays
        segment: list[int] = []
        for pos, frame in enumerate(pending):
            if self._cursor.pending:
                events = self._cursor.due(frame.stamp)
                if events:  # the frames before it are decided under the old parameters
                    found += self._decide(pending, segment, receivers, receiver_pos)
                    segment = []
                    for event in events:
                        self._apply(max(frame.stamp, event.t_s), event, "schedule")
            segment.append(pos)
        found += self._decide(pending, segment, receivers, receiver_pos)
        self._order += 2 * len(pending) * max(1, len(receivers))
        if self._cursor.pending:
            self._apply_due(now)
        if found:
            columns = zip(*found, strict=True)
            r_idx, at, order, frame_pos = (np.concatenate(column) for column in columns)
        else:
            r_idx = at = order = frame_pos = np.zeros(0, np.int64)
        # Per receiver, in (delivery time, order) order: what a heap of them would give.
        sort = np.lexsort((order, at, r_idx))
        r_idx, at, order, frame_pos = r_idx[sort], at[sort], order[sort], frame_pos[sort]
        odometry = [frame.odometry for frame in pending]
        rows: list[bytes] = [_NO_ROW] * len(pending)  # wire records of delivered frames only
        if self.hand_over is None:
            for pos in np.unique(frame_pos).tolist():
                rows[pos] = codec.odometry_row(odometry[pos])
        bounds = np.flatnonzero(np.diff(r_idx)) + 1
        starts = [0, *bounds.tolist()]
        ends = [*bounds.tolist(), len(r_idx)]
        at_list, order_list, pos_list = at.tolist(), order.tolist(), frame_pos.tolist()
        ahead = self._urgent(now, at, frame_pos, pending, starts)
        fresh: dict[int, Fresh] = {}
        for i, (start, end) in enumerate(zip(starts, ends, strict=True)):
            if start == end:
                continue
            receiver = receivers[int(r_idx[start])]
            poss = pos_list[start:end]
            if self.send_ahead:
                fresh[receiver] = (
                    [odometry[p] for p in poss],
                    [rows[p] for p in poss],
                    tuple(at_list[start:end]),
                    ahead[i],
                )
            else:
                queue = self._due.setdefault(receiver, [])
                for i in range(start, end):
                    p = pos_list[i]
                    heapq.heappush(queue, (at_list[i], order_list[i], odometry[p], rows[p]))
        if self.send_ahead:
            return self._send_ahead(now, fresh, always_deliver)
        return self.deliver(now, always_deliver=always_deliver)

    def _decide(
        self,
        frames: list[TxFrame],
        segment: list[int],
        receivers: list[int],
        receiver_pos: np.ndarray,
    ) -> list[tuple[np.ndarray, ...]]:
        """``relay_decide.decide_segment`` of ``frames[segment]``, counted on this relay's
        links, its order numbers following the previous ticks'."""
        return decide_segment(self.channel, self._counts, frames, segment, receivers,
                              receiver_pos, self._order, self.on_decision)  # fmt: skip

    def _send_ahead(
        self, now: float, fresh: dict[int, Fresh], always_deliver: Iterable[int]
    ) -> int:
        always = self._mine(always_deliver)
        rule = self.coalesce
        out = fresh if rule is None else coalesced(rule, self._held, now, fresh, always)
        puts = 0
        for receiver in sorted(always.union(out)):
            batch, rows, due, _ahead = out.get(receiver, ([], [], (), False))
            # A batch carries at most MAX_BATCH entries; more go out in further batches of
            # the same tick (only a flood of frames gets here).
            for start in range(0, max(1, len(batch)), validate.MAX_BATCH):
                end = start + validate.MAX_BATCH
                self._put(receiver, now, batch[start:end], rows[start:end], due[start:end])
                puts += 1
        return puts

    def _urgent(
        self,
        now: float,
        at: np.ndarray,
        frame_pos: np.ndarray,
        frames: list[TxFrame],
        starts: list[int],
    ) -> list[bool]:
        """Per receiver segment: must its entries go at once (``coalesce``)? Yes if one can
        still be on time, or if its channel delay is one a radio could meet (so it is late
        only because this tick is: holding it would make it later still)."""
        rule = self.coalesce
        if rule is None or not len(at):
            return [True] * len(starts)
        stamps = np.array([f.stamp for f in frames], np.float64)[frame_pos]
        urgent = (at > now + _DUE_SLACK_S) | (at - stamps > rule.held_delay_s)
        return (np.maximum.reduceat(urgent, starts)).tolist()

    def _put(
        self,
        receiver: int,
        now: float,
        batch: list[Odometry],
        rows: list[bytes],
        due: tuple[float, ...] = (),
    ) -> None:
        seq = self._batch_seq.get(receiver, 0)
        self._batch_seq[receiver] = seq + 1
        self._last_put[receiver] = now
        if self.hand_over is not None:
            self.hand_over(RxBatch(receiver, seq, now, tuple(batch), due))
        else:
            payload = codec.encode_rx_rows(receiver, seq, now, rows, due)
            self.bus.put(keys.rx(self.run, receiver), payload)
        if self.on_put is not None:
            self.on_put(RxBatch(receiver, seq, now, tuple(batch), due))

    def _mine(self, uavs: Iterable[int]) -> set[int]:
        """``uavs`` that this relay delivers to (all of them unless ``receivers`` is set)."""
        share = self.receivers
        return set(uavs) if share is None else set(share.intersection(uavs))

    def deliver(self, now: float, *, always_deliver: Iterable[int] = ()) -> int:
        """Put what is due by ``now`` without deciding queued frames; returns puts made.

        ``tick`` ends with this. A realtime radio also calls it *before* ``tick`` so that
        deliveries already due do not wait while the tick decides a loop's worth of frames.
        """
        puts = 0
        always = self._mine(always_deliver)
        for receiver in sorted(always.union(self._due)):
            queue = self._due.get(receiver, [])
            batch: list[Odometry] = []
            rows: list[bytes] = []
            while queue and queue[0][0] <= now + _DUE_SLACK_S:
                _at, _order, odometry, row = heapq.heappop(queue)
                batch.append(odometry)
                rows.append(row)
            if not batch and receiver not in always:
                continue
            # At most MAX_BATCH entries a batch (only a flood of frames needs more than one).
            for start in range(0, max(1, len(batch)), validate.MAX_BATCH):
                end = start + validate.MAX_BATCH
                self._put(receiver, now, batch[start:end], rows[start:end])
                puts += 1
        return puts

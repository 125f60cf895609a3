"""The radio emulator's relay: every UAV broadcast in, per-receiver batches out.

Bus-generic: ``swarm sim`` runs it on a ``MemoryBus`` and ``swarm radio`` on a ``ZenohBus``,
so both make the same decisions from the same seeded ``RadioChannel``.

Frames that arrive between two ticks are only *queued* on arrival; ``tick(now)`` first decides
them all, in (stamp, sender) order against the newest true position of every receiver, then
delivers everything due by ``now``: one put per receiver per tick. Deciding at the tick, not on
arrival, makes the outcome independent of the order in which frames reached the relay, which
differs between an in-process loop and a set of processes.
"""

from __future__ import annotations

import heapq
import itertools
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from radio_emu.model import RadioChannel
from swarmnet.core.types import Odometry, Vec3
from swarmnet.transport import codec, keys
from swarmnet.transport.base import Bus, Subscription
from swarmnet.transport.messages import RxBatch, TxFrame

# Deliveries due up to this much after the tick time still go out with it: float rounding
# of ``k * dt`` must not push a zero-delay message to the next tick.
_DUE_SLACK_S = 1e-9


@dataclass
class RadioRelay:
    """Receives ``tx/odom`` frames, applies the channel, puts ``rx`` batches."""

    bus: Bus
    channel: RadioChannel
    run: str
    rejects: codec.RejectCounter = field(default_factory=codec.RejectCounter)
    positions: dict[int, Vec3] = field(default_factory=dict)
    """Newest true position of every UAV heard so far (the PHY header)."""
    _pending: list[TxFrame] = field(default_factory=list)
    _due: dict[int, list[tuple[float, int, Odometry]]] = field(default_factory=dict)
    _batch_seq: dict[int, int] = field(default_factory=dict)
    _order: itertools.count[int] = field(default_factory=itertools.count)
    on_frame: Callable[[TxFrame], None] | None = field(default=None, kw_only=True)
    """Called (on the bus's thread, after the frame is queued) for every accepted frame; the
    lockstep radio uses it to know when all frames of a tick are in. Must not block."""
    _sub: Subscription | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def start(self) -> None:
        self._sub = self.bus.subscribe(keys.all_tx_odom(self.run), self._on_frame)

    def close(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None

    def _on_frame(self, key: str, payload: bytes) -> None:
        # Runs on the bus's thread for Zenoh: decode, validate and queue only.
        frame = self.rejects.decode(key, payload, TxFrame)
        if frame is not None:
            with self._lock:
                self._pending.append(frame)
            if self.on_frame is not None:
                self.on_frame(frame)

    def forget(self, uav_id: int) -> None:
        """Stop delivering to and from a UAV that left (its liveliness token went away)."""
        self.positions.pop(uav_id, None)
        self._due.pop(uav_id, None)

    def tick(self, now: float, *, always_deliver: Iterable[int] = ()) -> int:
        """Decide the queued frames, then deliver what is due by ``now``; returns puts made.

        Receivers in ``always_deliver`` get a batch even when nothing is due (an empty one):
        in lockstep the batch is each UAV's cue that tick ``now`` is decided.
        """
        with self._lock:
            pending, self._pending = self._pending, []
        pending.sort(key=lambda f: (f.stamp, f.uav_id, f.seq))
        for frame in pending:
            self.positions[frame.uav_id] = frame.true_position
        for frame in pending:
            sender = frame.uav_id
            for receiver in sorted(self.positions):
                if receiver == sender:
                    continue
                decision = self.channel.transmit(
                    frame.stamp,
                    sender,
                    receiver,
                    frame.true_position,
                    self.positions[receiver],
                    seq=frame.seq,
                )
                queue = self._due.setdefault(receiver, [])
                for at in decision.deliver_at:
                    heapq.heappush(queue, (at, next(self._order), frame.odometry))
        puts = 0
        always = set(always_deliver)
        for receiver in sorted(always.union(self._due)):
            queue = self._due.get(receiver, [])
            batch: list[Odometry] = []
            while queue and queue[0][0] <= now + _DUE_SLACK_S:
                batch.append(heapq.heappop(queue)[2])
            if not batch and receiver not in always:
                continue
            seq = self._batch_seq.get(receiver, 0)
            self._batch_seq[receiver] = seq + 1
            message = RxBatch(receiver=receiver, seq=seq, stamp=now, odometry=tuple(batch))
            self.bus.put(keys.rx(self.run, receiver), codec.encode(message))
            puts += 1
        return puts

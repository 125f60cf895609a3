"""A lockstep recording in an order that does not depend on arrival: the same run, the same bytes.

``swarm record`` hears three streams: the UAVs' truths (written loop by loop, UAVs by id, once
a loop is complete), the run's events (launcher, clock service, radio) and the radio's stats.
The last two came in whenever Zenoh delivered them, between the loops, so two lockstep runs of
one scenario wrote the same messages in different places (and a sharded radio's summed stats
depended on which shard came first). In lockstep ``TickOrder`` holds them instead, and the
recorder writes them after the loop whose end they fall in (stamp <= the loop's end time), in
the order of ``order_key``: stamp, events before stats, then their contents. A loop, and what
falls in it, is written once a truth ``ORDER_MARGIN_LOOPS`` loops later has come (the radio
published what falls in loop k before the ticks that truth needed), or at the run's end once
every UAV has sent its last loop and every radio shard its final stats
(``RecorderProcess._settled``, which waits for those at most ``FINAL_STATS_WAIT_S``).

Bounded: what is held spans the margin (a dead UAV's loops are let go after ``lag_s`` as
before). A crash loses the loops not yet complete, the margin's few more than before; realtime
runs are written as they arrive, as before.
"""

from __future__ import annotations

from swarmnet.transport.messages import RadioStats, RunEvent

ORDER_MARGIN_LOOPS = 3
"""Loops a lockstep loop waits after it is complete: a truth of loop k + 3 comes after three
more clock ticks, each of which the radio decided after publishing what it had for loop k."""

HeldItem = RunEvent | tuple[int, RadioStats]
"""An event, or a radio shard's stats as ``(shard, stats)``."""


def order_key(item: HeldItem) -> tuple[float, int, str, int, str, int]:
    """Where ``item`` goes among its loop's events and stats: nothing of its arrival."""
    if isinstance(item, RunEvent):
        subject = -1 if item.subject is None else item.subject
        return (max(0.0, item.stamp), 0, item.kind, subject, item.detail, item.seq)
    shard, stats = item
    return (max(0.0, stats.stamp), 1, "", shard, "", stats.seq)


class TickOrder:
    """The events and radio stats of a lockstep run, held until their loop is written."""

    def __init__(self) -> None:
        self._held: list[HeldItem] = []
        self._finals: set[int] = set()
        self._shards: set[int] = set()

    def __len__(self) -> int:
        return len(self._held)

    def hold(self, item: HeldItem) -> None:
        """Keep ``item`` until ``due`` gives it."""
        self._held.append(item)
        if isinstance(item, tuple):
            shard, stats = item
            self._shards.add(shard)
            if stats.final:
                self._finals.add(shard)

    def radio_done(self) -> bool:
        """Whether every radio shard heard from has sent its final stats (and one has)."""
        return bool(self._shards) and self._finals >= self._shards

    def radio_heard(self) -> bool:
        """Whether any radio stats came (a run shorter than their period sends only the final)."""
        return bool(self._shards)

    def due(self, t_end: float) -> list[HeldItem]:
        """Every held item stamped at or before ``t_end``, taken out, in ``order_key`` order."""
        now = [i for i in self._held if order_key(i)[0] <= t_end]
        if now:
            self._held = [i for i in self._held if order_key(i)[0] > t_end]
        return sorted(now, key=order_key)

    def rest(self) -> list[HeldItem]:
        """Everything still held, in ``order_key`` order (the run's end)."""
        out, self._held = sorted(self._held, key=order_key), []
        return out

"""A Zenoh subscription the subscriber's own thread drains: no Python callback thread.

``ZenohBus.subscribe`` runs each sample's handler on a thread zenoh-python starts per
subscription, which takes the GIL from the process's loop for every sample and hands the
result over (a wake-up, a lock hand-off, cache traffic between threads). At 64 UAV processes
on 2 cores that thread cost each UAV 0.35-0.41 ms of CPU a loop (issue 13). A *polled*
subscription keeps the samples in a ring channel inside Zenoh (Rust, no GIL) and the caller
takes them when it looks (``drain``).

Facts (zenoh-python 1.10.2, checked in its source and by experiment): ``try_recv`` never
blocks and returns ``None`` when the channel is empty; ``recv`` has no timeout (it waits in
100 ms slices, checking signals in between), so a loop with deadlines polls with ``try_recv``
after its own timed waits. A ``RingChannel`` drops the *oldest* sample when full and never
blocks Zenoh's thread (a ``FifoChannel`` would block the session's receive path behind a
process that stopped looking, e.g. one frozen by SIGSTOP).
"""

from __future__ import annotations

from dataclasses import dataclass

from swarmnet.transport.zenoh import ZenohSubscription


@dataclass(eq=False)
class ZenohPolledSubscription(ZenohSubscription):
    """A subscription whose samples wait in Zenoh until ``drain`` takes them."""

    def drain(self) -> list[tuple[str, bytes]]:
        """Every sample received since the last call, oldest first, as ``(key, payload)``;
        never blocks; ``[]`` once closed."""
        subscriber = self._subscriber
        if subscriber is None or self.closed:
            return []
        out: list[tuple[str, bytes]] = []
        while (sample := subscriber.try_recv()) is not None:
            out.append((str(sample.key_expr), sample.payload.to_bytes()))
        return out

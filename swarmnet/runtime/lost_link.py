"""A UAV without a radio: noticing it, holding position, and catching up when it comes back.

A realtime radio sends every live UAV a batch at least every ``HEARTBEAT_S`` (empty if nothing
is due), so a UAV that has heard *no* batch for ``lost_link.timeout_s`` knows its radio is dead,
frozen, or cut off by a dead router, and is not merely alone. It then marks itself ``deaf``
(the health its truth messages carry: dashboard, launcher event) and takes the scenario's
lost-link action: ``hover`` holds the position it had (navigation aims there, obstacle
avoidance stays on; its neighbour table has emptied by then) or ``continue`` flies on to the
goal. When batches come back it resumes its goal. What a frozen radio then delivers late is
not news: entries older than the neighbour timeout are refused on arrival
(``SwarmAgent.hear``, reason ``stale``).

Catching up: while the router is down the UAV's truth messages reach nobody, so on resuming
it publishes again those of the loops since it last heard the radio (``TruthBuffer``); the
launcher and the recorder take each (loop, UAV) once. A router that is back within the deaf
timeout (clients reconnect in about 2 s) leaves no deaf spell but the same hole, so any gap of
more than ``GAP_S`` between batches (three heartbeats) is caught up the same way.

Only a gap in what the radio *sent* is an outage: the batches' stamps (the radio's time of
sending) jump too, since a radio that cannot reach a UAV sends it nothing, or what it sends is
lost. On an overloaded host the batches come late instead, in a burst with their stamps a
heartbeat apart, and the truths of those loops went out as usual: catching up then only added
load (a 64-UAV run on 2 cores published 742 catch-ups of ~20 truths each, as many truths again
as the run itself, in bursts, and lost samples behind them).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from swarmnet.core.types import Vec3
from swarmnet.faults import LostLinkParams

DEAF = "deaf"
HEARTBEAT_S = 0.25
"""Realtime: the radio sends every live UAV a batch at least this often (empty if nothing is
due)."""
GAP_S = 0.75
"""A silence between two radio batches longer than this (three heartbeats) is an outage."""


@dataclass
class LinkWatch:
    """Tracks the last radio batch; ``update`` says when the UAV turns deaf or resumes."""

    params: LostLinkParams
    last_heard: float | None = None
    last_stamp: float | None = None
    """The radio's time of sending of the last batch."""
    deaf_since: float | None = None
    deaf_loops: int = 0
    hold: Vec3 | None = None
    """``hover``: the position held while deaf."""
    outage_from: float | None = None
    """After a resume: when the radio last came through before the outage."""

    def heard(self, t: float, stamp: float | None = None) -> None:
        """A radio batch sent at ``stamp`` came at ``t`` (s): a gap over ``GAP_S`` since the
        last is an outage if the radio's sending has the gap too (no stamp: it has)."""
        if self.last_heard is not None and t - self.last_heard > GAP_S:
            sent_gap = stamp is None or self.last_stamp is None or stamp - self.last_stamp > GAP_S
            if sent_gap:
                start = self.last_heard
                self.outage_from = (
                    start if self.outage_from is None else min(self.outage_from, start)
                )
        self.last_heard, self.last_stamp = t, stamp

    def take_outage(self) -> float | None:
        """When the radio last came through before an outage that just ended, once."""
        if self.deaf:
            return None
        since, self.outage_from = self.outage_from, None
        return since

    def update(self, t: float, position: Vec3) -> str | None:
        """``"deaf"`` when the UAV just turned deaf, ``"resumed"`` when it just heard again."""
        quiet = self.last_heard is not None and t - self.last_heard > self.params.timeout_s
        if self.deaf_since is None:
            if quiet:
                self.deaf_since = t
                self.hold = position if self.params.action == "hover" else None
                return "deaf"
            return None
        if not quiet:
            # ``heard`` has set ``outage_from`` (the last batch before the silence) if the
            # radio's sending stopped too; late batches were no outage.
            self.deaf_since, self.hold = None, None
            return "resumed"
        self.deaf_loops += 1
        return None

    def silence_s(self, t: float) -> float:
        """How long past its heartbeat the radio has been silent at ``t`` (s; 0 while it is
        not, or before the first batch)."""
        if self.last_heard is None:
            return 0.0
        return max(0.0, t - self.last_heard - HEARTBEAT_S)

    @property
    def deaf(self) -> bool:
        """True while the UAV hears no radio (since ``update`` said ``deaf``)."""
        return self.deaf_since is not None


@dataclass
class TruthBuffer:
    """The encoded truth messages of the last ``keep`` loops, to publish again after an outage."""

    keep: int
    _items: deque[tuple[int, bytes]] = field(default_factory=deque)

    def add(self, loop: int, payload: bytes) -> None:
        """Keep the encoded truth of ``loop``, forgetting the oldest beyond ``keep``."""
        self._items.append((loop, payload))
        while len(self._items) > self.keep:
            self._items.popleft()

    def since(self, loop: int) -> list[bytes]:
        """The kept payloads of ``loop`` and later, oldest first."""
        return [p for k, p in self._items if k >= loop]

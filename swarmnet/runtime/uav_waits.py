"""How a UAV process waits on its inbox for clock ticks and radio batches (``UavWaits``).

A mixin of ``swarmnet.runtime.uav.UavProcess``: the waits both loops share (the start tick,
a stop signal, the launcher's check every quiet 0.25 s) and lockstep's wait for its tick's
batch. The realtime loop's collection of held deliveries stays in ``uav``
(``UavProcess._collect_until``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from swarmnet.exit_codes import EXIT_INFRASTRUCTURE, EXIT_OK, EXIT_ORPHANED, Stopped
from swarmnet.runtime.proc import Inbox, ParentWatch, Stop
from swarmnet.runtime.uav_config import UavConfig
from swarmnet.runtime.uav_rx import Rx
from swarmnet.transport.messages import ClockTick


def has_epoch(tick: ClockTick) -> bool:
    """A start tick (realtime: the run's epoch)."""
    return tick.epoch is not None


@dataclass(frozen=True)
class TickAtLeast:
    """Lockstep: a tick numbered ``k`` or later."""

    k: int

    def __call__(self, tick: ClockTick) -> bool:
        return tick.tick >= self.k


class UavWaits:
    """The waits of ``UavProcess`` (whose dataclass fields these are)."""

    uav_id: int
    config: UavConfig
    inbox: Inbox
    backlog: list[Rx]
    _watch: ParentWatch

    def _inbox_items(self, timeout_s: float) -> Iterator[object]:
        """What arrives, until ``timeout_s`` of waiting in vain in all; a stop signal raises.

        The launcher is checked every 0.25 s of quiet.
        """
        waited = 0.0
        while waited < timeout_s:
            item = self.inbox.get(min(0.25, timeout_s - waited))
            if item is None:
                waited += 0.25
                self._check_parent()
            elif isinstance(item, Stop):
                raise Stopped(EXIT_OK, f"signal {item.reason}")
            else:
                yield item

    def _wait_tick(self, accept: Callable[[ClockTick], bool], timeout_s: float) -> ClockTick:
        """The next tick ``accept`` takes; batches that arrive meanwhile are kept for later."""
        for item in self._inbox_items(timeout_s):
            if isinstance(item, ClockTick):
                self._check_dropped(item)
                if accept(item):
                    return item
            elif isinstance(item, Rx):
                self.backlog.append(item)
        raise Stopped(EXIT_ORPHANED, f"no clock tick for {timeout_s:g} s")

    def _wait_batch(self, t: float) -> Rx:
        """Lockstep: this tick's batch (stamp ``t``); re-sent ticks are checked for a drop."""
        for i, rx in enumerate(self.backlog):
            if rx.batch.stamp == t:
                del self.backlog[: i + 1]
                return rx
        timeout_s = self.config.silence_timeout_s
        for item in self._inbox_items(timeout_s):
            if isinstance(item, ClockTick):
                self._check_dropped(item)
            elif isinstance(item, Rx) and item.batch.stamp == t:
                return item
            # A batch of an earlier tick cannot come after that tick's own (one publisher,
            # in order); anything else is stale and dropped.
        raise Stopped(EXIT_ORPHANED, f"no radio batch for t={t:g} in {timeout_s:g} s")

    def _check_dropped(self, tick: ClockTick) -> None:
        if tick.live is not None and self.uav_id not in tick.live:
            raise Stopped(EXIT_INFRASTRUCTURE, f"dropped by the clock at tick {tick.tick}")

    def _check_parent(self) -> None:
        if self._watch.gone():
            raise Stopped(EXIT_ORPHANED, "launcher gone")

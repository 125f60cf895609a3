"""The counters of a radio of K shards (and of restarted radios), summed into one.

Each shard publishes the counters of the decisions it made (``keys.radio_stats(run, k)``); the
shards decide for disjoint sets of receivers, so the run's counters are the sums of every
shard's newest ones, plus the last counters of each shard process that was replaced (a
restarted radio starts counting at 0). With one radio this is its newest message.

A realtime radio sends its counters alone (no per-link rows) between its full messages, so
a shard's link rows are those of its newest message that carried any.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from swarmnet.transport.messages import RadioStats


def _add(into: dict[str, int], pairs: Iterable[tuple[str, int]]) -> None:
    for name, count in pairs:
        into[name] = into.get(name, 0) + count


@dataclass
class RadioTotals:
    """The run's radio counters, from every shard's newest message (module docstring)."""

    latest: dict[int, RadioStats] = field(default_factory=dict)
    """Per shard: its newest message (by ``seq``)."""
    links: dict[int, tuple[tuple[int, int, tuple[int, ...]], ...]] = field(default_factory=dict)
    """Per shard: the link rows of its newest message that had any."""
    past: dict[str, int] = field(default_factory=dict)
    """Counters of shard processes that were replaced."""
    past_rejects: dict[str, int] = field(default_factory=dict)

    def add(self, shard: int, stats: RadioStats) -> None:
        """Take ``stats`` of ``shard`` if it is its newest."""
        prev = self.latest.get(shard)
        if prev is None or stats.seq >= prev.seq:
            self.latest[shard] = stats
            if stats.links:
                self.links[shard] = stats.links

    def replaced(self, shard: int) -> None:
        """Shard ``shard``'s process is started again: keep what the old one counted."""
        old = self.latest.pop(shard, None)
        self.links.pop(shard, None)
        if old is not None:
            _add(self.past, old.counters)
            _add(self.past_rejects, old.rejects)

    def finished(self) -> set[int]:
        """The shards whose newest message is their final one (sent as the shard ended)."""
        return {shard for shard, stats in self.latest.items() if stats.final}

    def counters(self) -> dict[str, int]:
        """The summed channel counters."""
        out = dict(self.past)
        for stats in self.latest.values():
            _add(out, stats.counters)
        return out

    def merged(self) -> RadioStats | None:
        """One ``RadioStats`` with the summed counters and rejects (``None`` before any)."""
        if not self.latest and not self.past:
            return None
        rejects = dict(self.past_rejects)
        for stats in self.latest.values():
            _add(rejects, stats.rejects)
        newest = max(self.latest.values(), key=lambda s: s.stamp, default=None)
        links = tuple(row for shard in self.latest for row in self.links.get(shard, ()))
        return RadioStats(
            seq=sum(s.seq for s in self.latest.values()),
            stamp=newest.stamp if newest is not None else 0.0,
            counters=tuple(sorted(self.counters().items())),
            rejects=tuple(sorted(rejects.items())),
            final=bool(self.latest) and all(s.final for s in self.latest.values()),
            links=links,
        )

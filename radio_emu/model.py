"""Radio channel models: pure and seeded (no I/O, no clocks, no Zenoh).

A ``RadioChannel`` decides, for one broadcast from ``sender`` heard by ``receiver``, whether it
is delivered and when. Callers pass simulated time explicitly, so the same seed gives the same
decisions in ``swarm sim`` (MemoryBus) and ``swarm run`` (Zenoh relay).

This first version implements the unit-disk range cutoff; richer models extend ``RadioParams``
and ``RadioChannel.transmit`` without changing the call.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RadioParams:
    """Parameters of the channel; the scenario's ``[radio]`` table maps onto these fields."""

    range_m: float = 50.0
    """Unit-disk range: a receiver farther than this from the sender never hears it."""


@dataclass(frozen=True, slots=True)
class Delivery:
    """The channel's decision for one (broadcast, receiver) pair.

    ``deliver_at`` holds the simulated arrival times (empty when dropped, more than one when
    the channel duplicates); ``reason`` names why it was dropped (``"range"``, ``"loss"``, ...).
    """

    deliver_at: tuple[float, ...]
    reason: str | None = None


@dataclass
class RadioChannel:
    """Seeded channel for a whole swarm: per-link decisions and counters."""

    params: RadioParams
    seed: int
    counters: Counter[str] = field(default_factory=Counter)

    def transmit(
        self, t: float, sender: int, receiver: int, sender_pos: Vec3, receiver_pos: Vec3
    ) -> Delivery:
        """Decide the fate of one broadcast sent at time ``t`` from ``sender`` to ``receiver``."""
        self.counters["sent"] += 1
        if math.dist(sender_pos, receiver_pos) > self.params.range_m:
            self.counters["dropped_range"] += 1
            return Delivery((), "range")
        self.counters["delivered"] += 1
        return Delivery((t,))

"""Sent ahead, one batch a loop: when a realtime radio puts what it decided for a receiver.

A radio that sends ahead (``RadioRelay(send_ahead=True)``, docs/radio.md) decides every frame
at its next tick (100 Hz). Putting each tick's decisions at once hands a receiver as many
batches a loop as there are ticks in which frames of that loop came in: 1.5-4.4 a loop on a
loaded machine, each one a Zenoh put, a router hop, a callback, a wake-up and a decode in
the receiving process (issue 13: the receiver's per-loop CPU, not the entries, is what
limits 64 processes on 2 cores).

A receiver only *uses* what it heard when it steps, once a loop at its step phase (``t_k`` +
``phases[receiver]``, ``swarmnet.runtime.timing.step_phase_s``). So ``OneBatchPerLoop`` keeps
a receiver's decided entries (``HeldBatch``) and says to put them when

- an entry can still be delivered on time (its delivery time lies after the tick that decided
  it: a configured delay), or its channel delay is longer than ``held_delay_s`` (a delay the
  radio could have met, missed only because this tick came late): at once, as before, so an
  entry is never made later than it was and the receiver's ``ReleaseQueue`` still releases it
  at its time; or
- the receiver's next step is less than a tick and ``lead_s`` away: the last tick from which a
  batch reaches it before it steps (``lead_s`` is the allowance for the transport).

An entry with a delay shorter than the radio's own path (no configured delay: every entry of
a capacity run) is late anyway; it now waits at the radio instead of in the receiver until the
receiver is about to step, and what the receiver steps on is the same. Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from swarmnet.core.types import Odometry

Fresh = tuple[list[Odometry], list[bytes], tuple[float, ...], bool]
"""One receiver's decisions of a tick: odometry, wire rows, delivery times, and whether one of
them can still be delivered on time."""

LEAD_S = 0.01
"""Default transport allowance: a batch goes out at least this long before its receiver steps
(at 100 Hz ticks, 10-20 ms before it)."""


@dataclass
class HeldBatch:
    """One receiver's decided entries not yet put: odometry, wire records, delivery times, and
    the radio time from which a tick puts them."""

    put_at: float
    odometry: list[Odometry] = field(default_factory=list)
    rows: list[bytes] = field(default_factory=list)
    due: list[float] = field(default_factory=list)

    def add(self, odometry: list[Odometry], rows: list[bytes], due: tuple[float, ...]) -> None:
        """Append a tick's decisions for this receiver (in the order of their decision)."""
        self.odometry += odometry
        self.rows += rows
        self.due += due


@dataclass(frozen=True)
class OneBatchPerLoop:
    """Puts a receiver's held entries once a loop before it steps, or at once when one can
    still be on time (module docstring)."""

    loop_period_s: float
    tick_period_s: float
    phases: Mapping[int, float]
    """Receiver -> how long after ``t_k`` it steps (s); a receiver not listed gets every tick's
    entries at once."""
    lead_s: float = LEAD_S

    @property
    def held_delay_s(self) -> float:
        """Entries with a channel delay up to this may wait (a tick and the lead: no radio
        path delivers them on time)."""
        return self.tick_period_s + self.lead_s

    def __post_init__(self) -> None:
        if not self.loop_period_s > 0 or not self.tick_period_s > 0:
            raise ValueError("loop_period_s and tick_period_s must be > 0")
        if not self.lead_s >= 0:
            raise ValueError(f"lead_s must be >= 0, got {self.lead_s}")

    def next_step(self, receiver: int, now: float) -> float:
        """The first moment after ``now`` at which ``receiver`` steps (``now`` if unknown)."""
        phase = self.phases.get(receiver)
        if phase is None:
            return now
        dt = self.loop_period_s
        return (math.floor((now - phase) / dt) + 1) * dt + phase

    def put_at(self, receiver: int, now: float, on_time: bool) -> float:
        """From when a tick puts what the tick at ``now`` decided for ``receiver``: at once if
        an entry can still be ``on_time``, else from the last tick before its next step."""
        if on_time:
            return -math.inf
        return self.next_step(receiver, now) - self.tick_period_s - self.lead_s


def coalesced(
    rule: OneBatchPerLoop,
    held: dict[int, HeldBatch],
    now: float,
    fresh: dict[int, Fresh],
    always: set[int],
) -> dict[int, Fresh]:
    """What the tick at ``now`` puts: the ``held`` batches whose time has come (or whose
    receiver gets a batch anyway, ``always``), this tick's decisions (``fresh``) added to
    them first; the batches put leave ``held``."""
    for receiver, (batch, rows, due, ahead) in fresh.items():
        put_at = rule.put_at(receiver, now, ahead)
        waiting = held.get(receiver)
        if waiting is None:
            waiting = held[receiver] = HeldBatch(put_at)
        else:
            waiting.put_at = min(waiting.put_at, put_at)
        waiting.add(batch, rows, due)
    out: dict[int, Fresh] = {}
    for receiver in [r for r, w in held.items() if w.put_at <= now or r in always]:
        w = held.pop(receiver)
        out[receiver] = (w.odometry, w.rows, tuple(w.due), False)
    return out

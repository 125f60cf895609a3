"""Time for the runtime processes: injected clocks (trio style) and the lockstep machinery.

Every process loop asks a ``Clock`` what time it is and how long it may wait for its inbox
before the next deadline; it never calls ``time.sleep``/``time.time`` itself. This module is
the one place of the runtime that reads the OS clocks.

- ``RealtimeClock``: simulated time = wall time since a shared *epoch* (a Unix time handed to
  every process by the launcher's start tick), measured on the monotonic clock so NTP steps
  do not move it.
- ``LockstepClock``: simulated time moves only when the clock authority's ``ClockTick`` says
  so; waiting for the next deadline means waiting for the next message (``sleep_time`` is
  infinite).
- ``MockClock``: virtual time a test moves by hand.

The lockstep protocol itself (``docs/runtime.md``) is two small pure state machines, so it can
be tested without processes:

- ``TickAuthority``: the clock authority (in the launcher). Issues tick k with the list of
  live UAVs, collects their ``ClockAck``s, advances when all are in, and drops a UAV that stays
  silent past ``timeout_s`` (or whose liveliness token vanished), re-issuing tick k with the
  shorter list if others still wait for their batch. It also sees every UAV's frame: when one
  UAV froze before broadcasting, *every* UAV is without an ack (all wait for the radio, which
  waits for the frame), and the frames tell the frozen one from those merely waiting.
- ``FrameGate``: the radio's side. Tick k may be decided once a frame stamped ``t_k`` has come
  from every UAV the tick lists, so that ``RadioRelay.tick(t_k)`` sees exactly the frames that
  ``swarm sim`` would (Zenoh does not order messages across sessions).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

from swarmnet.transport.messages import ClockTick

WAIT_FOREVER = math.inf


class Clock(ABC):
    """Simulated time of one process, in seconds since the run's time 0."""

    @abstractmethod
    def now(self) -> float:
        """Current simulated time, s."""

    @abstractmethod
    def sleep_time(self, deadline: float) -> float:
        """Wall seconds to wait until simulated ``deadline`` (0 if it passed; inf: never)."""


class RealtimeClock(Clock):
    """Simulated time is wall time since ``epoch`` (Unix seconds), read on the monotonic clock.

    Until ``start`` is called the epoch is the moment of construction. ``monotonic`` and
    ``wall`` can be injected (tests); they default to ``time.monotonic`` and ``time.time``.
    """

    def __init__(
        self,
        epoch: float | None = None,
        *,
        monotonic: Callable[[], float] | None = None,
        wall: Callable[[], float] | None = None,
    ) -> None:
        self._monotonic = monotonic or time.monotonic
        self._wall = wall or time.time
        # One offset between the two clocks, taken once: "wall epoch" -> "monotonic epoch".
        self._offset = self._wall() - self._monotonic()
        self._epoch_mono = self._monotonic()
        if epoch is not None:
            self.start(epoch)

    def start(self, epoch: float) -> None:
        """Make simulated time 0 the Unix time ``epoch`` (may lie in the future)."""
        self._epoch_mono = epoch - self._offset

    @property
    def epoch(self) -> float:
        """The Unix time of simulated time 0."""
        return self._epoch_mono + self._offset

    def now(self) -> float:
        """Simulated time (s): monotonic seconds since the epoch."""
        return self._monotonic() - self._epoch_mono

    def sleep_time(self, deadline: float) -> float:
        """Wall seconds left until simulated ``deadline`` (0 if it has passed)."""
        return max(0.0, deadline - self.now())

    def wall(self) -> float:
        """Unix time now (to hand an epoch to other processes)."""
        return self._wall()

    def elapsed(self) -> float:
        """Monotonic seconds (for timeouts that have nothing to do with simulated time)."""
        return self._monotonic()

    @staticmethod
    def sleep(seconds: float) -> None:
        """Block for ``seconds`` of wall time (bounded waits in supervisors and tests)."""
        if seconds > 0:
            time.sleep(seconds)


class LockstepClock(Clock):
    """Simulated time set by the clock authority's ticks; waiting is waiting for a message."""

    def __init__(self) -> None:
        self._t = 0.0

    def advance(self, t: float) -> None:
        """Jump to tick time ``t`` (never backwards)."""
        if t < self._t:
            raise ValueError(f"lockstep time cannot go back from {self._t} to {t}")
        self._t = t

    def now(self) -> float:
        """Simulated time (s) of the last tick."""
        return self._t

    def sleep_time(self, deadline: float) -> float:
        """0 if the current tick reached ``deadline``, else ``WAIT_FOREVER`` (ticks move time)."""
        return 0.0 if deadline <= self._t else WAIT_FOREVER


class MockClock(Clock):
    """Virtual time for tests: ``jump`` moves it; ``sleep_time`` is the remaining virtual time."""

    def __init__(self, t: float = 0.0) -> None:
        self._t = t

    def jump(self, seconds: float) -> None:
        """Move virtual time ``seconds`` forward (``ValueError`` if negative)."""
        if seconds < 0:
            raise ValueError(f"cannot jump back {seconds} s")
        self._t += seconds

    def now(self) -> float:
        """The virtual time (s)."""
        return self._t

    def sleep_time(self, deadline: float) -> float:
        """Virtual seconds left until ``deadline`` (0 if it has passed)."""
        return max(0.0, deadline - self._t)


# ----------------------------------------------------------------------------- lockstep


@dataclass
class AuthorityStep:
    """What the authority wants done after an input: ticks to publish, UAVs declared dead."""

    publish: list[ClockTick] = field(default_factory=list)
    dead: list[int] = field(default_factory=list)


@dataclass
class TickAuthority:
    """The lockstep clock authority: advances tick k -> k+1 once every live UAV acked k.

    Pure: the caller passes the current (wall, monotonic) time in seconds to every method and
    publishes what comes back. ``timeout_s`` is how long a UAV may stay silent on a tick before
    it is declared dead; it must cover the slowest honest step under load.
    """

    uav_ids: tuple[int, ...]
    loops: int
    dt: float
    timeout_s: float
    live: set[int] = field(init=False)
    tick: int = field(default=-1, init=False)
    """The tick being worked on (-1 before ``start``; ``loops`` when finished)."""
    acked: set[int] = field(default_factory=set, init=False)
    framed: set[int] = field(default_factory=set, init=False)
    """UAVs whose frame for the current tick was seen."""
    issued_at: float = field(default=0.0, init=False)
    dead: list[int] = field(default_factory=list, init=False)
    """Every UAV dropped so far, in order."""

    def __post_init__(self) -> None:
        if self.loops < 0 or not self.dt > 0 or not self.timeout_s > 0:
            raise ValueError("loops must be >= 0, dt and timeout_s > 0")
        self.live = set(self.uav_ids)

    @property
    def done(self) -> bool:
        """True after the last tick, or once every UAV has been dropped."""
        return self.tick >= self.loops or (self.tick >= 0 and not self.live)

    def time_of(self, k: int) -> float:
        """Simulated time of tick k: exactly ``k * dt``, the float ``swarm sim`` uses."""
        return k * self.dt

    def current(self) -> ClockTick:
        """The ``ClockTick`` being worked on, listing the UAVs still live."""
        return ClockTick(self.tick, self.time_of(self.tick), live=tuple(sorted(self.live)))

    def start(self, now: float) -> AuthorityStep:
        """Issue tick 0 (nothing if the run has no loops)."""
        if self.tick != -1:
            raise RuntimeError("TickAuthority already started")
        return self._advance(now)

    def on_ack(self, uav_id: int, tick: int, now: float) -> AuthorityStep:
        """A UAV finished ``tick``; acks of other ticks or of dropped UAVs are ignored."""
        if self.done or tick != self.tick or uav_id not in self.live:
            return AuthorityStep()
        self.acked.add(uav_id)
        return self._advance(now) if self.live <= self.acked else AuthorityStep()

    def on_frame(self, uav_id: int, stamp: float) -> None:
        """A UAV broadcast its frame stamped ``stamp`` (a sign of life within the tick)."""
        if not self.done and self.tick >= 0 and stamp == self.time_of(self.tick):
            self.framed.add(uav_id)

    def drop(self, uav_id: int, now: float) -> AuthorityStep:
        """Drop a UAV known to be gone (its liveliness token vanished, its process exited)."""
        if self.done or uav_id not in self.live:
            return AuthorityStep()
        return self._remove({uav_id}, now)

    def poll(self, now: float) -> AuthorityStep:
        """Declare dead the UAVs silent on the current tick for longer than ``timeout_s``.

        Silent first means "sent no frame": those hold up the radio and so everyone else.
        Only when every live UAV has broadcast are the ones without an ack the silent ones
        (the radio has decided the tick, so their batch was sent).
        """
        if self.done or self.tick < 0 or now - self.issued_at <= self.timeout_s:
            return AuthorityStep()
        no_frame = self.live - self.framed - self.acked
        return self._remove(no_frame or self.live - self.acked, now)

    def _remove(self, gone: set[int], now: float) -> AuthorityStep:
        gone = gone & self.live
        self.live -= gone
        self.dead.extend(sorted(gone))
        step = AuthorityStep(dead=sorted(gone))
        if self.live <= self.acked:
            # Everyone left has finished this tick (the radio must have decided it): go on.
            nxt = self._advance(now)
            step.publish, step.dead = nxt.publish, step.dead + nxt.dead
        else:
            # Some wait for their batch, which the radio holds back for the dead UAV's frame:
            # re-issue the tick with the shorter list so the radio stops waiting.
            self.issued_at = now
            step.publish.append(self.current())
        return step

    def _advance(self, now: float) -> AuthorityStep:
        self.tick += 1
        self.acked = set()
        self.framed = set()
        self.issued_at = now
        if self.done:
            return AuthorityStep()
        return AuthorityStep(publish=[self.current()])


@dataclass
class FrameGate:
    """The radio's lockstep gate: which tick may be decided now.

    Feed it every ``ClockTick`` and every frame's (sender, stamp); ``ready()`` returns the tick
    once a frame stamped with its time has come from every UAV it lists. A re-issued tick
    (same number, shorter list) replaces the one waiting; ticks at or before the last decided
    one are ignored.
    """

    pending: ClockTick | None = None
    decided: int = -1
    _seen: dict[float, set[int]] = field(default_factory=dict)

    def on_tick(self, tick: ClockTick) -> None:
        """Take a tick from the authority: it waits in place of an older (or same-numbered) one."""
        if tick.tick <= self.decided:
            return
        if self.pending is None or tick.tick >= self.pending.tick:
            self.pending = tick

    def on_frame(self, uav_id: int, stamp: float) -> None:
        """A frame from ``uav_id`` stamped at simulated ``stamp`` (s) was seen."""
        self._seen.setdefault(stamp, set()).add(uav_id)

    def ready(self) -> ClockTick | None:
        """The waiting tick once each UAV it lists sent a frame stamped at its time, else None."""
        tick = self.pending
        if tick is None:
            return None
        live = set(tick.live or ())
        return tick if live <= self._seen.get(tick.t, set()) else None

    def mark_decided(self, tick: ClockTick) -> None:
        """The radio decided ``tick``: forget it and every frame stamp up to its time."""
        self.decided = tick.tick
        self.pending = None
        for stamp in [s for s in self._seen if s <= tick.t]:
            del self._seen[stamp]

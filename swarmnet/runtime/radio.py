"""``swarm radio``: the radio emulator process, a ``RadioRelay`` on a ``ZenohBus``.

The relay and its seeded ``RadioChannel`` are the ones ``swarm sim`` uses; this module only
decides *when* the relay ticks: in realtime it is the run's start authority and ticks at
``rate_hz``, half a period off the UAVs' loop times; in lockstep a ``FrameGate`` holds tick k
until every UAV the tick lists has sent its frame of ``t_k``. It also applies radio events
(the schedule and live ``RadioControl``), publishes ``RadioStats`` and, sharded, decides for
its share of the receivers. docs/radio.md ("The radio process") has the design: the start, the
tick grid, where the delay is applied, events, stats, shards and the decision log. Options and
the shards' share: ``swarmnet.runtime.radio_config``; the decision log:
``swarmnet.runtime.radio_decision_log``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

from swarmnet.exit_codes import EXIT_OK, EXIT_ORPHANED, Stopped
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.coalesce import OneBatchPerLoop
from swarmnet.radio.relay import MAX_FRAMES_PER_TICK, RadioRelay
from swarmnet.radio.schedule import RadioEvent
from swarmnet.runtime.clock import FrameGate, RealtimeClock
from swarmnet.runtime.lost_link import HEARTBEAT_S
from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, freeze_heap
from swarmnet.runtime.radio_config import RadioConfig, shard_share, shard_token
from swarmnet.runtime.radio_decision_log import DecisionLog
from swarmnet.runtime.timing import step_phase_s
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.messages import (
    ClockTick,
    RadioControl,
    RadioStats,
    RunEvent,
    TxFrame,
)
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus

_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class _Frame:
    uav_id: int
    stamp: float


@dataclass(frozen=True, slots=True)
class _Gone:
    uav_id: int


@dataclass(frozen=True, slots=True)
class _Alive:
    name: str
    """``uav<id>`` or a service name."""


@dataclass
class RadioProcess:
    """``swarm radio``: the relay on a Zenoh bus, ticked realtime or lockstep (module docstring)."""

    scenario: Scenario
    bus: ZenohBus
    config: RadioConfig
    clock: RealtimeClock = field(default_factory=RealtimeClock)
    inbox: Inbox = field(default_factory=Inbox)
    channel: RadioChannel = field(init=False)
    relay: RadioRelay = field(init=False)
    ticks: int = 0
    _stats_seq: int = 0
    _last_sim_t: float = 0.0
    _tick_rejects: RejectCounter = field(default_factory=RejectCounter)
    _event_seq: int = 0
    _listeners: set[int] = field(default_factory=set)
    """Realtime: the UAVs that get a heartbeat batch (every UAV of the run, minus the gone)."""

    def __post_init__(self) -> None:
        cfg = self.config
        self._mine = shard_share(self.scenario.uav_ids, cfg.shard, cfg.shards)
        """The UAVs this process decides for and delivers to (all of them unless sharded)."""
        self.channel = RadioChannel(self.scenario.radio, self.scenario.seed)
        path = self.config.decision_log
        self._measure = None if path is None else DecisionLog(path, self.clock)
        measure = self._measure
        hook = self._on_frame if self.config.lockstep or measure is not None else None
        send_ahead = not self.config.lockstep and self.config.release_at == "receiver"
        self.relay = RadioRelay(
            self.bus,
            self.channel,
            self.config.run,
            on_frame=hook,
            schedule=self.scenario.schedule,
            on_event=self._on_radio_event,
            on_decision=None if measure is None else measure.on_decision,
            on_put=None if measure is None else measure.on_put,
            send_ahead=send_ahead,
            coalesce=self._coalesce() if send_ahead else None,
            senders=frozenset(self.scenario.uav_ids),
            receivers=self._mine if self.config.shards > 1 else None,
            frames_per_tick=MAX_FRAMES_PER_TICK,
        )
        self._watch = ParentWatch(self.config.watch_pid)
        self._listeners = set(self._mine)

    def _coalesce(self) -> OneBatchPerLoop | None:
        """One batch a loop per receiver, just before its step phase (``timing.step_phase_s``)."""
        lead = self.config.batch_lead_s
        if lead is None:
            return None
        dt = self.scenario.swarm.loop_period_s
        window = self.config.uav_rx_window_s
        phases = {u: step_phase_s(window, dt, u) for u in self._mine}
        return OneBatchPerLoop(dt, 1.0 / self.config.rate_hz, phases, lead)

    # ------------------------------------------------------------------ handlers (Zenoh threads)

    def _on_frame(self, frame: TxFrame) -> None:
        if self._measure is not None:
            self._measure.on_frame(frame)
        if self.config.lockstep:
            self.inbox.put(_Frame(frame.uav_id, frame.stamp))

    def _on_tick(self, key: str, payload: bytes) -> None:
        tick = self._tick_rejects.decode(key, payload, ClockTick)
        if tick is not None:
            self.inbox.put(tick)

    def _on_gone(self, key: str) -> None:
        uav = keys.parse_uav(key)
        if uav is not None:
            self.inbox.put(_Gone(uav))

    def _on_ctl(self, key: str, payload: bytes) -> None:
        msg = self._tick_rejects.decode(key, payload, RadioControl)
        if msg is not None:
            self.inbox.put(msg)

    # ------------------------------------------------------------------ radio events (main loop)

    def _control(self, msg: RadioControl) -> None:
        """Turn a control message into a live event, or refuse it with a reason."""
        try:
            event = RadioEvent(0.0, msg.action, msg.groups, msg.uav, msg.changes)
        except ValueError as err:
            self._publish_event(self._last_sim_t, f"ctl {msg.seq}: refused: {err}", None)
            return
        self.relay.apply(event, f"ctl {msg.seq}")

    def _on_radio_event(self, t: float, event: RadioEvent, error: str | None, source: str) -> None:
        what = event.describe()
        if source.startswith("ctl "):
            detail = f"{source}: " + (f"refused: {what}: {error}" if error else f"applied {what}")
        else:
            detail = f"{source} t={event.t_s:g} s: {what}" + (f" refused: {error}" if error else "")
        _log.info("radio event at t=%.3f: %s", t, detail)
        self._publish_event(t, detail, event.uav)

    def _publish_event(self, t: float, detail: str, subject: int | None) -> None:
        if self.config.shard != 0:
            return  # every shard applies the event alike; shard 0 tells the run
        msg = RunEvent(
            self._event_seq, max(0.0, t), "radio", subject, detail[: validate.MAX_DETAIL_LEN]
        )
        self._event_seq += 1
        self.bus.put(keys.events(self.config.run), codec.encode(msg))

    def _on_alive(self, key: str) -> None:
        name = keys.token_name(key)
        if name is not None:
            self.inbox.put(_Alive(name))

    # ------------------------------------------------------------------ main

    def run(self) -> int:
        """Relay until the run ends or a stop signal; the exit code."""
        run = self.config.run
        self.relay.start()
        self.bus.subscribe(keys.clock(run), self._on_tick)
        self.bus.subscribe(keys.radio_ctl(run), self._on_ctl)
        self.bus.subscribe_alive(keys.all_alive(run), self._on_alive, self._on_gone)
        if not self.config.lockstep and self.config.await_services:
            self.bus.subscribe_alive(keys.all_service_alive(run), self._on_alive, lambda _k: None)
        self.bus.declare_alive(
            keys.service_alive(run, shard_token(self.config.shard, self.config.shards))
        )
        code = EXIT_OK
        freeze_heap()
        try:
            if self.config.lockstep:
                self._lockstep()
            else:
                self._realtime()
        except Stopped as stop:
            code = stop.code
            _log.info("radio stopping: %s", stop)
        finally:
            self.relay.close()
            if self._measure is not None:
                self._measure.write()
        self._publish_stats(final=True)
        return code

    def _realtime(self) -> None:
        start = self._wait_start()
        assert start.epoch is not None
        self.clock.start(start.epoch)
        start_payload = codec.encode(start)
        period = 1.0 / self.config.rate_hz
        end = self.scenario.duration_s + self.config.linger_s
        next_stats = self.config.stats_period_s
        next_counts = self.config.counts_period_s
        next_start = -math.inf  # at once: the epoch is only start_delay_s ahead
        n = 0
        authority = self.config.shard == 0
        while True:
            if authority and self.clock.now() >= next_start:
                # Repeated so a process that subscribed late (or restarted) still gets it.
                self.bus.put(keys.clock(self.config.run), start_payload)
                next_start = self.clock.now() + 1.0
            grid = (n + 0.5) * period
            # Wake for the grid tick, or earlier when a queued delivery falls due.
            due = self.relay.next_due()
            wake = grid if due is None else min(grid, due)
            while (item := self.inbox.get_until(self.clock, wake)) is not None:
                self._handle(item)
            now = self.clock.now()
            if now > end:
                return
            self.relay.deliver(now)  # what is due first, then decide the new frames
            # A batch (empty if need be) to every live UAV that got none for a heartbeat: a
            # UAV that hears nothing at all can tell a dead or frozen radio from an empty sky
            # (``lost_link``); one that got a batch of entries lately needs none.
            quiet = self.relay.quiet(self._listeners, now - HEARTBEAT_S)
            self.relay.tick(now, always_deliver=quiet)
            self._last_sim_t = now
            if now < grid:
                continue  # a delivery wake-up, not a grid tick
            self.ticks += 1
            # Skip ticks missed under load instead of firing them back to back.
            n = max(n + 1, math.floor(now / period - 0.5) + 1)
            if now >= next_stats:
                next_stats = now + self.config.stats_period_s
                next_counts = now + self.config.counts_period_s
                self._publish_stats()
                self._check_parent()
            elif now >= next_counts:
                next_counts = now + self.config.counts_period_s
                self._publish_stats(links=False)

    def _lockstep(self) -> None:
        gate = FrameGate()
        last = self.scenario.loops - 1
        stats_every = max(1, round(self.config.stats_period_s * self.scenario.swarm.loop_rate_hz))
        live: set[int] = set(self.scenario.uav_ids)
        silent = 0.0
        timeout = self.config.start_timeout_s
        while gate.decided < last:
            item = self.inbox.get(0.25)
            if item is None:
                silent += 0.25
                if silent > timeout:
                    raise Stopped(EXIT_ORPHANED, f"no tick or frame for {timeout:g} s")
                self._check_parent()
                continue
            silent = 0.0
            timeout = self.config.silence_timeout_s
            if isinstance(item, ClockTick):
                gate.on_tick(item)
                for gone in live - set(item.live or ()):
                    self.relay.forget(gone)
                live = set(item.live or ())
            elif isinstance(item, _Frame):
                gate.on_frame(item.uav_id, item.stamp)
            else:
                self._handle(item)
            while (ready := gate.ready()) is not None:
                mine = [u for u in ready.live or () if u in self._mine]
                self.relay.tick(ready.t, always_deliver=mine)
                gate.mark_decided(ready)
                self._last_sim_t = ready.t
                self.ticks += 1
                if self.ticks % stats_every == 0:
                    self._publish_stats()

    def _wait_start(self) -> ClockTick:
        """Wait for every UAV and awaited service to be up, then decide the epoch.

        A start tick from someone else (an external clock authority) is taken as is.
        """
        if self.config.epoch is not None:
            return ClockTick(0, 0.0, epoch=self.config.epoch)
        if self.config.shard != 0:
            return self._wait_epoch()
        want = {keys.uav_chunk(u) for u in self.scenario.uav_ids} | set(self.config.await_services)
        up: set[str] = set()
        deadline = self.clock.elapsed() + self.config.start_timeout_s
        while not want <= up:
            left = deadline - self.clock.elapsed()
            if left <= 0:
                _log.warning("radio: starting without %s", ", ".join(sorted(want - up)))
                break
            item = self.inbox.get(min(0.25, left))
            if item is None:
                self._check_parent()
            elif isinstance(item, ClockTick) and item.epoch is not None:
                return item
            elif isinstance(item, _Alive):
                up.add(item.name)
            else:
                self._handle(item)
        return ClockTick(0, 0.0, epoch=self.clock.wall() + self.config.start_delay_s)

    def _wait_epoch(self) -> ClockTick:
        """Shard k > 0: the start tick of shard 0 (which waits for this shard's token)."""
        deadline = self.clock.elapsed() + 2 * self.config.start_timeout_s
        while self.clock.elapsed() < deadline:
            item = self.inbox.get(0.25)
            if item is None:
                self._check_parent()
            elif isinstance(item, ClockTick):
                if item.epoch is not None:
                    return item
            elif not isinstance(item, _Alive):
                self._handle(item)
        raise Stopped(EXIT_ORPHANED, "no start tick from radio shard 0")

    def _handle(self, item: object) -> None:
        if isinstance(item, Stop):
            raise Stopped(EXIT_OK, f"signal {item.reason}")
        if isinstance(item, _Gone):
            self.relay.forget(item.uav_id)
            self._listeners.discard(item.uav_id)
        elif isinstance(item, _Alive):
            name = item.name
            if name.startswith("uav") and name[3:].isdigit() and int(name[3:]) in self._mine:
                self._listeners.add(int(name[3:]))
        elif isinstance(item, RadioControl):
            self._control(item)
        # Frames and ticks in realtime: nothing to do.

    def _check_parent(self) -> None:
        if self._watch.gone():
            raise Stopped(EXIT_ORPHANED, "launcher gone")

    def _publish_stats(self, *, final: bool = False, links: bool = True) -> None:
        rejects = self.relay.rejects.snapshot()
        for reason, count in self._tick_rejects.snapshot().items():
            rejects[reason] = rejects.get(reason, 0) + count
        cfg = self.config
        stats = RadioStats(
            self._stats_seq,
            max(0.0, self._last_sim_t),
            counters=tuple(sorted(self.channel.counters.items())),
            rejects=tuple(sorted(rejects.items())),
            final=final,
            # Bounded by what one message may carry (a full mesh of 32 UAVs).
            links=tuple(self.relay.link_rows()[: validate.MAX_BATCH]) if links else (),
        )
        self._stats_seq += 1
        key = keys.radio_stats(cfg.run, cfg.shard if cfg.shards > 1 else None)
        self.bus.put(key, codec.encode(stats))

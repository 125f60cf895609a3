"""``swarm record``: writes a multi-process run to ``run.mcap`` from the UAVs' truth messages.

The file has the schema of ``swarm sim``'s (``swarmnet.record``): the recorder gathers the
``TruthState`` of every UAV for loop k and writes the loop once all UAVs have reported it,
or, so that a dead UAV cannot stall it, once any UAV is ``lag_loops`` ahead (or the run is
over). Events: the launcher's ``RunEvent``s, neighbour joins/losses (from the neighbour ids in
the truth), collisions and obstacle penetrations (from the true positions, like ``swarm sim``).

Time: a realtime run is recorded in Unix time. The file is opened at the radio's start tick
(``ClockTick.epoch``, the Unix time of simulated time 0), or, if a truth message or event comes
first (a recorder started late), with the epoch estimated as now minus that message's stamp.
A lockstep run uses ``swarmnet.record.SIM_EPOCH_NS`` like ``swarm sim``.

Order: a realtime run's events and radio stats are written as they arrive. A lockstep run's
are held and written after the loop they fall in, sorted (``record_order``), so two lockstep
runs of one scenario write the same bytes.

Crash safety is ``RunRecorder``'s: chunks are closed and flushed at least every simulated
second, so a SIGKILLed recorder leaves a file readable up to its last chunk; on SIGTERM/SIGINT
it writes what it holds and closes the file properly.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarmnet.evaluation import SafetyCheck
from swarmnet.exit_codes import EXIT_OK, EXIT_ORPHANED
from swarmnet.live.tee import LiveSink
from swarmnet.record import SIM_EPOCH_NS, RunRecorder
from swarmnet.runtime.backfill import recorded_samples
from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, freeze_heap
from swarmnet.runtime.radio_totals import RadioTotals
from swarmnet.runtime.record_order import ORDER_MARGIN_LOOPS, HeldItem, TickOrder
from swarmnet.scenario import Scenario
from swarmnet.segments import next_segment
from swarmnet.transport import keys
from swarmnet.transport.messages import ClockTick, RadioStats, RunEvent, TruthState
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus

_log = logging.getLogger(__name__)


FINAL_STATS_WAIT_S = 2.0
"""Lockstep: how long the run's last loops wait for the radio's final stats once every UAV has
sent its last loop (the radio sends them as it ends; the launcher gives the recorder 3 s after
the radio's end)."""


@dataclass(frozen=True)
class RecordConfig:
    """How ``swarm record`` runs: run id, output folder, its waits (s), clock and live view."""

    run: str
    out: Path | None
    """Where run.mcap goes; None: no file, only the live view (``foxglove``)."""
    lag_s: float = 1.0
    """Write a loop without a missing UAV once another UAV is this far ahead."""
    start_timeout_s: float = 60.0
    silence_timeout_s: float = 30.0
    all_gone_s: float = 10.0
    """End once every UAV's token has been gone this long. Not at once: while a router
    restarts every token vanishes for a few seconds (DESIGN §8) and the run goes on."""
    end_quiet_s: float = 0.5
    """End once every UAV's token is gone and nothing was heard this long, if some UAV has
    reported the run's last loop: then the run is over, not a router restarting."""
    watch_pid: int | None = None
    clock: str = "realtime"
    """``realtime`` (Unix times in the file) or ``lockstep`` (the fixed ``SIM_EPOCH_NS``)."""
    foxglove: str | None = None
    """``HOST:PORT``: also serve the recording's channels live to Foxglove (``swarmnet.live``)."""


@dataclass(frozen=True, slots=True)
class _Gone:
    uav_id: int


@dataclass(frozen=True, slots=True)
class _Back:
    uav_id: int


@dataclass
class RecorderProcess:
    """``swarm record``: gathers each loop's truth from every UAV, writes it to ``run.mcap``."""

    scenario: Scenario
    bus: ZenohBus
    config: RecordConfig
    inbox: Inbox = field(default_factory=Inbox)
    rejects: RejectCounter = field(default_factory=RejectCounter)
    next_loop: int = 0
    written: int = 0
    _buffer: dict[int, dict[int, TruthState]] = field(default_factory=dict)
    _last_seq: dict[int, int] = field(default_factory=dict)
    _gone: set[int] = field(default_factory=set)
    _finished: set[int] = field(default_factory=set)
    """UAVs whose truth of the run's last loop came: they send nothing more (see ``_take``)."""
    _max_seen: int = -1
    _neighbours: dict[int, frozenset[int]] = field(default_factory=dict)
    _recorder: RunRecorder | None = None
    _live: LiveSink | None = None
    _early_events: list[RunEvent] = field(default_factory=list)
    _radio: RadioTotals = field(default_factory=RadioTotals)
    _segment: Path | None = None
    _order: TickOrder | None = None
    """Lockstep: the events and radio stats held until their loop is written."""
    _finished_at: float | None = None
    """Lockstep: when (monotonic) every UAV had sent its last loop."""

    def __post_init__(self) -> None:
        self._safety = SafetyCheck(self.scenario)
        rate = self.scenario.swarm.loop_rate_hz
        self.lag_loops = max(1, round(self.config.lag_s * rate))
        self._watch = ParentWatch(self.config.watch_pid)
        if self.config.clock == "lockstep":
            self._order = TickOrder()

    # ------------------------------------------------------------------ handlers (Zenoh threads)

    def _on_truth(self, key: str, payload: bytes) -> None:
        truth = self.rejects.decode(key, payload, TruthState)
        if truth is not None:
            self.inbox.put(truth)

    def _on_event(self, key: str, payload: bytes) -> None:
        event = self.rejects.decode(key, payload, RunEvent)
        if event is not None:
            self.inbox.put(event)

    def _on_radio_stats(self, key: str, payload: bytes) -> None:
        stats = self.rejects.decode(key, payload, RadioStats)
        shard = keys.radio_shard_of(key)
        if stats is not None and shard is not None:
            self.inbox.put((shard, stats))

    def _on_clock(self, key: str, payload: bytes) -> None:
        tick = self.rejects.decode(key, payload, ClockTick)
        if tick is not None and tick.epoch is not None:
            self.inbox.put(tick)

    def _on_gone(self, key: str) -> None:
        uav = keys.parse_uav(key)
        if uav is not None:
            self.inbox.put(_Gone(uav))

    def _on_back(self, key: str) -> None:
        uav = keys.parse_uav(key)
        if uav is not None:
            self.inbox.put(_Back(uav))

    # ------------------------------------------------------------------ main

    def run(self) -> int:
        """Record until the run ends (every UAV gone or silent, or a stop signal); the exit code."""
        run = self.config.run
        code = EXIT_OK
        if self.config.foxglove is not None:
            from swarmnet.live.foxglove import FoxgloveSink, parse_address

            self._live = FoxgloveSink(*parse_address(self.config.foxglove))
            _log.warning("recorder: foxglove live view on %s", self._live.url)
        try:
            self.bus.subscribe(keys.all_truth(run), self._on_truth)
            self.bus.subscribe(keys.events(run), self._on_event)
            self.bus.subscribe(keys.all_radio_stats(run), self._on_radio_stats)
            if self.config.clock == "realtime":
                self.bus.subscribe(keys.clock(run), self._on_clock)
            self.bus.subscribe_alive(keys.all_alive(run), self._on_back, self._on_gone)
            self.bus.declare_alive(keys.service_alive(run, "record"))
            freeze_heap()
            code = self._loop()
            recorder = self._open(None)
            self._flush(recorder, everything=True)
            if self._order is not None:
                self._write_held(recorder, self._order.rest())
        finally:
            if self._recorder is not None:
                self._recorder.close()
            if self._live is not None:
                self._live.close()
        _log.info("recorder wrote %d loops to %s", self.written, self._path())
        return code

    def _path(self) -> Path | None:
        if self.config.out is None:
            return None
        if self._segment is None:
            # A restarted recorder continues into the next segment, never over the last one.
            self._segment = next_segment(self.config.out)
        return self._segment

    def _open(self, item: object) -> RunRecorder:
        """The recorder, opened on first use with the run's epoch (see the module docstring)."""
        if self._recorder is not None:
            return self._recorder
        if self.config.clock != "realtime":
            epoch_ns, base = SIM_EPOCH_NS, "lockstep"
        elif isinstance(item, ClockTick) and item.epoch is not None:
            epoch_ns, base = round(item.epoch * 1e9), "realtime"
        else:
            stamp = item.stamp if isinstance(item, TruthState) else 0.0
            epoch_ns, base = round((time.time() - max(0.0, stamp)) * 1e9), "realtime"
        self._recorder = RunRecorder(
            self._path(), self.scenario.meta(), epoch_ns=epoch_ns, time_base=base, live=self._live
        )
        for event in self._early_events:
            self._recorder.event(max(0.0, event.stamp), event.kind, event.subject, event.detail)
        self._early_events.clear()
        return self._recorder

    def _loop(self) -> int:
        silent, timeout = 0.0, self.config.start_timeout_s
        while self.next_loop < self.scenario.loops:
            item = self.inbox.get(0.25)
            if isinstance(item, ClockTick | TruthState):
                self._open(item)
            if item is None:
                silent += 0.25
                if silent > timeout:
                    _log.warning("recorder: no truth for %g s, closing", timeout)
                    return EXIT_ORPHANED
                if self._watch.gone():
                    return EXIT_ORPHANED
                if self._all_gone(silent):
                    return EXIT_OK
                if self._order is not None and self._recorder is not None:
                    self._flush(self._recorder)  # the run's end may wait for nothing more
                continue
            if isinstance(item, Stop):
                return EXIT_OK
            if isinstance(item, TruthState):
                silent, timeout = 0.0, self.config.silence_timeout_s
                self._take(item)
            elif isinstance(item, tuple | RunEvent) and self._order is not None:
                self._order.hold(item)
            elif isinstance(item, tuple):
                self._radio_stats(self._recorder, *item)
            elif isinstance(item, RunEvent):
                if self._recorder is None:
                    self._early_events.append(item)  # before the start tick: kept until then
                else:
                    self._recorder.event(item.stamp, item.kind, item.subject, item.detail)
            elif isinstance(item, _Gone):
                self._gone.add(item.uav_id)
            elif isinstance(item, _Back):
                self._gone.discard(item.uav_id)
            if self._recorder is not None:
                self._flush(self._recorder)
        return EXIT_OK

    def _radio_stats(self, recorder: RunRecorder | None, shard: int, stats: RadioStats) -> None:
        """Write the run's radio counters with ``shard``'s new ones: a sharded radio's
        counters are the sums of its shards'."""
        prev = self._radio.latest.get(shard)
        if prev is not None and stats.seq < prev.seq:
            self._radio.replaced(shard)  # a restarted radio counts from 0 again
        self._radio.add(shard, stats)
        merged = self._radio.merged()
        if recorder is not None and merged is not None:
            counters = dict(merged.counters)
            counters["rejected"] = sum(n for _, n in merged.rejects)
            recorder.radio_stats(max(0.0, stats.stamp), counters)

    def _write_held(self, recorder: RunRecorder, items: list[HeldItem]) -> None:
        """Lockstep: held events and radio stats, in the order given (``record_order``)."""
        for item in items:
            if isinstance(item, RunEvent):
                recorder.event(max(0.0, item.stamp), item.kind, item.subject, item.detail)
            else:
                self._radio_stats(recorder, *item)

    def _all_gone(self, silent_s: float) -> bool:
        """Every UAV's token gone, and nothing heard for ``all_gone_s``, or only for
        ``end_quiet_s`` at the end of the run (some UAV reported its last loop).

        At the end a UAV whose last truths never came (it skipped loops it was too late for,
        or died) would otherwise hold those loops back for ``all_gone_s``, longer than the
        launcher waits for the recorder, which then had to be signalled.
        """
        if not set(self.scenario.uav_ids) <= self._gone:
            return False
        quiet = self.config.end_quiet_s if self._finished else self.config.all_gone_s
        return silent_s >= quiet

    def _take(self, truth: TruthState) -> None:
        k = truth.seq
        if k < self.next_loop or k >= self.scenario.loops:
            return  # too late: that loop is on disk already
        self._buffer.setdefault(k, {})[truth.uav_id] = truth
        self._last_seq[truth.uav_id] = max(self._last_seq.get(truth.uav_id, -1), k)
        self._max_seen = max(self._max_seen, k)
        if k == self.scenario.loops - 1:
            # A UAV publishes its last loop last (a catch-up after an outage comes before the
            # loop that noticed it), in order on one key: nothing more comes from it.
            self._finished.add(truth.uav_id)

    def _complete(self, k: int) -> bool:
        # Every UAV is waited for, also one whose token is gone: a finished UAV's token can
        # vanish before its last truth message arrives. A dead one holds a loop back only
        # until another UAV is ``lag_loops`` ahead, or until the run is over. One that has
        # reported the last loop has sent all it will.
        have = self._buffer.get(k, {})
        return all(uid in have or uid in self._finished for uid in self.scenario.uav_ids)

    def _flush(self, recorder: RunRecorder, *, everything: bool = False) -> None:
        while self.next_loop < self.scenario.loops:
            k = self.next_loop
            ready = self._complete(k) or self._max_seen >= k + self.lag_loops
            if ready and self._order is not None and not self._settled(k):
                ready = False  # lockstep: what falls in loop k may still be on its way
            if not ready and not (everything and self._max_seen >= k):
                return
            samples = self._buffer.pop(k, {})
            if samples:
                self._write(recorder, k, samples)
            if self._order is not None:
                t_end = (k + 1) * self.scenario.swarm.loop_period_s
                self._write_held(recorder, self._order.due(t_end))
            self.next_loop += 1

    def _settled(self, k: int) -> bool:
        """Lockstep: nothing more can fall in loop k (``record_order``): a truth
        ``ORDER_MARGIN_LOOPS`` later came, or the run is over: every UAV sent its last loop
        and every radio shard its final stats (not waited for without any radio stats, nor
        longer than ``FINAL_STATS_WAIT_S``)."""
        if self._max_seen >= k + ORDER_MARGIN_LOOPS:
            return True
        assert self._order is not None
        if not set(self.scenario.uav_ids) <= self._finished:
            return False
        if self._order.radio_done() or not self._order.radio_heard():
            return True
        now = time.monotonic()
        if self._finished_at is None:
            self._finished_at = now
        return now - self._finished_at >= FINAL_STATS_WAIT_S

    def _write(self, recorder: RunRecorder, k: int, truths: dict[int, TruthState]) -> None:
        dt = self.scenario.swarm.loop_period_s
        t_loop, t_end = k * dt, (k + 1) * dt
        ordered = [truths[uid] for uid in sorted(truths)]
        samples, neighbours = recorded_samples(ordered)
        # Whom each UAV heard this loop (the radio graph), if every UAV said so.
        heard: dict[int, tuple[int, ...]] | None = {}
        for s in ordered:
            if s.heard_ids is None or heard is None:
                heard = None
            else:
                heard[s.uav_id] = s.heard_ids
        for uid, ids in neighbours.items():
            before = self._neighbours.get(uid, frozenset())
            now = frozenset(ids)
            for nid in sorted(now - before):
                recorder.event(t_loop, "joined", uid, f"neighbour {nid}")
            for nid in sorted(before - now):
                recorder.event(t_loop, "lost", uid, f"neighbour {nid}")
            self._neighbours[uid] = now
        self._safety_events(recorder, t_end, ordered)
        recorder.loop(k, t_end, samples, neighbours, heard)
        self.written += 1

    def _safety_events(self, recorder: RunRecorder, t: float, truths: list[TruthState]) -> None:
        """Collisions and penetrations of this loop, each pair once (``swarmnet.evaluation``)."""
        positions = np.array([s.position for s in truths], dtype=float).reshape(-1, 3)
        _, found = self._safety.loop(t, [s.uav_id for s in truths], positions)
        for e in found:
            event = e.as_dict()
            recorder.event(event["t"], event["kind"], event["uav_id"], event["detail"])

"""``swarm uav``: one UAV as its own OS process, a thin loop around ``UavNode``.

The node is exactly the one ``swarm sim`` steps (``UavNode.create(scenario, K, field)``), so
the dynamics, MPC and Algorithm 1 are the same code; this module only moves messages:

- odometry out: ``TxFrame`` on ``keys.tx_odom`` (to the radio, never directly to other UAVs);
- odometry in: ``RxBatch`` on ``keys.rx``, decoded through a ``RejectCounter`` on Zenoh's
  thread and handed to the loop through the ``Inbox`` (handlers never block); a realtime
  radio sends each entry ahead with its delivery time, and the loop holds it in a
  ``ReleaseQueue`` (``swarmnet.radio.release``) until then;
- ground truth: ``TruthState`` on ``keys.truth`` every loop (for recorder, launcher, dashboard);
- timing: ``UavStats`` on ``keys.uav_stats`` about once a second and a final one at exit;
- presence: a liveliness token on ``keys.alive``.

Two loops, chosen by the clock:

realtime
    waits for the start tick (``ClockTick.epoch``, from the radio), then runs loop k at
    simulated time ``t_k = k * dt`` of the shared epoch, in ``swarm sim``'s phases spread over
    wall time: broadcast at ``t_k``; collect what the radio delivers until its step phase,
    ``t_k + rx_window_s`` or later (``step_phase_s``: spread by id, so the swarm's processes
    do not all want a core at once), waking up at every held entry's delivery time, so each is
    delivered when the radio said, not when the loop next looks; take it in and step. The
    window matters: Algorithm 1 is sensitive to stale neighbour data (with the neighbours'
    odometry one loop old, ``nav_planar_5`` needs twice as long to gather round the goal), so
    each loop waits for its own loop's frames, which the radio relays within a few ms. A
    frame later than the window counts in the next loop. A loop that ends after the next one
    should have started is an *overrun*.
    A process that starts late joins at the current loop; one that falls more than
    ``MAX_BEHIND_LOOPS`` behind (it was suspended, say) skips ahead instead of racing
    through the missed loops, and counts them as overruns. Late but never stopped, its vehicle
    holds through them and their truths say so; resumed from a stop (SIGCONT) it publishes
    none (``swarmnet.runtime.overload``). Realtime steps go through a reach guard.
lockstep
    per tick k (``docs/runtime.md``): wait for ``ClockTick`` k, broadcast the frame of ``t_k``,
    wait for this tick's batch from the radio (sent even when empty: it is the step trigger),
    take it in, step, publish truth, acknowledge. The phases are ``swarm sim``'s, so the
    trajectory is bit-identical.

Either loop ends after ``scenario.loops`` loops, on SIGTERM/SIGINT (within one loop, well under
a second), when the launcher disappears, or (lockstep) when the authority drops this UAV.
"""

from __future__ import annotations

import logging
import math
import os
from collections import Counter
from dataclasses import dataclass, field

from swarmnet.core.column_agent import COLUMNS_FROM_UAVS, ColumnAgent
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.reach_guard_columns import ColumnGuard
from swarmnet.errors import ConfigError
from swarmnet.exit_codes import EXIT_OK, EXIT_ORPHANED, Stopped
from swarmnet.node import UavNode
from swarmnet.runtime.clock import Clock, LockstepClock, RealtimeClock
from swarmnet.runtime.inbox_guard import bounded_hold, inbox_rejects
from swarmnet.runtime.lost_link import DEAF, LinkWatch, TruthBuffer
from swarmnet.runtime.overload import ThawWatch, held_loops, reach_guard_for
from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, freeze_heap
from swarmnet.runtime.timing import LoopTiming, step_phase_s
from swarmnet.runtime.uav_config import UavConfig
from swarmnet.runtime.uav_kernel import kernel_for
from swarmnet.runtime.uav_link import TruthRepeats, follow_link
from swarmnet.runtime.uav_poll import polls_radio
from swarmnet.runtime.uav_publish import UavPublisher
from swarmnet.runtime.uav_rx import Chunk, RadioInbox, Rx, hear_all
from swarmnet.runtime.uav_truth import ProbeRow, write_probe
from swarmnet.runtime.uav_waits import TickAtLeast, UavWaits, has_epoch
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys
from swarmnet.transport.base import PolledSubscription
from swarmnet.transport.messages import (
    ClockAck,
    ClockTick,
    RxBatch,
    UavStats,
)
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.rx_rows import RxRows
from swarmnet.transport.zenoh import ZenohBus

_log = logging.getLogger(__name__)

MAX_BEHIND_LOOPS = 5


@dataclass(frozen=True, slots=True)
class _Wake:
    """Put in the inbox by the handler: an entry is due before the loop's planned wake-up."""


_WAKE = _Wake()


def check_uav_id(scenario: Scenario, uav_id: int) -> None:
    """``ConfigError`` naming ``--id`` unless ``uav_id`` is one of the scenario's UAVs."""
    if uav_id not in scenario.uav_ids:
        ids = list(scenario.uav_ids)
        raise ConfigError(f"--id: UAV {uav_id} is not in the scenario (ids {ids})")


@dataclass
class UavProcess(UavWaits):
    """One UAV as an OS process: its ``UavNode`` flown loop by loop over Zenoh, hearing the
    radio's batches, publishing odometry, truth and health, until the flight ends or the
    launcher is gone (``run`` returns the exit code)."""

    scenario: Scenario
    uav_id: int
    bus: ZenohBus
    config: UavConfig
    clock: Clock = field(default_factory=RealtimeClock)
    inbox: Inbox = field(default_factory=Inbox)
    node: UavNode = field(init=False)
    obstacles: ObstacleField = field(init=False)
    rejects: RejectCounter = field(default_factory=RejectCounter)
    timing: LoopTiming = field(default_factory=LoopTiming)
    health: str = "starting"
    backlog: list[Rx] = field(default_factory=list)
    """Batches that arrived while waiting for a tick (lockstep: this tick's may come early)."""
    radio: RadioInbox = field(init=False)
    """What the radio sent, held until its delivery time (``swarmnet.runtime.uav_rx``)."""
    _watch: ParentWatch = field(init=False)
    polled: PolledSubscription | None = field(default=None, init=False)
    """The radio's batches, kept in Zenoh until the loop drains them (``uav_poll``), or
    ``None``: a handler takes them in (``_on_rx``)."""

    def __post_init__(self) -> None:
        check_uav_id(self.scenario, self.uav_id)
        # Build the node (and its MPC solvers) before announcing ourselves, so start-up work
        # never lands inside a timed loop.
        self.obstacles = ObstacleField(self.scenario.obstacles)
        self.node = UavNode.create(self.scenario, self.uav_id, self.obstacles)
        self.columns = not self.config.lockstep and len(self.scenario.uav_ids) >= COLUMNS_FROM_UAVS
        """A realtime UAV of a large swarm hears batches as columns (``ColumnAgent``)."""
        if self.columns:
            self.node.agent = ColumnAgent.like(self.node.agent)
        # Algorithm 1 compiled, where the flock module built ahead of time is (the same bits).
        self.node.agent.kernel = kernel_for(self.node.agent)
        self.link = LinkWatch(self.scenario.lost_link)
        probe: list[ProbeRow] | None = [] if self.config.probe_log is not None else None
        self.radio = RadioInbox(
            bounded_hold(self.scenario),
            self.link,
            self.timing,
            self.scenario.swarm.neighbour_timeout_s,
            probe,
        )
        self.truths = TruthBuffer(keep=round(30.0 * self.scenario.swarm.loop_rate_hz))
        self.publish = UavPublisher(self.bus, self.config.run, self.uav_id, self.truths)
        self.repeats = TruthRepeats()
        self.thaw = ThawWatch()
        self._goal = self.node.agent.goal
        self._watch = ParentWatch(self.config.watch_pid)
        if self.config.lockstep and not isinstance(self.clock, LockstepClock):
            self.clock = LockstepClock()

    # ------------------------------------------------------------------ handlers (Zenoh threads)

    def _decode_rx(self, key: str, payload: bytes) -> RxBatch | RxRows | None:
        return (
            self.rejects.decode_rx_rows(key, payload)  # no ``Odometry`` per entry (issue 13)
            if self.columns
            else self.rejects.decode(key, payload, RxBatch)
        )

    def _on_rx(self, key: str, payload: bytes) -> None:
        batch = self._decode_rx(key, payload)
        if batch is None:
            return
        rx = Rx(batch, self.clock.now())
        if not self.radio.live:
            self.inbox.put(rx)
        elif self.radio.on_batch(rx, rx.received):  # realtime: taken in here (uav_rx)
            self.inbox.put(_WAKE)

    def _on_tick(self, key: str, payload: bytes) -> None:
        tick = self.rejects.decode(key, payload, ClockTick)
        if tick is not None:
            self.inbox.put(tick)

    # ------------------------------------------------------------------ main

    def run(self) -> int:
        """Fly the scenario; returns the process exit code. The caller closes the bus."""
        run, uid = self.config.run, self.uav_id
        if polls_radio(self.scenario, lockstep=self.config.lockstep):
            self.polled = self.bus.subscribe_polled(keys.rx(run, uid))  # uav_poll
        else:
            self.bus.subscribe(keys.rx(run, uid), self._on_rx)
        self.bus.subscribe(keys.clock(run), self._on_tick)
        # Token last: whoever sees it may rely on our subscriptions being in place.
        self.bus.declare_alive(keys.alive(run, uid))
        freeze_heap()
        try:
            if self.config.lockstep:
                self._lockstep()
            else:
                self._realtime()
            code = EXIT_OK
            self.health = "done"
        except Stopped as stop:
            code = stop.code
            self.health = stop.reason or "stopped"
            _log.info("uav %d stopping: %s", uid, self.health)
        self._publish_stats(final=True)
        if self.radio.probe is not None and self.config.probe_log is not None:
            write_probe(self.config.probe_log, self.radio.probe)
        if self.radio.held.late:
            late = self.radio.held.late
            _log.info("uav %d: %d entries came after their delivery time", uid, late)
        guard = self.node.agent.guard
        if guard is not None and guard.scaled:
            _log.warning(
                "uav %d: reach guard shortened %d steps (%d holds)", uid, guard.scaled, guard.held
            )
        refused = self._inbox_rejects()
        if refused:
            _log.warning("uav %d: inbox refused %s", uid, dict(sorted(refused.items())))
        return code

    def _realtime(self) -> None:
        assert isinstance(self.clock, RealtimeClock)
        start = self._wait_tick(has_epoch, self.config.start_timeout_s)
        assert start.epoch is not None
        self.clock.start(start.epoch)
        self.health = "ok"
        guard = reach_guard_for(self.scenario, self.uav_id)
        self.node.agent.guard = ColumnGuard.like(guard) if self.columns else guard
        self.thaw.install()
        dt, loops = self.scenario.swarm.loop_period_s, self.scenario.loops
        stats_every = max(1, round(1.0 / dt))
        heard: list[Chunk] = []
        step_after_s = step_phase_s(self.config.rx_window_s, dt, self.uav_id)
        k = max(0, math.ceil(self.clock.now() / dt - 1e-9))
        if k and not self.thaw.take():
            self._publish_held(0, min(k, loops))  # started late: it stood at its spawn point
        while k < loops:
            thawed = self.thaw.take()
            behind = math.floor(self.clock.now() / dt) - k
            if behind > MAX_BEHIND_LOOPS:
                _log.warning(
                    "uav %d: %d loops behind at t=%.1f, skipped (%s)", self.uav_id, behind,
                    k * dt, "resumed from a stop: no truths" if thawed else "late: held",
                )  # fmt: skip
                self.timing.overruns += behind
                self.timing.loops += behind
                if not thawed:  # late, not stopped: its vehicle held (swarmnet.runtime.overload)
                    self._publish_held(k, min(behind, loops - k))
                k += behind
                continue
            t = k * dt
            self._collect_until(t, heard)
            self.publish.frame(self.node.broadcast(t))
            self._collect_until(t + step_after_s, heard)
            # The latest of this loop's deliveries, also those the agent refuses as stale: a
            # backlogged radio path may deliver nothing fresh, the table empties, and only
            # this says how old the UAV's picture of its neighbours is.
            latest = hear_all(self.node, heard, t, columns=self.columns)
            with self.radio.lock:  # the link watch is the handler's too
                self._lost_link(t, k)
                silence = self.link.silence_s(self.clock.now())
            # Own lag for the overload rule (swarmnet.core.staleness): how late this step is,
            # how long the radio has been silent beyond its heartbeat (a starved radio
            # delivers nothing, so no entry can tell how late the data is), or how late its
            # deliveries came.
            now = self.clock.now()
            self.node.agent.lag_s = max(now - t, silence, latest)
            self.node.step(t)
            late = self.clock.now() > t + dt
            self.health = DEAF if self.link.deaf else "late" if late else "ok"
            self.timing.loop_done(late)
            self._publish_truth(k)
            k += 1
            if k % stats_every == 0:
                self._publish_stats()
                self._check_parent()

    def _lockstep(self) -> None:
        assert isinstance(self.clock, LockstepClock)
        loops = self.scenario.loops
        stats_every = max(1, round(self.scenario.swarm.loop_rate_hz))
        timeout = self.config.start_timeout_s
        for k in range(loops):
            tick = self._wait_tick(TickAtLeast(k), timeout)
            timeout = self.config.silence_timeout_s
            if tick.tick != k:
                raise Stopped(EXIT_ORPHANED, f"clock jumped from tick {k} to {tick.tick}")
            self.health = "ok"
            self.clock.advance(tick.t)
            self.publish.frame(self.node.broadcast(tick.t))
            rx = self._wait_batch(tick.t)
            # No delivery times in lockstep: the batch is delivered as it came, in its order.
            self.radio.take_in(rx)
            self.node.hear((o for o, _late in self.radio.deliver(rx.received)), tick.t)
            self.node.step(tick.t)
            self.timing.loop_done(False)
            self._publish_truth(k)
            self.bus.put(
                keys.clock_ack(self.config.run, self.uav_id),
                codec.encode(ClockAck(self.uav_id, k, tick.t)),
            )
            if (k + 1) % stats_every == 0:
                self._publish_stats()
                self._check_parent()

    # ------------------------------------------------------------------ waiting

    def _collect_until(self, deadline: float, heard: list[Chunk]) -> None:
        """Realtime: take in batches and deliver held odometry at its time, until ``deadline``.

        The wait ends early at every held entry's delivery time, so the entry reaches
        ``heard`` then (its ``delivered`` time in the probe) and not at the deadline.
        """
        radio = self.radio
        radio.live = True  # from now on the handler takes batches in (uav_rx.RadioInbox)
        while True:
            item = self.inbox.get_until(self.clock, radio.plan(deadline))
            if isinstance(item, Rx):  # came before the loop went live
                radio.on_batch(item, self.clock.now())
            elif isinstance(item, Stop):
                raise Stopped(EXIT_OK, f"signal {item.reason}")
            # Realtime: later start ticks (the launcher repeats them) change nothing; a
            # ``_WAKE`` only says that something held is due sooner than planned.
            now = self.clock.now()
            if self.polled is not None:
                self._take_polled(now)
            radio.collect(now, heard)
            if item is None and now >= deadline:
                return

    def _take_polled(self, now: float) -> None:
        """Take in the batches waiting in the polled subscription (``uav_poll``), as the
        handler would have on their arrival; if one has to be held (the radio sends ahead: a
        delay set live), batches come through the handler from now on, to wake the loop."""
        assert self.polled is not None
        for key, payload in self.polled.drain():
            batch = self._decode_rx(key, payload)
            if batch is not None:
                self.radio.on_batch(Rx(batch, now), now)
        if self.radio.held.next_due() is not None:
            _log.info("uav %d: the radio sends ahead, batches through a handler now", self.uav_id)
            self.polled.close()
            self.polled = None
            self.bus.subscribe(keys.rx(self.config.run, self.uav_id), self._on_rx)

    def _lost_link(self, t: float, k: int) -> None:
        """Realtime: turn deaf (hover or continue) without radio batches, resume with them."""
        follow_link(self.node, self.link, self.scenario.lost_link, self._goal, t)
        again = self.repeats.due(self.link, self.truths, self.scenario, self.uav_id, t)
        self.publish.truths_again(again)  # what a dead router may have swallowed

    # ------------------------------------------------------------------ publishing

    def _publish_held(self, first: int, count: int) -> None:
        """The truths of loops the process was too late to decide, its vehicle holding."""
        if self.node.odometry is None:
            self.node.broadcast(first * self.scenario.swarm.loop_period_s)  # what a truth names
        for skipped in held_loops(self.node, first, count):
            self._publish_truth(skipped)

    def _publish_truth(self, k: int) -> None:
        """The true state after loop ``k``."""
        rejected = self.rejects.total + sum(self.radio.held.rejected.values())
        rejected += sum(self.node.agent.rejected.values())  # = _inbox_rejects().total()
        dt = self.scenario.swarm.loop_period_s
        self.publish.truth(self.node, self.obstacles, k, dt, self.health, rejected)

    def _inbox_rejects(self) -> Counter[str]:
        return inbox_rejects(self.rejects, self.radio.held, self.node.agent)

    def _publish_stats(self, *, final: bool = False) -> None:
        stats = UavStats(
            self.uav_id,
            self.publish.stats_seq,
            max(0.0, self.clock.now()),
            pid=os.getpid(),
            loops=self.timing.loops,
            overruns=self.timing.overruns,
            age_hist=tuple(self.timing.ages.counts),
            rejected=self._inbox_rejects().total(),
            final=final,
        )
        self.publish.stats(stats)

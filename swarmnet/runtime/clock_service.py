"""``swarm clock``: the lockstep clock authority as a process of its own.

``swarm run --clock lockstep`` keeps the authority inside the launcher, which also supervises
the processes it spawned. Where nobody spawns them (docker compose, or processes started by
hand), this process is the authority instead, with the same pure ``TickAuthority``:

1. it waits until every UAV of the scenario and every awaited service (``radio``, and
   ``record`` when recording) has its liveliness token up; after ``start_timeout_s`` it starts
   with the UAVs that are up (none up: exit 4);
2. it issues tick 0 and advances tick k -> k+1 once every live UAV acknowledged k;
3. a UAV silent on a tick for ``lockstep_timeout_s`` (or whose token vanished, unless it
   acks within ``TOKEN_GRACE_S``: a UAV that finished leaves so) is dropped: the
   re-issued tick lists the UAVs left, the radio stops waiting for it and the UAV, should it
   wake up, sees it is no longer live and exits (code 3). Each drop is published as a
   ``RunEvent`` (kind ``dropped``) on ``keys.events``, which the recorder writes into the run;
4. after the last tick it exits 0.

It cannot kill a dropped process (it has no handle on it); under compose a frozen container
stays frozen, dropped, until ``docker compose down``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from swarmnet.exit_codes import EXIT_OK, EXIT_ORPHANED, Stopped
from swarmnet.runtime.clock import RealtimeClock, TickAuthority
from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, freeze_heap
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.messages import ClockAck, ClockTick, RunEvent, TxFrame
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import LivelinessHandler, ZenohBus

_log = logging.getLogger(__name__)

SERVICE = "clock"


@dataclass(frozen=True)
class ClockServiceConfig:
    """How ``swarm clock`` runs: its run id, its timeouts (s) and the services it waits for."""

    run: str
    lockstep_timeout_s: float = 2.0
    """A UAV silent this long on one tick is dropped."""
    start_timeout_s: float = 60.0
    """Start without the UAVs still missing after this long."""
    await_services: tuple[str, ...] = ("radio",)
    """Service tokens (``keys.service_alive``) to wait for besides the UAVs."""
    watch_pid: int | None = None

    def __post_init__(self) -> None:
        if not self.lockstep_timeout_s > 0 or not self.start_timeout_s > 0:
            raise ValueError("lockstep_timeout_s and start_timeout_s must be > 0")


@dataclass(frozen=True, slots=True)
class _Token:
    name: str
    """``uav<id>`` or a service name."""
    up: bool
    uav: int | None


TOKEN_GRACE_S = 0.5
"""How long a UAV whose liveliness token vanished may still ack its tick before it is dropped.
A UAV acks the last tick and exits, and its token's loss (another subscription) can overtake
that final ack: dropped at once, the UAVs that finished were reported dropped (3 of 5 in a
run). A killed UAV is dropped this much later, still well inside ``lockstep_timeout_s``."""


@dataclass
class ClockService:
    """The ``swarm clock`` process: a ``TickAuthority`` fed by the bus's acks, frames and tokens."""

    scenario: Scenario
    bus: ZenohBus
    config: ClockServiceConfig
    clock: RealtimeClock = field(default_factory=RealtimeClock)
    inbox: Inbox = field(default_factory=Inbox)
    rejects: RejectCounter = field(default_factory=RejectCounter)
    authority: TickAuthority | None = None
    up: set[str] = field(default_factory=set)
    _event_seq: int = 0
    _vanished: dict[int, float] = field(default_factory=dict)
    """UAVs whose token vanished while they were live, and when (``TOKEN_GRACE_S``)."""

    def __post_init__(self) -> None:
        self._watch = ParentWatch(self.config.watch_pid)

    # ------------------------------------------------------------------ handlers (Zenoh threads)

    def _on_ack(self, key: str, payload: bytes) -> None:
        ack = self.rejects.decode(key, payload, ClockAck)
        if ack is not None:
            self.inbox.put(ack)

    def _on_frame(self, key: str, payload: bytes) -> None:
        frame = self.rejects.decode(key, payload, TxFrame)
        if frame is not None:
            self.inbox.put(frame)

    def _token(self, up: bool) -> LivelinessHandler:
        def handler(key: str) -> None:
            name = keys.token_name(key)
            if name is not None:
                self.inbox.put(_Token(name, up, keys.parse_uav(key)))

        return handler

    # ------------------------------------------------------------------ main

    def run(self) -> int:
        """Wait for the swarm, serve every tick, drop the silent; the exit code (0: all served)."""
        run = self.config.run
        self.bus.subscribe(keys.all_clock_acks(run), self._on_ack)
        self.bus.subscribe(keys.all_tx_odom(run), self._on_frame)
        self.bus.subscribe_alive(keys.all_alive(run), self._token(True), self._token(False))
        self.bus.subscribe_alive(keys.all_service_alive(run), self._token(True), self._token(False))
        self.bus.declare_alive(keys.service_alive(run, SERVICE))
        freeze_heap()
        try:
            live = self._wait_start()
            self._serve(live)
        except Stopped as stop:
            _log.info("clock stopping: %s", stop)
            return stop.code
        return EXIT_OK

    def _wait_start(self) -> tuple[int, ...]:
        want_uavs = {keys.uav_chunk(u): u for u in self.scenario.uav_ids}
        want = set(want_uavs) | set(self.config.await_services)
        deadline = self.clock.elapsed() + self.config.start_timeout_s
        while not want <= self.up:
            left = deadline - self.clock.elapsed()
            if left <= 0:
                _log.warning("clock: starting without %s", ", ".join(sorted(want - self.up)))
                break
            self._take(self.inbox.get(min(0.25, left)))
        live = tuple(u for name, u in want_uavs.items() if name in self.up)
        if not live:
            raise Stopped(EXIT_ORPHANED, f"no UAV came up in {self.config.start_timeout_s:g} s")
        return live

    def _serve(self, live: tuple[int, ...]) -> None:
        authority = TickAuthority(
            live,
            self.scenario.loops,
            self.scenario.swarm.loop_period_s,
            self.config.lockstep_timeout_s,
        )
        self.authority = authority
        self._publish(authority.start(self.clock.elapsed()).publish)
        while not authority.done:
            self._take(self.inbox.get(0.02))
            now = self.clock.elapsed()
            step = authority.poll(now)
            self._report_dead(step.dead)
            self._publish(step.publish)
            for uid, since in list(self._vanished.items()):
                if now - since >= TOKEN_GRACE_S and not authority.done:
                    del self._vanished[uid]
                    step = authority.drop(uid, now)
                    self._report_dead(step.dead, "liveliness token gone")
                    self._publish(step.publish)

    def _take(self, item: object) -> None:
        """Handle one inbox item (``None``: nothing came; check the parent)."""
        authority = self.authority
        now = self.clock.elapsed()
        if item is None:
            if self._watch.gone():
                raise Stopped(EXIT_ORPHANED, "parent gone")
        elif isinstance(item, Stop):
            raise Stopped(EXIT_OK, f"signal {item.reason}")
        elif isinstance(item, _Token):
            if item.up:
                self.up.add(item.name)
                if item.uav is not None:
                    self._vanished.pop(item.uav, None)
                return
            self.up.discard(item.name)
            if authority is not None and item.uav is not None:
                self._vanished.setdefault(item.uav, now)  # dropped after TOKEN_GRACE_S
        elif authority is None:
            return  # acks and frames before the start belong to nobody's tick
        elif isinstance(item, ClockAck):
            self._publish(authority.on_ack(item.uav_id, item.tick, now).publish)
        elif isinstance(item, TxFrame):
            authority.on_frame(item.uav_id, item.stamp)

    def _publish(self, ticks: list[ClockTick]) -> None:
        for tick in ticks:
            self.bus.put(keys.clock(self.config.run), codec.encode(tick))

    def _report_dead(self, dead: list[int], why: str | None = None) -> None:
        authority = self.authority
        tick = authority.tick if authority is not None else -1
        for uid in dead:
            detail = why or f"silent for {self.config.lockstep_timeout_s:g} s on tick {tick}"
            _log.warning("clock: UAV %d dropped: %s", uid, detail)
            t = max(0.0, tick * self.scenario.swarm.loop_period_s)
            text = f"{detail}; dropped"[: validate.MAX_DETAIL_LEN]
            event = RunEvent(self._event_seq, t, "dropped", uid, text)
            self._event_seq += 1
            self.bus.put(keys.events(self.config.run), codec.encode(event))

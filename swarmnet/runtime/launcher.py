"""``swarm run``: start router, radio, recorder and one process per UAV; supervise; shut down.

Order of business (``docs/runtime.md`` has the full story):

1. pick a free loopback port; spawn ``swarm router``, ``swarm radio``, ``swarm record`` (with
   ``--out``) and ``swarm uav --id K`` for every UAV, each ``python -m cli`` in its own
   session. Only then open the launcher's own Zenoh session (never fork after one is open).
2. wait (bounded) for every liveliness token: UAVs, radio, recorder.
3. realtime: the radio publishes the start tick (the epoch) once everyone is up; the launcher
   only listens. lockstep: the launcher is the clock authority (``TickAuthority``): it issues
   tick k, collects acks, drops a UAV silent past ``lockstep_timeout_s`` (and SIGKILLs it: a
   frozen process has no role left), and re-issues the tick so the radio stops waiting.
4. supervise: a UAV whose process exits early or whose token vanishes is *lost*: reported on
   stderr and as a ``RunEvent`` (recorded in ``run.mcap``), and the run goes on without it.
   A dead radio, recorder or router is started again (``swarmnet.runtime.supervisor``); the
   scenario's ``[[faults]]`` and live ``swarm fault`` requests are applied
   (``swarmnet.runtime.faults``). While the router is down every token vanishes: that is
   not a loss of every UAV, so token losses count only once the router has been back a while.
5. end when the scenario's duration is flown (or on SIGINT/SIGTERM), stop every child with
   bounded waits (SIGTERM, then SIGKILL), and write ``metrics.json`` (``swarm sim``'s keys,
   plus ``timing`` and ``clock``) and ``runtime.json`` (pids, exit codes, events, CPU time).
"""

from __future__ import annotations

import json
import logging
import os
import resource
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from swarmnet.errors import TransportError
from swarmnet.record import SIM_EPOCH_NS
from swarmnet.runtime.assemble import TrajectoryAssembler, run_metrics
from swarmnet.runtime.backfill import TruthArchive, write_fill
from swarmnet.runtime.children import Child, describe_exit, spawn, stop_all, wait_all
from swarmnet.runtime.clock import RealtimeClock, TickAuthority
from swarmnet.runtime.credentials import RunSecurity
from swarmnet.runtime.fault_ctl import decode_request, fault_ctl_key, source_tag
from swarmnet.runtime.faults import SERVICE_CHILD, FaultInjector
from swarmnet.runtime.lost_link import DEAF
from swarmnet.runtime.proc import Inbox, Stop, install_stop_signals
from swarmnet.runtime.supervisor import ServiceSupervisor
from swarmnet.runtime.verdict import (
    coverage,
    data_gaps,
    exit_code,
    fault_windows,
    infrastructure_failures,
)
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.messages import (
    ClockAck,
    ClockTick,
    RadioStats,
    RunEvent,
    TruthState,
    TxFrame,
    UavStats,
)
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

_log = logging.getLogger(__name__)

ClockMode = Literal["realtime", "lockstep"]
_SETTLE_S = 0.5
ROUTER_RECONNECT_S = 8.0
"""After a router restart, token losses are not UAV losses for this long: clients need
~3.5-4 s to reconnect and re-declare their tokens (DESIGN §8), twice that on a loaded host."""
STARTUP_TIMEOUT_S = 20.0
STARTUP_TIMEOUT_PER_UAV_S = 0.3
"""How long the launcher waits for every process to come up: 20 s + 0.3 s per UAV."""
END_GRACE_S = 5.0
"""Realtime: how long past the scenario's end to wait for the UAVs' final reports."""
ROUTER_START_TIMEOUT_S = 60.0
"""How long the launcher waits for the router it started to listen."""


@dataclass(frozen=True)
class LaunchOptions:
    scenario_args: tuple[str, ...]
    """``SCENARIO [--seed N ...]``: handed unchanged to every child, so all load one scenario."""
    clock: ClockMode = "realtime"
    out: Path | None = None
    headless: bool = True
    run_id: str | None = None
    lockstep_timeout_s: float = 2.0
    """Lockstep: a UAV silent this long on one tick is declared dead."""
    radio_rate_hz: float = 100.0
    secure: bool = True
    """Per-process credentials and router access control (``docs/security.md``); False is
    ``swarm run --insecure``."""
    foxglove: str | None = None
    """``HOST:PORT`` of the live Foxglove view, served by the recorder process."""


@dataclass
class LaunchResult:
    code: int
    metrics: dict[str, Any] | None
    runtime: dict[str, Any]
    interrupted: bool = False


@dataclass
class _UavState:
    child: Child
    token: bool = False
    gone_at: float | None = None
    final: UavStats | None = None
    stats: UavStats | None = None
    lost: bool = False
    done: bool = False
    """It flew the last loop and sent its final report."""
    exited_at: float | None = None


@dataclass(frozen=True, slots=True)
class _Token:
    name: str
    up: bool


@dataclass
class Launcher:
    scenario: Scenario
    options: LaunchOptions
    clock: RealtimeClock = field(default_factory=RealtimeClock)
    inbox: Inbox = field(default_factory=Inbox)
    rejects: RejectCounter = field(default_factory=RejectCounter)
    events: list[dict[str, Any]] = field(default_factory=list)
    children: list[Child] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.run_id = keys.check_run(self.options.run_id or _default_run_id(self.scenario))
        self.assembled = TrajectoryAssembler(self.scenario)
        self.uavs: dict[int, _UavState] = {}
        self.services: dict[str, Child] = {}
        self.tokens: set[str] = set()
        self.radio_stats: RadioStats | None = None
        self.epoch: float | None = None
        self._event_seq = 0
        self._bus: ZenohBus | None = None
        self._authority: TickAuthority | None = None
        self._reported_services: set[str] = set()
        self._started_at = self.clock.elapsed()
        self.endpoint: str | None = None
        self.security = RunSecurity(None)
        self.aborted: str | None = None
        self._flying = False
        self._router_back_at: float | None = None
        self._awaiting: dict[str, str] = {}
        """Token name -> fault target: a restarted service is back once its token is."""
        self._radio_past: dict[str, int] = {}
        self.archive = TruthArchive()
        self.supervisor = ServiceSupervisor(
            self.scenario.supervision, self._respawn, lambda k, d: self._event(k, None, d)
        )
        self.injector = FaultInjector(
            self.scenario.faults, self, lambda k, d: self._event(k, None, d)
        )

    # ------------------------------------------------------------------ entry point

    def run(self) -> LaunchResult:
        install_stop_signals(self.inbox)
        interrupted = False
        try:
            self.security = RunSecurity.create(
                self.run_id, self.scenario.uav_ids, secure=self.options.secure
            )
            self._spawn_router()
            self._bus = self._connect()
            if self._bus is None:
                interrupted = True
            else:
                # Subscribed before anyone else starts: no token or stats can be missed.
                self._subscribe(self._bus)
                print(
                    f"[run] {self.run_id} on {self.endpoint} (swarm fault --connect "
                    f"{self.endpoint} --run {self.run_id} ACTION TARGET)",
                    file=sys.stderr,
                    flush=True,
                )
                self._spawn_processes()
                interrupted = not self._fly(self._bus)
            self._shutdown(fast=interrupted or self.aborted is not None)
        except BaseException:
            self._shutdown(fast=True)
            raise
        finally:
            if self._bus is not None:
                self._bus.close()
            self.security.remove()
        self._drain(0.0)
        runtime = self._runtime_report()
        runtime["backfill"] = self._backfill()
        metrics = None
        flown = self.assembled.loops_done()
        short = interrupted or self.aborted is not None
        if not short or flown:
            # Interrupted or aborted: the metrics of what was flown, so nothing is lost.
            metrics = run_metrics(
                self.scenario,
                self.assembled,
                clock=self.options.clock,
                radio=self.radio_stats,
                uav_stats=self._latest_stats(),
                loops=flown if short else None,
            )
            # Whether the truth behind the verdict is guaranteed to come from its UAV.
            metrics["security"] = {
                **self.security.report(),
                "truth_conflicts": self.assembled.conflicts,
            }
            if not interrupted:
                metrics.pop("interrupted", None)  # aborted: ``aborted`` says why it is short
        failures = self._verdict(metrics, flown if short else self.scenario.loops)
        runtime["infrastructure"] = failures
        code = exit_code(interrupted=interrupted, metrics=metrics, failures=failures)
        if self.options.out is not None:
            self.options.out.mkdir(parents=True, exist_ok=True)
            if metrics is not None:
                (self.options.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
            (self.options.out / "runtime.json").write_text(json.dumps(runtime, indent=2) + "\n")
        return LaunchResult(code, metrics, runtime, interrupted)

    def _backfill(self) -> dict[str, Any] | None:
        """After a recorder death: write what no segment holds into one more (``backfill``)."""
        # A router outage swallows truth too (the UAVs publish it again when they hear the
        # radio again, but the recorder may have written those loops by then).
        died = any(
            c.name in ("record", "router") and c.poll() not in (None, 0) for c in self.children
        )
        restarted = any(
            c.name in ("record", "router") and c is not self.services.get(c.name)
            for c in self.children
        )
        if self.options.out is None or not (died or restarted):
            return None
        if self.options.clock == "lockstep" or self.epoch is None:
            epoch_ns, base = SIM_EPOCH_NS, "lockstep"
        else:
            epoch_ns, base = round(self.epoch * 1e9), "realtime"
        path, samples = write_fill(
            self.options.out, self.scenario, self.archive, epoch_ns=epoch_ns, time_base=base
        )
        if path is not None:
            print(f"[backfill] run: {samples} sample(s) into {path.name}", file=sys.stderr)
        return {"segment": path.name if path else None, "samples": samples}

    def _verdict(self, metrics: dict[str, Any] | None, loops: int) -> list[str]:
        """Add ``faults``, ``coverage``, ``aborted`` to ``metrics``; the infrastructure failures."""
        seen = self.assembled.seen[:loops]
        lost = [self.assembled.column[u] for u, st in self.uavs.items() if st.lost]
        dead = sorted(self.supervisor.given_up)
        frozen = [
            (self.assembled.column[uid], r.t_s, r.duration_s)
            for r in self.injector.records
            if r.action == "stop" and (uid := _uav_of(r.target)) in self.assembled.column
        ]
        excused = fault_windows(seen.shape, self.scenario.swarm.loop_period_s, frozen)
        failures = infrastructure_failures(
            aborted=self.aborted, gaps=data_gaps(seen, lost, excused), dead_services=dead
        )
        if metrics is not None:
            metrics["coverage"] = round(coverage(seen), 6)
            metrics["aborted"] = self.aborted
            metrics["faults"] = [r.as_json() for r in self.injector.records]
            metrics["infrastructure"] = failures
            if self._radio_past and isinstance(metrics.get("radio"), dict):
                for k, v in self._radio_past.items():
                    metrics["radio"][k] = metrics["radio"].get(k, 0) + v
        return failures

    def _fly(self, bus: ZenohBus) -> bool:
        """Start-up, then supervise the run to its end; False if interrupted."""
        with self._display(bus):
            if not self._startup():
                return False
            self._flying = True
            return self._lockstep(bus) if self.options.clock == "lockstep" else self._realtime()

    # ------------------------------------------------------------------ spawning

    def _log_dir(self) -> Path | None:
        return self.options.out / "logs" if self.options.out is not None else None

    def _spawn_router(self) -> None:
        self.endpoint = loopback_endpoint(free_tcp_port())
        self._start_service("router")

    def _service_args(self, name: str, *, restart: bool = False) -> list[str]:
        """The command line of service ``name``; a restarted radio keeps the run's epoch."""
        assert self.endpoint is not None
        opts = self.options
        watch = ["--watch-pid", str(os.getpid())]
        if name == "router":
            return ["router", "--listen", self.endpoint, *watch, *self.security.router_args()]
        link = ["--connect", self.endpoint, "--run", self.run_id, *watch]
        scen = list(opts.scenario_args)
        if name == "record":
            args = ["record", *scen, *link, *self.security.child_args("recorder")]
            args += ["--clock", opts.clock]
            args += [] if opts.out is None else ["--out", str(opts.out)]
            return args + ([] if opts.foxglove is None else ["--foxglove", opts.foxglove])
        args = ["radio", *scen, *link, *self.security.child_args("radio"), "--clock", opts.clock]
        args += ["--rate", f"{opts.radio_rate_hz:g}"]
        if restart and self.epoch is not None:
            args += ["--epoch", repr(self.epoch)]
        elif opts.out is not None or opts.foxglove is not None:
            args += ["--await-service", "record"]
        return args

    def _start_service(self, name: str, *, restart: bool = False) -> Child:
        # A restarted service logs to a file of its own: the dead one's log says why it died.
        n = sum(1 for c in self.children if c.name == name)
        log_name = f"{name}.{n}" if restart else name
        child = spawn(
            name,
            self._service_args(name, restart=restart),
            log_dir=self._log_dir(),
            log_name=log_name,
        )
        self.children.append(child)
        self.services[name] = child
        return child

    def _respawn(self, name: str) -> Child:
        """The supervisor's hook: start ``name`` again and wait for its token."""
        if name == "radio" and self.radio_stats is not None:
            # Counters restart at 0 in the new radio: keep the old one's.
            for k, v in self.radio_stats.counters:
                self._radio_past[k] = self._radio_past.get(k, 0) + v
            self.radio_stats = None
        child = self._start_service(name, restart=True)
        target = {v: k for k, v in SERVICE_CHILD.items()}[name]
        if name == "router":
            self._router_back_at = self.clock.elapsed()
            self._awaiting["radio"] = target
        else:
            self._awaiting[name] = target
        return child

    # ------------------------------------------------------------------ fault targets

    def pid_of(self, target: str) -> int | None:
        """``Targets``: the running process of a fault target."""
        uid = _uav_of(target)
        if uid is not None:
            st = self.uavs.get(uid)
            child = st.child if st is not None else None
        else:
            child = self.services.get(SERVICE_CHILD.get(target, ""))
        return child.pid if child is not None and child.running else None

    def restart(self, target: str) -> bool:
        """``Targets``: SIGTERM service ``target``; the supervisor starts it again at once."""
        name = SERVICE_CHILD.get(target)
        child = self.services.get(name or "")
        if name is None or child is None or not child.running:
            return False
        self.supervisor.request_restart(name)
        child.signal(signal.SIGTERM)
        return True

    def _sim_now(self) -> float | None:
        """The run's simulated time now (``None`` before the start)."""
        if self.options.clock == "lockstep":
            authority = self._authority
            return authority.tick * self.scenario.swarm.loop_period_s if authority else None
        return None if self.epoch is None else self.clock.wall() - self.epoch

    def _connect(self) -> ZenohBus | None:
        """The launcher's own session, once the router listens; ``None`` if interrupted.

        Everything else starts only then: 50 processes importing at once on 2 cores can keep a
        router from listening for over 10 s, longer than a client waits to connect.
        """
        assert self.endpoint is not None
        router = self.services["router"]
        deadline = self.clock.elapsed() + ROUTER_START_TIMEOUT_S
        while True:
            try:
                return ZenohBus(
                    mode="client",
                    connect=[self.endpoint],
                    congestion="block",
                    open_timeout_s=0.5,
                    extra=self.security.client_config("clock"),
                )
            except TransportError:
                if router.poll() is not None:
                    raise TransportError(
                        f"router process ended during start-up ({describe_exit(router.poll())});"
                        " see its log"
                    ) from None
                if self.clock.elapsed() > deadline:
                    raise
            if isinstance(self.inbox.get(0.0), Stop):
                return None

    def _spawn_processes(self) -> None:
        assert self.endpoint is not None
        endpoint = self.endpoint
        opts = self.options
        log_dir = self._log_dir()
        link = ["--connect", endpoint, "--run", self.run_id, "--watch-pid", str(os.getpid())]
        clock = ["--clock", opts.clock]
        scen = list(opts.scenario_args)
        self._start_service("radio")
        if opts.out is not None or opts.foxglove is not None:
            self._start_service("record")
        for uid in self.scenario.uav_ids:
            child = spawn(
                f"uav{uid}",
                [
                    "uav",
                    *scen,
                    "--id",
                    str(uid),
                    *link,
                    *self.security.child_args(f"uav{uid}"),
                    *clock,
                ],
                uav_id=uid,
                log_dir=log_dir,
            )
            self.children.append(child)
            self.uavs[uid] = _UavState(child)

    # ------------------------------------------------------------------ handlers (Zenoh threads)

    def _subscribe(self, bus: ZenohBus) -> None:
        run = self.run_id
        rj = self.rejects

        def put_decoded(kind: type[Any]) -> Any:
            def handler(key: str, payload: bytes) -> None:
                msg = rj.decode(key, payload, kind)
                if msg is not None:
                    self.inbox.put(msg)

            return handler

        bus.subscribe(keys.all_truth(run), put_decoded(TruthState))
        bus.subscribe(keys.all_uav_stats(run), put_decoded(UavStats))
        bus.subscribe(keys.radio_stats(run), put_decoded(RadioStats))
        bus.subscribe(keys.clock(run), put_decoded(ClockTick))
        if self.options.clock == "lockstep":
            bus.subscribe(keys.all_clock_acks(run), put_decoded(ClockAck))
            # Frames too: they tell a UAV frozen before its broadcast from those waiting.
            bus.subscribe(keys.all_tx_odom(run), put_decoded(TxFrame))

        def token(up: bool) -> Any:
            def handler(key: str) -> None:
                name = keys.token_name(key)
                if name is not None:
                    self.inbox.put(_Token(name, up))

            return handler

        bus.subscribe_alive(keys.all_alive(run), token(True), token(False))
        bus.subscribe_alive(keys.all_service_alive(run), token(True), token(False))
        bus.subscribe(fault_ctl_key(run), put_decoded(RunEvent))

    # ------------------------------------------------------------------ phases

    def _startup(self) -> bool:
        """Wait for every token; False if interrupted. Missing UAVs are reported lost."""
        want = {keys.uav_chunk(u) for u in self.uavs} | {"radio"}
        if "record" in self.services:
            want.add("record")
        timeout = STARTUP_TIMEOUT_S + STARTUP_TIMEOUT_PER_UAV_S * len(self.uavs)
        deadline = self.clock.elapsed() + timeout
        while not want <= self.tokens:
            if self.clock.elapsed() > deadline:
                break
            if not self._step(0.05):
                return False
            for name, child in self.services.items():
                if child.poll() is not None:
                    raise TransportError(
                        f"{name} process ended during start-up ({describe_exit(child.poll())});"
                        f" see its log"
                    )
        for uid, st in self.uavs.items():
            if keys.uav_chunk(uid) not in self.tokens:
                self._lose(
                    uid, f"did not come up in {timeout:g} s ({describe_exit(st.child.poll())})"
                )
        missing = sorted(
            n for n in ("radio", "record") if n in self.services and n not in self.tokens
        )
        if missing:
            raise TransportError(f"{', '.join(missing)} did not come up in {timeout:g} s")
        return True

    def _realtime(self) -> bool:
        """Supervise until every UAV is done or lost, or the scenario is long over."""
        deadline: float | None = None
        start_limit = self.clock.elapsed() + 10.0
        while True:
            if not self._step(0.05):
                return False
            if self.epoch is not None and deadline is None:
                # Epoch in Unix time -> a deadline on our monotonic clock.
                until_end = self.epoch - self.clock.wall() + self.scenario.duration_s
                deadline = self.clock.elapsed() + until_end + END_GRACE_S
            if deadline is None and self.clock.elapsed() > start_limit:
                raise TransportError("the radio never sent the start tick")
            if self.aborted is not None or all(st.done or st.lost for st in self.uavs.values()):
                return True
            if deadline is not None and self.clock.elapsed() > deadline:
                late = [u for u, st in self.uavs.items() if not (st.done or st.lost)]
                _log.warning("UAVs %s did not finish in time", late)
                return True

    def _lockstep(self, bus: ZenohBus) -> bool:
        """Be the clock authority until the last tick is acknowledged."""
        live = tuple(u for u, st in self.uavs.items() if not st.lost)
        authority = TickAuthority(
            live,
            self.scenario.loops,
            self.scenario.swarm.loop_period_s,
            self.options.lockstep_timeout_s,
        )
        self._authority = authority
        self._publish_ticks(bus, authority.start(self.clock.elapsed()).publish)
        while not authority.done:
            if not self._step(0.02):
                return False
            if self.aborted is not None:
                return True
            now = self.clock.elapsed()
            step = authority.poll(now)
            for uid in step.dead:
                self._drop(uid, now)
            self._publish_ticks(bus, step.publish)
        # The UAVs end by themselves after the last tick; wait for their final reports.
        limit = self.clock.elapsed() + 3.0
        while self.clock.elapsed() < limit:
            if all(st.done or st.lost for st in self.uavs.values()):
                break
            if not self._step(0.05):
                return False
        return True

    def _publish_ticks(self, bus: ZenohBus, ticks: list[ClockTick]) -> None:
        for tick in ticks:
            bus.put(keys.clock(self.run_id), codec.encode(tick))

    def _drop(self, uid: int, now: float) -> None:
        """The authority declared ``uid`` dead: report it and end its process for good."""
        st = self.uavs[uid]
        timeout = self.options.lockstep_timeout_s
        tick = self._authority.tick if self._authority else -1
        self._lose(uid, f"silent for {timeout:g} s on tick {tick}; dropped", "dropped")
        st.child.signal(signal.SIGKILL)

    # ------------------------------------------------------------------ the supervision step

    def _step(self, wait_s: float) -> bool:
        """Handle what arrived within ``wait_s``, check the children; False on a stop signal."""
        item = self.inbox.get(wait_s)
        while item is not None:
            if isinstance(item, Stop):
                _log.info("launcher: %s, stopping the run", item.reason)
                return False
            self._handle(item)
            item = self.inbox.get(0)
        self._check_children()
        self._supervise()
        return True

    def _handle(self, item: object) -> None:
        if isinstance(item, TruthState):
            prev = self.assembled.latest.get(item.uav_id)
            if (
                prev is not None
                and item.seq > prev.seq
                and (item.health == DEAF) != (prev.health == DEAF)
            ):
                if item.health == DEAF:
                    how = self.scenario.lost_link
                    detail = f"no radio batch for {how.timeout_s:g} s: deaf, {how.action}"
                    self._event("deaf", item.uav_id, detail, item.stamp)
                else:
                    self._event("resumed", item.uav_id, "hears the radio again", item.stamp)
            self.assembled.add(item)
            self.archive.add(item)
        elif isinstance(item, UavStats):
            st = self.uavs.get(item.uav_id)
            if st is not None:
                st.stats = item
                if item.final:
                    st.final = item
        elif isinstance(item, RadioStats):
            if self.radio_stats is None or item.seq >= self.radio_stats.seq:
                self.radio_stats = item
        elif isinstance(item, ClockAck):
            authority = self._authority
            if authority is not None and self._bus is not None:
                step = authority.on_ack(item.uav_id, item.tick, self.clock.elapsed())
                self._publish_ticks(self._bus, step.publish)
        elif isinstance(item, TxFrame):
            if self._authority is not None:
                self._authority.on_frame(item.uav_id, item.stamp)
        elif isinstance(item, ClockTick):
            if item.epoch is not None and self.epoch is None:
                self.epoch = item.epoch
        elif isinstance(item, _Token):
            self._on_token(item)
        elif isinstance(item, RunEvent):
            self._on_fault_request(item)

    def _on_fault_request(self, request: RunEvent) -> None:
        """A live ``swarm fault``: applied now, answered with a ``fault`` event."""
        tag = source_tag(request.seq)
        try:
            spec = decode_request(request)
        except ValueError as e:
            self._event("fault", None, f"refused ({tag}): {e}")
            return
        now = self._sim_now()
        if now is None or not self._flying:
            self._event("fault", None, f"refused ({tag}): the run is not flying")
            return
        uid = _uav_of(spec.target)
        if uid is not None and uid not in self.uavs:
            self._event("fault", None, f"refused ({tag}): no UAV {uid} in this run")
            return
        self.injector.apply(spec, max(0.0, now), tag)

    def _on_token(self, token: _Token) -> None:
        if token.up:
            self.tokens.add(token.name)
            target = self._awaiting.pop(token.name, None)
            if target is not None:
                self.injector.target_recovered(target)
                self._event("recovered", None, f"{target} is back")
        else:
            self.tokens.discard(token.name)
        uid = _uav_of(token.name)
        if uid is None or uid not in self.uavs:
            return
        st = self.uavs[uid]
        if token.up:
            st.token, st.gone_at = True, None
        else:
            st.gone_at = self.clock.elapsed()
            authority = self._authority
            if authority is not None and st.final is None and self._bus is not None:
                step = authority.drop(uid, self.clock.elapsed())
                self._publish_ticks(self._bus, step.publish)

    def _check_children(self) -> None:
        # Messages, tokens and exit codes travel different paths and race each other (a
        # finished UAV's token may vanish, or its process be reaped, before its last truth
        # and report arrive), so a quiet end gets ``_SETTLE_S`` before it counts as a loss.
        now = self.clock.elapsed()
        last = self.scenario.loops - 1
        for uid, st in self.uavs.items():
            if st.lost or st.done:
                continue
            latest = self.assembled.latest.get(uid)
            if st.final is not None and latest is not None and latest.seq >= last:
                st.done = True
                continue
            code = st.child.poll()
            if code is not None:
                st.exited_at = st.exited_at if st.exited_at is not None else now
                if code != 0:
                    self._lose(uid, f"process {describe_exit(code)}")
                elif now - st.exited_at > _SETTLE_S:
                    self._lose(uid, "process ended before the last loop (exit 0)")
            elif st.gone_at is not None and now - st.gone_at > _SETTLE_S and self._router_up(now):
                self._lose(uid, "liveliness token gone")
        if self._flying:
            return  # the supervisor watches the services
        for name, child in self.services.items():
            if child.poll() not in (None, 0) and name not in self._reported_services:
                self._reported_services.add(name)
                self._event("exited", None, f"{name} {describe_exit(child.poll())}")

    def _router_up(self, now: float) -> bool:
        """Token losses mean UAV losses: the router runs and has been back long enough."""
        router = self.services.get("router")
        if router is None or not router.running or self.supervisor.down("router"):
            return False
        back = self._router_back_at
        return back is None or now - back > ROUTER_RECONNECT_S

    def _supervise(self) -> None:
        """Restart dead services, fire due faults; abort when the run cannot go on."""
        if not self._flying:
            return
        t = self._sim_now()
        if t is not None and t >= self.scenario.duration_s:
            # The radio and the recorder end by themselves at the end of the run.
            self._flying = False
            return
        self.injector.poll(t if t is not None else -1.0)
        if self.options.clock == "lockstep":
            # A lockstep run cannot replace its radio or router mid-tick: such a death ends it.
            for name in ("radio", "router"):
                child = self.services.get(name)
                if child is not None and child.poll() not in (None, 0) and self.aborted is None:
                    self._abort(f"{name} {describe_exit(child.poll())} (lockstep: not restarted)")
                    self.supervisor.given_up.add(name)
        watched = {
            n: c
            for n, c in self.services.items()
            if n == "record" or self.options.clock == "realtime"
        }
        before = set(self.supervisor.given_up)
        self.supervisor.poll(watched, self.clock.elapsed())
        self.services.update(watched)
        for name in sorted(self.supervisor.given_up - before):
            target = {v: k for k, v in SERVICE_CHILD.items()}[name]
            self.injector.target_lost(target, "died and stayed dead")
            if name == "router" and self.aborted is None:
                self._abort("the router died and was not restarted")

    def _abort(self, why: str) -> None:
        self.aborted = why
        self.injector.run_aborted(why)
        self._event("aborted", None, why)

    def _lose(self, uid: int, why: str, kind: str = "lost") -> None:
        st = self.uavs[uid]
        if st.lost:
            return
        st.lost = True
        self._event(kind, uid, why)
        authority = self._authority
        if authority is not None and self._bus is not None and kind == "lost":
            step = authority.drop(uid, self.clock.elapsed())
            self._publish_ticks(self._bus, step.publish)

    def _event(self, kind: str, uid: int | None, detail: str, t: float | None = None) -> None:
        if t is None:
            # Realtime: the shared clock, which runs on while no truth arrives (a dead router).
            now = self._sim_now() if self.options.clock == "realtime" else None
            t = self._sim_time() if now is None else min(max(0.0, now), self.scenario.duration_s)
        self.events.append({"t": t, "kind": kind, "uav_id": uid, "detail": detail})
        who = f"UAV {uid}" if uid is not None else "run"
        print(f"[{kind}] {who}: {detail} (t={t:.1f} s)", file=sys.stderr, flush=True)
        if self._bus is not None:
            msg = RunEvent(self._event_seq, t, kind, uid, detail[: validate.MAX_DETAIL_LEN])
            self._event_seq += 1
            self._bus.put(keys.events(self.run_id), codec.encode(msg))

    def _sim_time(self) -> float:
        done = self.assembled.loops_done()
        return done * self.scenario.swarm.loop_period_s

    # ------------------------------------------------------------------ display

    @contextmanager
    def _display(self, bus: ZenohBus) -> Iterator[None]:
        """The rich dashboard unless headless (``swarmnet.dashboard.live``)."""
        if self.options.headless:
            with nullcontext():
                yield
            return
        from swarmnet.dashboard.live import DashboardLive

        with DashboardLive(bus, self.run_id, self.scenario):
            yield

    # ------------------------------------------------------------------ shutdown

    def _shutdown(self, *, fast: bool) -> None:
        """Every child gone, with bounded waits: ~2.5 s worst case when ``fast``."""
        self._flying = False
        self.injector.close()  # a stopped process must be able to end, hogs end now
        if not self.children:
            return
        router = [c for c in self.children if c.name == "router"]
        others = [c for c in self.children if c.name != "router"]
        if fast:
            stop_all(others, self.clock, term_s=1.5, kill_s=0.5)
            stop_all(router, self.clock, term_s=0.3, kill_s=0.2)
            return
        uavs = [st.child for st in self.uavs.values()]
        # Each UAV ends by itself after its last loop; on 2 loaded cores 50 of them closing
        # their sessions at once took more than 2 s (they ended with -15).
        wait_all(uavs, 2.0 + 0.05 * len(uavs), self.clock)
        stop_all(uavs, self.clock)
        radio = self.services.get("radio")
        if radio is not None:
            if self.options.clock == "realtime":
                radio.signal(signal.SIGTERM)
            wait_all([radio], 2.0, self.clock)
            stop_all([radio], self.clock)
        self._drain(0.2)  # the radio's final stats
        record = self.services.get("record")
        if record is not None:
            wait_all([record], 3.0, self.clock)
            stop_all([record], self.clock)
        stop_all(router, self.clock, term_s=2.0, kill_s=0.5)

    def _drain(self, wait_s: float) -> None:
        item = self.inbox.get(wait_s)
        while item is not None:
            if not isinstance(item, Stop):
                self._handle(item)
            item = self.inbox.get(0)

    # ------------------------------------------------------------------ reports

    def _latest_stats(self) -> list[UavStats]:
        out = []
        for st in self.uavs.values():
            stats = st.final or st.stats
            if stats is not None:
                out.append(stats)
        return out

    def _runtime_report(self) -> dict[str, Any]:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return {
            "run": self.run_id,
            "clock": self.options.clock,
            "endpoint": self.endpoint,
            "wall_s": self.clock.elapsed() - self._started_at,
            "children_cpu_s": usage.ru_utime + usage.ru_stime,
            "processes": {
                c.name: {"pid": c.popen.pid if c.popen else None, "exit": c.poll()}
                for c in self.children
            },
            "restarted": [
                {"name": c.name, "pid": c.popen.pid if c.popen else None, "exit": c.poll()}
                for c in self.children
                if c is not self.services.get(c.name) and c.uav_id is None
            ],
            "restarts": dict(self.supervisor.restarts),
            "uav_pids": {str(s.uav_id): s.pid for s in self._latest_stats()},
            # What each UAV's inbox refused (codec, hold, neighbour checks): 0 in a clean run.
            "uav_rejected": {str(s.uav_id): s.rejected for s in self._latest_stats()},
            "lost": sorted(uid for uid, st in self.uavs.items() if st.lost),
            "missing_samples": self.assembled.missing(),
            "events": self.events,
            "rejected": self.rejects.snapshot(),
            "security": self.security.report(),
        }


def _uav_of(name: str) -> int | None:
    return int(name[3:]) if name.startswith("uav") and name[3:].isdigit() else None


def _default_run_id(scenario: Scenario) -> str:
    safe = "".join(ch if ch.isalnum() or ch in "_.-" else "_" for ch in scenario.name) or "run"
    return f"{safe}-{os.getpid()}"

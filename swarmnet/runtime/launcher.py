"""``swarm run``: start routers, radio, recorder and one process per UAV; supervise; shut down.

Order of business (``docs/runtime.md`` has the full story, ``docs/scale-out.md`` the mesh):

1. pick free loopback ports; spawn ``swarm router`` (R of them as a mesh with ``--routers R``),
   ``swarm radio`` (K shards with ``--radio-shards K``), ``swarm record`` (with ``--out``) and
   ``swarm uav --id K`` for every UAV, each ``python -m cli`` in its own session, each a client
   of its router (``swarmnet.runtime.layout``). Only then open the launcher's own Zenoh session
   (never fork after one is open).
2. wait (bounded) for every liveliness token: UAVs, radio shards, recorder.
3. realtime: the radio (shard 0) publishes the start tick (the epoch) once everyone is up; the
   launcher only listens. lockstep: the launcher is the clock authority (``TickAuthority``): it
   issues tick k, collects acks, drops a UAV silent past ``lockstep_timeout_s`` (and SIGKILLs
   it: a frozen process has no role left), and re-issues the tick so the radio stops waiting.
4. supervise (``launch_watch``): a UAV whose process exits early or whose token vanishes is
   *lost*: reported on stderr and as a ``RunEvent`` (recorded in ``run.mcap``), and the run
   goes on without it. A dead radio shard, recorder or router is started again
   (``swarmnet.runtime.supervisor``); the scenario's ``[[faults]]`` and live ``swarm fault``
   requests are applied (``swarmnet.runtime.faults``). While a router is down its clients'
   tokens vanish: that is not a loss of those UAVs, so token losses count only once every
   router has been back a while.
5. end when the scenario's duration is flown (or on SIGINT/SIGTERM), stop every child with
   bounded waits (``launch_stop``), and write ``metrics.json`` (``swarm sim``'s keys, plus
   ``timing`` and ``clock``) and ``runtime.json`` (``launch_report``).
"""

from __future__ import annotations

import json
import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from swarmnet.errors import TransportError
from swarmnet.runtime.assemble import TrajectoryAssembler, run_metrics
from swarmnet.runtime.backfill import TruthArchive
from swarmnet.runtime.children import Child, describe_exit, spawn
from swarmnet.runtime.clock import RealtimeClock
from swarmnet.runtime.credentials import RunSecurity
from swarmnet.runtime.faults import FaultInjector
from swarmnet.runtime.launch_phases import (
    END_GRACE_S,
    STARTUP_TIMEOUT_PER_UAV_S,
    STARTUP_TIMEOUT_S,
    PhasesPart,
)
from swarmnet.runtime.launch_report import ReportPart
from swarmnet.runtime.launch_state import UavState
from swarmnet.runtime.launch_stop import StopPart
from swarmnet.runtime.launch_watch import ROUTER_RECONNECT_S
from swarmnet.runtime.layout import ClockMode, LaunchOptions, RunLayout, check_layout
from swarmnet.runtime.proc import Inbox, Stop, install_stop_signals
from swarmnet.runtime.radio_totals import RadioTotals
from swarmnet.runtime.supervisor import ServiceSupervisor
from swarmnet.runtime.verdict import exit_code
from swarmnet.scenario import Scenario
from swarmnet.transport import keys
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

__all__ = [
    "END_GRACE_S",
    "ROUTER_RECONNECT_S",
    "ROUTER_START_TIMEOUT_S",
    "STARTUP_TIMEOUT_PER_UAV_S",
    "STARTUP_TIMEOUT_S",
    "ClockMode",
    "LaunchOptions",
    "LaunchResult",
    "Launcher",
]

_log = logging.getLogger(__name__)

ROUTER_START_TIMEOUT_S = 60.0
"""How long the launcher waits for the routers it started to listen."""
UAV_NICE = 10
"""Realtime: the UAV processes run this much nicer than the launcher, routers, radio and
recorder. Each of those serves every UAV, but the kernel shares a saturated CPU per process:
with 96 UAV processes on 2 cores the radio got its 1/100 share, its inbox grew, and 99.8 % of
the 1.07 M odometry deliveries of a 25 s flight reached their UAV more than a second old (the
neighbour timeout: refused as stale), so the swarm flew blind and collided. At nice 10 a UAV
weighs 110 against the services' 1024 (the kernel's table): the services are served first and
an overloaded host shows up as the UAVs' own loop overruns, which they act on. Only where the
kernel does not group processes by session (autogroups, docs/runtime.md "Priorities"): with
them every child is a group of its own and its nice orders nothing against the services."""


@dataclass
class LaunchResult:
    """What a run ended with: its exit code, ``metrics.json`` and ``runtime.json``."""

    code: int
    metrics: dict[str, Any] | None
    runtime: dict[str, Any]
    interrupted: bool = False


@dataclass
class Launcher(PhasesPart, ReportPart, StopPart):
    """``swarm run``: every process of a run, supervised to its end (module docstring)."""

    scenario: Scenario
    options: LaunchOptions
    clock: RealtimeClock = field(default_factory=RealtimeClock)
    inbox: Inbox = field(default_factory=Inbox)
    rejects: RejectCounter = field(default_factory=RejectCounter)
    events: list[dict[str, Any]] = field(default_factory=list)
    children: list[Child] = field(default_factory=list)

    def __post_init__(self) -> None:
        opts = self.options
        check_layout(opts.routers, opts.radio_shards, len(self.scenario.uav_ids))
        self.run_id = keys.check_run(opts.run_id or _default_run_id(self.scenario))
        self.layout = None
        self.assembled = TrajectoryAssembler(self.scenario)
        self.uavs = {}
        self.services = {}
        self.tokens = set()
        self.radio = RadioTotals()
        self.epoch = None
        self._event_seq = 0
        self._bus = None
        self._truths = None
        self._authority = None
        self._reported_services = set()
        self._started_at = self.clock.elapsed()
        self._shutdown_s: float | None = None
        """From the end of the flight to every child gone (``runtime.json`` ``shutdown_s``)."""
        self.endpoint: str | None = None
        """Router 0's endpoint: the launcher's own, and what ``swarm fault`` connects to."""
        self.security = RunSecurity(None)
        self.aborted = None
        self._flying = False
        self._router_back_at = None
        self._awaiting = {}
        self.archive = TruthArchive()
        self.supervisor = ServiceSupervisor(
            self.scenario.supervision, self._respawn, lambda k, d: self._event(k, None, d)
        )
        self.injector = FaultInjector(
            self.scenario.faults, self, lambda k, d: self._event(k, None, d)
        )

    # ------------------------------------------------------------------ entry point

    def run(self) -> LaunchResult:
        """Start, fly, stop and report the run (blocks until every child is gone)."""
        install_stop_signals(self.inbox)
        interrupted = False
        try:
            self.security = RunSecurity.create(
                self.run_id,
                self.scenario.uav_ids,
                secure=self.options.secure,
                routers=self.options.routers,
                radio_shards=self.options.radio_shards,
            )
            self._spawn_routers()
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
            began = self.clock.elapsed()
            self._shutdown(fast=interrupted or self.aborted is not None)
            self._shutdown_s = self.clock.elapsed() - began
        except BaseException:
            self._shutdown(fast=True)
            raise
        finally:
            if self._bus is not None:
                self._take_truths()  # what Zenoh still keeps goes with its session
                self._bus.close()
            self.security.remove()
        self._drain(0.0)
        return self._finish(interrupted)

    def _finish(self, interrupted: bool) -> LaunchResult:
        runtime = self._runtime_report()
        runtime["shutdown_s"] = self._shutdown_s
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
                radio=self.radio.merged(),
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

    def _fly(self, bus: ZenohBus) -> bool:
        """Start-up, then supervise the run to its end; False if interrupted."""
        with self._display(bus):
            if not self._startup():
                return False
            self._flying = True
            return self._lockstep(bus) if self.options.clock == "lockstep" else self._realtime()

    # ------------------------------------------------------------------ spawning

    def _spawn_routers(self) -> None:
        endpoints = tuple(loopback_endpoint(free_tcp_port()) for _ in range(self.options.routers))
        self.layout = RunLayout(
            self.run_id, self.scenario.uav_ids, endpoints, self.options, self.security, os.getpid()
        )
        self.endpoint = endpoints[0]
        for name in self.layout.router_names:
            self._start_service(name)

    def _connect(self) -> ZenohBus | None:
        """The launcher's own session, once router 0 listens; ``None`` if interrupted.

        Everything else starts only then: 50 processes importing at once on 2 cores can keep a
        router from listening for over 10 s, longer than a client waits to connect.
        """
        assert self.endpoint is not None
        routers = [self.services[n] for n in self.router_names if n in self.services]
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
                for router in routers:
                    if router.poll() is not None:
                        raise TransportError(
                            f"{router.name} process ended during start-up "
                            f"({describe_exit(router.poll())}); see its log"
                        ) from None
                if self.clock.elapsed() > deadline:
                    raise
            if isinstance(self.inbox.get(0.0), Stop):
                return None

    def _spawn_processes(self) -> None:
        assert self.layout is not None
        for name in self.layout.radio_names:
            self._start_service(name)
        if self.options.out is not None or self.options.foxglove is not None:
            self._start_service("record")
        log_dir = self._log_dir()
        for uid in self.scenario.uav_ids:
            child = spawn(f"uav{uid}", self.layout.uav_args(uid), uav_id=uid, log_dir=log_dir)
            if self.options.clock == "realtime":
                _nicer(child, UAV_NICE)
            self.children.append(child)
            self.uavs[uid] = UavState(child)

    # ------------------------------------------------------------------ display

    @contextmanager
    def _display(self, bus: ZenohBus) -> Iterator[None]:
        """The rich dashboard unless headless (``swarmnet.dashboard.live``)."""
        if self.options.headless:
            yield
            return
        from swarmnet.dashboard.live import DashboardLive

        with DashboardLive(bus, self.run_id, self.scenario):
            yield


def _nicer(child: Child, by: int) -> None:
    """Lower ``child``'s priority by ``by`` (``UAV_NICE``). Set at once after its start,
    before its interpreter has started any thread: every thread it starts inherits it."""
    assert child.popen is not None
    pid = child.popen.pid
    try:
        os.setpriority(os.PRIO_PROCESS, pid, min(19, os.getpriority(os.PRIO_PROCESS, 0) + by))
    except OSError as e:  # gone already: its exit code will say why
        _log.debug("nice %s (pid %d): %s", child.name, pid, e)


def _default_run_id(scenario: Scenario) -> str:
    safe = "".join(ch if ch.isalnum() or ch in "_.-" else "_" for ch in scenario.name) or "run"
    return f"{safe}-{os.getpid()}"

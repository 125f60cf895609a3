"""The launcher's state, shared by the modules that make up ``swarm run``'s launcher.

``swarmnet.runtime.launcher.Launcher`` is assembled from parts with one job each: the phases
of a run (``launch_phases``), the messages it takes in (``launch_messages``), supervision and
fault targets (``launch_watch``), shutdown and reports (``launch_report``). They share the
attributes declared here, and the few helpers every part needs: events, losses, the run's
simulated time.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

from swarmnet.record.loop_text import event_dict
from swarmnet.runtime.assemble import TrajectoryAssembler
from swarmnet.runtime.backfill import TruthArchive
from swarmnet.runtime.children import Child
from swarmnet.runtime.clock import RealtimeClock, TickAuthority
from swarmnet.runtime.credentials import RunSecurity
from swarmnet.runtime.faults import FaultInjector
from swarmnet.runtime.layout import LaunchOptions, RunLayout
from swarmnet.runtime.proc import Inbox
from swarmnet.runtime.radio_totals import RadioTotals
from swarmnet.runtime.supervisor import ServiceSupervisor
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.base import PolledSubscription
from swarmnet.transport.messages import ClockTick, RunEvent, UavStats
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus


@dataclass
class UavState:
    """What the launcher knows of one UAV process."""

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
class Token:
    """A liveliness token of ``name`` came up or went away (queued from Zenoh's thread)."""

    name: str
    up: bool


def uav_of(name: str) -> int | None:
    """The UAV id of ``uav<K>``, ``None`` for any other name."""
    return int(name[3:]) if name.startswith("uav") and name[3:].isdigit() else None


class LauncherState:
    """What every part of the launcher reads and writes (set up by ``Launcher``)."""

    scenario: Scenario
    options: LaunchOptions
    clock: RealtimeClock
    inbox: Inbox
    rejects: RejectCounter
    events: list[dict[str, Any]]
    children: list[Child]
    run_id: str
    layout: RunLayout | None
    assembled: TrajectoryAssembler
    uavs: dict[int, UavState]
    services: dict[str, Child]
    tokens: set[str]
    radio: RadioTotals
    epoch: float | None
    security: RunSecurity
    _truths: PolledSubscription | None
    """Every UAV's truth messages, kept by Zenoh until ``_take_truths`` (``launch_messages``)."""
    aborted: str | None
    archive: TruthArchive
    supervisor: ServiceSupervisor
    injector: FaultInjector
    _event_seq: int
    _bus: ZenohBus | None
    _authority: TickAuthority | None
    _reported_services: set[str]
    _started_at: float
    _flying: bool
    _router_back_at: float | None
    _awaiting: dict[str, set[str]]
    """Token name -> fault targets: a restarted service is back once its token is (a shard's
    token also tells its router is back: both may wait for it at once)."""

    @property
    def radio_names(self) -> tuple[str, ...]:
        """The radio shards' child names (``radio`` unsharded)."""
        return self.layout.radio_names if self.layout is not None else ("radio",)

    @property
    def router_names(self) -> tuple[str, ...]:
        """The routers' child names (``router`` with one)."""
        return self.layout.router_names if self.layout is not None else ("router",)

    def _sim_now(self) -> float | None:
        """The run's simulated time now (``None`` before the start)."""
        if self.options.clock == "lockstep":
            authority = self._authority
            return authority.tick * self.scenario.swarm.loop_period_s if authority else None
        return None if self.epoch is None else self.clock.wall() - self.epoch

    def _sim_time(self) -> float:
        done = self.assembled.loops_done()
        return done * self.scenario.swarm.loop_period_s

    def _publish_ticks(self, bus: ZenohBus, ticks: list[ClockTick]) -> None:
        for tick in ticks:
            bus.put(keys.clock(self.run_id), codec.encode(tick))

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
        self.events.append(event_dict(t, kind, uid, detail))
        who = f"UAV {uid}" if uid is not None else "run"
        print(f"[{kind}] {who}: {detail} (t={t:.1f} s)", file=sys.stderr, flush=True)
        if self._bus is not None:
            msg = RunEvent(self._event_seq, t, kind, uid, detail[: validate.MAX_DETAIL_LEN])
            self._event_seq += 1
            self._bus.put(keys.events(self.run_id), codec.encode(msg))

"""The phases of a launched run: start-up (every token up), then the realtime watch or the
lockstep clock, each a loop of supervision steps."""

from __future__ import annotations

import logging
import signal

from swarmnet.errors import TransportError
from swarmnet.runtime.children import describe_exit
from swarmnet.runtime.clock import TickAuthority
from swarmnet.runtime.launch_messages import MessagesPart
from swarmnet.runtime.launch_watch import WatchPart
from swarmnet.runtime.proc import Stop
from swarmnet.transport import keys
from swarmnet.transport.zenoh import ZenohBus

_log = logging.getLogger("swarmnet.runtime.launcher")

STARTUP_TIMEOUT_S = 20.0
STARTUP_TIMEOUT_PER_UAV_S = 0.3
"""How long the launcher waits for every process to come up: 20 s + 0.3 s per UAV."""
END_GRACE_S = 5.0
"""Realtime: how long past the scenario's end to wait for the UAVs' final reports."""
LOCKSTEP_END_S = 3.0
"""Lockstep: how long after the last tick to wait for the UAVs' final reports."""


class PhasesPart(MessagesPart, WatchPart):
    """The launcher's phases: start-up, realtime watch, lockstep clock."""

    def _step(self, wait_s: float) -> bool:
        """Handle what arrived within ``wait_s``, check the children; False on a stop signal."""
        item = self.inbox.get(wait_s)
        while item is not None:
            if isinstance(item, Stop):
                _log.info("launcher: %s, stopping the run", item.reason)
                return False
            self._handle(item)
            item = self.inbox.get(0)
        self._take_truths()
        self._check_children()
        self._supervise()
        return True

    def _startup(self) -> bool:
        """Wait for every token; False if interrupted. Missing UAVs are reported lost."""
        services = [*self.radio_names, *(["record"] if "record" in self.services else [])]
        want = {keys.uav_chunk(u) for u in self.uavs} | set(services)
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
        missing = sorted(n for n in services if n not in self.tokens)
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
        limit = self.clock.elapsed() + LOCKSTEP_END_S
        while self.clock.elapsed() < limit:
            if all(st.done or st.lost for st in self.uavs.values()):
                break
            if not self._step(0.05):
                return False
        return True

    def _drop(self, uid: int, now: float) -> None:
        """The authority declared ``uid`` dead: report it and end its process for good."""
        st = self.uavs[uid]
        timeout = self.options.lockstep_timeout_s
        tick = self._authority.tick if self._authority else -1
        self._lose(uid, f"silent for {timeout:g} s on tick {tick}; dropped", "dropped")
        st.child.signal(signal.SIGKILL)

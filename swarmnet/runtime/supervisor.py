"""Supervision of a run's infrastructure: a dead radio, recorder or router is started again.

Bounded retries with a doubling backoff (``SupervisionParams``): restart n waits
``backoff_s * 2**(n-1)``; after ``max_restarts`` the service stays dead, and the verdict says
so (exit 3). A deliberate ``restart`` (a fault) skips the backoff and is not counted. Every
death, restart and give-up is reported through ``on_event`` (kind, detail), which the launcher
turns into ``RunEvent``s (recorded in ``run.mcap``, shown in the dashboard's event log).

UAVs are not supervised here: a UAV that dies stays dead, it is a lost UAV.

How each service comes back (``docs/runtime.md``, "Failure handling"):

router
    a new router on the *same* endpoint; the Zenoh clients (UAVs, radio, recorder, launcher)
    reconnect by themselves and re-declare their subscribers, publishers and liveliness tokens
    (DESIGN §8: ~3.5-4 s after the new router listens).
radio
    a new radio handed the run's epoch (``--epoch``), so it ticks on the same timeline at once
    instead of starting a new run.
recorder
    a new recorder writing the next segment of the same run folder (``run-1.mcap``, ...).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from swarmnet.faults import SupervisionParams
from swarmnet.runtime.children import Child, describe_exit


@dataclass
class ServiceSupervisor:
    """Restarts dead services with bounded retries and a doubling backoff."""

    params: SupervisionParams
    respawn: Callable[[str], Child]
    """Start service ``name`` again (the launcher knows its arguments)."""
    on_event: Callable[[str, str], None]
    restarts: dict[str, int] = field(default_factory=dict)
    given_up: set[str] = field(default_factory=set)
    ended: set[str] = field(default_factory=set)
    """Services that exited 0 by themselves: done, not dead."""
    _due: dict[str, float] = field(default_factory=dict)
    _requested: set[str] = field(default_factory=set)

    def request_restart(self, name: str) -> None:
        """The next death of ``name`` is deliberate: restart it at once, uncounted."""
        self._requested.add(name)

    def down(self, name: str) -> bool:
        """``name`` died and its restart is pending."""
        return name in self._due

    def poll(self, services: dict[str, Child], now: float) -> list[str]:
        """Notice deaths, start due restarts (into ``services``); the names restarted now."""
        for name, child in services.items():
            done = name in self._due or name in self.given_up or name in self.ended
            if done or child.poll() is None:
                continue
            how = describe_exit(child.poll())
            if child.poll() == 0 and name not in self._requested:
                # Its job is done (a lockstep radio after the last tick, a recorder after
                # the last loop): an exit 0 is not a death.
                self.ended.add(name)
                continue
            if name in self._requested:
                self._requested.discard(name)
                self._due[name] = now
                self.on_event("exited", f"{name} {how} (restart requested)")
                continue
            attempt = self.restarts.get(name, 0) + 1
            if attempt > self.params.max_restarts:
                self.given_up.add(name)
                self.on_event(
                    "exited",
                    f"{name} {how}; not restarted ({self.params.max_restarts} restart(s) used)",
                )
                continue
            delay = self.params.delay_s(attempt)
            self.restarts[name] = attempt
            self._due[name] = now + delay
            of = f"{attempt}/{self.params.max_restarts}"
            self.on_event("exited", f"{name} {how}; restart {of} in {delay:g} s")
        started = []
        for name, at in list(self._due.items()):
            if now >= at:
                del self._due[name]
                child = services[name] = self.respawn(name)
                started.append(name)
                pid = child.popen.pid if child.popen is not None else None
                self.on_event("restarted", f"{name} started again (pid {pid})")
        return started

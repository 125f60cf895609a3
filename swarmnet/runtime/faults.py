"""Faults injected by the launcher: the scenario's ``[[faults]]`` and live ``swarm fault`` requests.

The injector owns *when* and *what*: it fires each scheduled fault once the run's simulated
time reaches its ``t_s`` (a live request at once), sends the signals, resumes a stopped process
after its ``duration_s``, runs and ends the CPU hogs, and keeps one ``FaultRecord`` per fault
whose ``outcome`` the launcher updates as it learns what became of the target (a lost UAV, a
restarted service). Which process a target names, and restarting services, are the launcher's
and the supervisor's (``swarmnet.runtime.supervisor``): the injector reaches them through the
``Targets`` protocol, so it can be tested without processes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from swarmnet.faults import FaultSpec, is_service_target, uav_of_target

SERVICE_CHILD = {"radio": "radio", "router": "router", "recorder": "record"}
"""Fault target -> the launcher's child name (one radio, one router; a sharded radio's
shards are ``radio<k>`` and a mesh's routers ``router<r>``, children and targets alike)."""

HOG_PROGRAM = (
    "import time, sys\n"
    "end = time.monotonic() + float(sys.argv[1])\n"
    "while time.monotonic() < end:\n"
    "    pass\n"
)
"""A busy loop that ends by itself: a hog outlives nobody, even a SIGKILLed launcher."""


def _covers(fault_target: str, target: str) -> bool:
    """A fault on ``fault_target`` concerns ``target`` (``radio`` covers ``radio1``)."""
    if fault_target == target:
        return True
    rest = target[len(fault_target) :]
    return (
        fault_target in ("radio", "router") and target.startswith(fault_target) and rest.isdigit()
    )


class Targets(Protocol):
    """What the injector acts on: the launcher's running processes, found by target name."""

    def pids_of(self, target: str) -> list[int]:
        """The running processes of ``target`` (``uav3``, ``radio``: every shard, ...)."""

    def restart(self, target: str) -> bool:
        """Stop service ``target`` and have the supervisor start it again at once."""


@dataclass
class FaultRecord:
    """One applied fault, as ``metrics.json`` ``faults`` lists it."""

    t_s: float
    action: str
    target: str
    duration_s: float = 0.0
    outcome: str = "survived"
    detail: str = ""
    source: str = "schedule"
    """``schedule`` (``[[faults]]``) or ``live`` (``swarm fault``)."""

    def as_json(self) -> dict[str, Any]:
        """The record as in ``metrics.json`` ``faults`` (no zero duration, no empty detail)."""
        out: dict[str, Any] = {
            "t_s": round(self.t_s, 3),
            "action": self.action,
            "target": self.target,
            "outcome": self.outcome,
            "source": self.source,
        }
        if self.duration_s:
            out["duration_s"] = self.duration_s
        if self.detail:
            out["detail"] = self.detail
        return out


@dataclass
class _Resume:
    at_s: float
    pid: int
    record: FaultRecord


@dataclass
class FaultInjector:
    """Applies the scenario's ``[[faults]]`` at their simulated times, and live requests at once, to
    the launcher's processes."""

    schedule: tuple[FaultSpec, ...]
    targets: Targets
    on_event: Callable[[str, str], None]
    """``(kind, detail)``: the launcher publishes it as a ``RunEvent`` (kind ``fault``)."""
    cores: int = field(default_factory=lambda: os.cpu_count() or 1)
    records: list[FaultRecord] = field(default_factory=list)
    _next: int = 0
    _resumes: list[_Resume] = field(default_factory=list)
    _hogs: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def poll(self, t_s: float) -> None:
        """Fire every scheduled fault due at simulated ``t_s``; resume stopped processes."""
        while self._next < len(self.schedule) and self.schedule[self._next].t_s <= t_s:
            self.apply(self.schedule[self._next], t_s, "schedule")
            self._next += 1
        for r in [r for r in self._resumes if r.at_s <= t_s]:
            self._resumes.remove(r)
            self._resume(r)
        self._hogs = [h for h in self._hogs if h.poll() is None]

    def apply(self, spec: FaultSpec, t_s: float, source: str) -> FaultRecord:
        """Inject ``spec`` now (simulated ``t_s``); the record says what was done."""
        record = FaultRecord(t_s, spec.action, spec.target, spec.duration_s, source=source)
        self.records.append(record)
        if spec.action == "cpu_hog":
            for _ in range(self.cores):
                self._hogs.append(
                    subprocess.Popen(
                        [sys.executable, "-c", HOG_PROGRAM, repr(spec.duration_s)],
                        stdin=subprocess.DEVNULL,
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                        start_new_session=True,
                    )
                )
            self._report(record, f"{self.cores} busy process(es) for {spec.duration_s:g} s")
            return record
        if spec.action == "restart":
            if self.targets.restart(spec.target):
                self._report(record, "stopped; the supervisor starts it again")
            else:
                self._refuse(record, "not running")
            return record
        signum = signal.SIGKILL if spec.action == "kill" else signal.SIGSTOP
        hit = []
        for pid in self.targets.pids_of(spec.target):
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                continue
            hit.append(pid)
        if not hit:
            self._refuse(record, "not running")
            return record
        pids = "pid " + ", ".join(str(p) for p in hit)
        if spec.action == "stop":
            for pid in hit:
                self._resumes.append(_Resume(t_s + spec.duration_s, pid, record))
            self._report(record, f"{pids} SIGSTOP for {spec.duration_s:g} s")
        else:
            if uav_of_target(spec.target) is not None:
                record.outcome = "lost"  # a dead UAV stays dead
            self._report(record, f"{pids} SIGKILL")
        return record

    def target_recovered(self, target: str) -> None:
        """A restarted service is up again: its latest kill/restart/stop fault recovered
        (a fault on ``radio`` covers its shards ``radio<k>``, ``router`` a mesh's routers)."""
        for r in reversed(self.records):
            if _covers(r.target, target) and r.action in ("kill", "restart", "stop"):
                if r.outcome in ("survived", "lost"):
                    r.outcome = "recovered"
                return

    def target_lost(self, target: str, why: str) -> None:
        """``target`` is gone for good: its latest fault's outcome is ``lost``."""
        for r in reversed(self.records):
            if _covers(r.target, target) and r.action != "cpu_hog":
                if r.outcome != "aborted":
                    r.outcome, r.detail = "lost", why
                return

    def run_aborted(self, why: str) -> None:
        """The run could not go on: the latest fault of a service that caused it is ``aborted``."""
        for r in reversed(self.records):
            if is_service_target(r.target) and r.action != "cpu_hog":
                r.outcome, r.detail = "aborted", why
                return

    def close(self) -> None:
        """Resume every stopped process (it must be able to end) and end the hogs."""
        for r in self._resumes:
            with contextlib.suppress(ProcessLookupError):
                os.kill(r.pid, signal.SIGCONT)
        self._resumes.clear()
        for h in self._hogs:
            with contextlib.suppress(ProcessLookupError):
                h.kill()
        for h in self._hogs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                h.wait(timeout=1.0)
        self._hogs.clear()

    def _resume(self, r: _Resume) -> None:
        try:
            os.kill(r.pid, signal.SIGCONT)
        except ProcessLookupError:
            return
        self.on_event("fault", f"{r.record.target}: SIGCONT after {r.record.duration_s:g} s")

    def _report(self, record: FaultRecord, detail: str) -> None:
        self.on_event("fault", f"{record.action} {record.target} ({record.source}): {detail}")

    def _refuse(self, record: FaultRecord, why: str) -> None:
        record.outcome, record.detail = "lost", why
        what = f"{record.action} {record.target} ({record.source})"
        self.on_event("fault", f"{what}: not applied, {why}")

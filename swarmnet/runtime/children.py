"""Child processes of ``swarm run``: spawn (never fork after Zenoh), watch, stop with bounded waits.

Every child is ``[sys.executable, "-m", "cli", ...]`` in a new session
(``start_new_session=True``): a Ctrl-C in the terminal reaches only the launcher, which then
stops the children itself, in order and within a deadline. Stopping is SIGTERM, a bounded
wait, then SIGKILL and another bounded wait; SIGKILL also ends a SIGSTOPped process, which
would never act on a SIGTERM.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from swarmnet.runtime.clock import RealtimeClock

_log = logging.getLogger(__name__)


@dataclass(eq=False)
class Child:
    """One spawned ``swarm`` sub-command."""

    name: str
    argv: list[str]
    uav_id: int | None = None
    popen: subprocess.Popen[bytes] | None = None
    returncode: int | None = None
    log: IO[bytes] | None = field(default=None, repr=False)
    signals: list[str] = field(default_factory=list)
    """The signals sent to it while it ran (``SIGTERM``, ...): empty for a process that ended
    by itself (``runtime.json`` shows them)."""

    @property
    def pid(self) -> int:
        """The OS process id (the child must have been started)."""
        assert self.popen is not None
        return self.popen.pid

    def poll(self) -> int | None:
        """The exit code once the process has ended (reaped), else ``None``."""
        if self.returncode is None and self.popen is not None:
            self.returncode = self.popen.poll()
        return self.returncode

    @property
    def running(self) -> bool:
        """True while the process is started and has not exited."""
        return self.popen is not None and self.poll() is None

    def signal(self, signum: int) -> None:
        """Send ``signum`` if the process is still running (nothing if it already ended)."""
        if self.running:
            assert self.popen is not None
            self.signals.append(signal.Signals(signum).name)
            with contextlib.suppress(ProcessLookupError):  # ended between poll and send
                self.popen.send_signal(signum)


def spawn(
    name: str,
    args: Sequence[str],
    *,
    uav_id: int | None = None,
    log_dir: Path | None = None,
    env: dict[str, str] | None = None,
    log_name: str | None = None,
) -> Child:
    """Start ``python -m cli <args>`` in its own session; stderr to ``log_dir/<log_name>.log``
    (``log_name`` defaults to ``name``)."""
    argv = [sys.executable, "-m", "cli", *args]
    child = Child(name, argv, uav_id)
    stderr: IO[bytes] | int = subprocess.DEVNULL
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
        child.log = (log_dir / f"{log_name or name}.log").open("wb")
        stderr = child.log
    child.popen = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        start_new_session=True,
        env={**os.environ, **(env or {})},
        close_fds=True,
    )
    return child


def wait_all(children: Iterable[Child], timeout_s: float, clock: RealtimeClock) -> bool:
    """Wait up to ``timeout_s`` for all of ``children`` to end; True if they all did."""
    pending = [c for c in children if c.running]
    deadline = clock.elapsed() + timeout_s
    while pending:
        pending = [c for c in pending if c.running]
        if not pending:
            break
        if clock.elapsed() >= deadline:
            return False
        clock.sleep(0.02)
    return True


def stop_all(
    children: Sequence[Child], clock: RealtimeClock, *, term_s: float = 1.5, kill_s: float = 1.0
) -> None:
    """SIGTERM every running child, wait ``term_s``, SIGKILL the rest, wait ``kill_s``."""
    for c in children:
        c.signal(signal.SIGTERM)
    if wait_all(children, term_s, clock):
        _close_logs(children)
        return
    for c in children:
        if c.running:
            _log.warning("%s (pid %d) ignored SIGTERM; killing it", c.name, c.pid)
            c.signal(signal.SIGKILL)
    if not wait_all(children, kill_s, clock):
        for c in children:
            if c.running:
                _log.error("%s (pid %d) survived SIGKILL for %g s", c.name, c.pid, kill_s)
    _close_logs(children)


def _close_logs(children: Iterable[Child]) -> None:
    for c in children:
        if c.log is not None and not c.running:
            c.log.close()
            c.log = None


def describe_exit(code: int | None) -> str:
    """``"exit 0"``, ``"killed by SIGKILL"``, ``"running"``."""
    if code is None:
        return "running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit {code}"

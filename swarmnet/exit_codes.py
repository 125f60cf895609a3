"""Exit codes of every swarmnet process and command, and the exception that carries one.

One table for the CLI (``swarm sim``, ``swarm run``, ...) and for every process ``swarm run``
starts (uav, radio, recorder, clock), so a code means the same thing wherever it is read
(``runtime.json``, a shell, a test). ``cli.main`` maps the error kinds onto it:
``SafetyError`` -> 1, ``ConfigError`` -> 2, ``TransportError`` and the other infrastructure
failures -> 3.
"""

from __future__ import annotations

EXIT_OK = 0
"""The run flew to its end (or the process did its job) and passed its checks."""
EXIT_SAFETY = 1
"""The run failed its own safety checks: a collision or an obstacle penetration."""
EXIT_BAD_INPUT = 2
"""Bad input: the one-line message names the key and the value."""
EXIT_INFRASTRUCTURE = 3
"""The run aborted or lost data it should have had: the bus (Zenoh) failed, a service died,
or (for a UAV process) the lockstep authority declared it dead and dropped it."""
EXIT_ORPHANED = 4
"""A child process's launcher, clock or radio went silent: nobody is left to fly with."""
EXIT_INTERRUPTED = 130
"""Stopped by SIGINT/SIGTERM before the end (128 + SIGINT, the shell's convention)."""


class Stopped(Exception):
    """Raised inside a process's loops to unwind on a stop; ``code`` is its exit code."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason

"""SIGINT and SIGTERM as ``KeyboardInterrupt``, whatever the process inherited.

For a command whose way to leave is Ctrl-C (``swarm dash``, ``swarm replay``). A process
inherits its signals' *ignored* state across ``exec``, and Python installs its own SIGINT
handler (the one that raises ``KeyboardInterrupt``) only where SIGINT was at its default: a
shell without job control (a script, ``bash -c 'cmd &'``) starts every background job with
SIGINT and SIGQUIT ignored (POSIX), and so does everything that job starts. Measured: a whole
test suite started that way ran ``swarm dash`` with SIGINT ignored (``/proc/PID/status`` SigIgn
0x1001006), so its Ctrl-C did nothing and the dashboard drew on, 30 s later still in its
refresh loop (py-spy), where a dashboard started from a foreground shell left in 0.02-0.65 s
(load 15-48). ``cli.sweep_cmd`` takes SIGINT back the same way.

SIGTERM leaves the same way, so that ``kill PID`` or ``docker compose stop`` restores the
terminal (the live display hides the cursor) and closes the Zenoh session instead of dying
on the default action.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


def _raise_interrupt(_signum: int, _frame: FrameType | None) -> None:
    raise KeyboardInterrupt


@contextmanager
def interrupt_on_sigint_and_sigterm() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise ``KeyboardInterrupt`` in the main thread,
    even where they were ignored; the previous handlers are back after it (main thread only,
    as for any ``signal.signal``)."""
    handlers = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: _raise_interrupt}
    previous = {signum: signal.signal(signum, handler) for signum, handler in handlers.items()}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            # None: a handler installed from C, which Python cannot put back; the default is
            # the nearest thing.
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)

"""What every runtime process shares: its inbox, stop signals, and a watch on its launcher.

Zenoh handlers run on the library's threads and must never block (DESIGN §4), so each process
has one ``Inbox``: handlers decode, wrap and ``put``; the process's main loop is the only
reader and the only code that touches its state. Stop signals land in the same inbox, so a
loop blocked waiting for a message wakes up on SIGTERM/SIGINT at once (the clean-exit-within-
one-second requirement) without any lock a signal handler could deadlock on:
``queue.SimpleQueue.put`` is documented reentrant, safe to call from a signal handler.
"""

from __future__ import annotations

import gc
import math
import os
import queue
import signal
from dataclasses import dataclass
from types import FrameType
from typing import Any

from swarmnet.runtime.clock import Clock


@dataclass(frozen=True, slots=True)
class Stop:
    """Put in an inbox by a stop signal (or by code that wants the loop to end)."""

    reason: str


class Inbox:
    """A thread-safe, non-blocking-put mailbox with a bounded-wait ``get``."""

    def __init__(self) -> None:
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()

    def put(self, item: Any) -> None:
        """Add ``item`` (never blocks; safe from any thread or signal handler)."""
        self._q.put(item)

    def get(self, timeout: float) -> Any | None:
        """The next item, or ``None`` after ``timeout`` seconds (0: do not wait; inf: wait)."""
        try:
            if timeout <= 0:
                return self._q.get_nowait()
            if math.isinf(timeout):
                # Wake up now and then anyway: a lost message must not hang us for good.
                timeout = 1.0
            return self._q.get(timeout=timeout)
        except queue.Empty:
            return None

    def get_until(self, clock: Clock, deadline: float) -> Any | None:
        """The next item that arrives before simulated ``deadline``, else ``None``."""
        return self.get(clock.sleep_time(deadline))


def freeze_heap() -> None:
    """Take what the process built before its loop out of the cyclic collector's sight.

    Modules, the scenario, the world's geometry, the solver: a few hundred thousand objects
    that live as long as the process. A full collection walks all of them: measured 30-106 ms
    in each UAV process (tests/integration/test_radio_runtime.py), and since every UAV runs
    the same code, all 20 did it within 2.3 s of one another ~12 s into the flight, where the
    end-to-end delay excess went from a 4 ms p99 to 99 ms. Frozen, they are never walked
    again; what the loop allocates later is still collected as usual.
    """
    gc.collect()
    gc.freeze()


def install_stop_signals(inbox: Inbox) -> None:
    """SIGTERM and SIGINT put a ``Stop`` in ``inbox`` (main thread only)."""

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        inbox.put(Stop(signal.Signals(signum).name))

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)


class ParentWatch:
    """Notices that the launcher which started us is gone (it was SIGKILLed, say).

    Orphans must not keep a run alive: every process started by ``swarm run`` gets
    ``--watch-pid <launcher pid>`` and stops when that process disappears (or, if it was our
    parent, when we are reparented: the pid itself may be reused by then).
    """

    def __init__(self, pid: int | None) -> None:
        self.pid = pid
        self._was_parent = pid is not None and os.getppid() == pid

    def gone(self) -> bool:
        """True once the watched launcher has ended (or we were reparented away from it)."""
        if self.pid is None:
            return False
        if self._was_parent and os.getppid() != self.pid:
            return True
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # the pid exists but is someone else's: ours is gone
            return True
        return False

"""The ``rich.live`` plumbing of the dashboard: refresh ``render`` on a terminal.

For launchers (``swarm run`` without ``--headless``)::

    from swarmnet.dashboard.live import DashboardLive, run_dashboard

    # Either: a context that refreshes on its own thread (~4 Hz) while the caller supervises.
    with DashboardLive(bus, run, scenario) as dash:
        while supervising():
            ...                      # dash.monitor.snapshot() is there if needed
    # Or: block until ``stop`` (a threading.Event or a callable returning True) is set.
    run_dashboard(bus, run, scenario, stop)

Both take any ``Bus`` (the caller's ZenohBus client session; the dashboard never closes it),
subscribe through a ``SwarmMonitor`` and release their subscriptions on exit. Ctrl-C
(``KeyboardInterrupt``) propagates to the caller after the display is restored.
``swarm dash --connect ENDPOINT --run RUN`` is the stand-alone form (``cli.dashboard``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from rich.console import Console, RenderableType
from rich.live import Live
from rich.text import Text

from swarmnet.dashboard.monitor import (
    SwarmMonitor,
)
from swarmnet.dashboard.view import render
from swarmnet.scenario import Scenario
from swarmnet.transport.base import Bus

SETTLE_S = 2.0
"""How long the end of a run waits for its UAVs' last truth messages before the last frame."""


class DashboardLive:
    """A ``rich.live.Live`` dashboard of run ``run`` on ``bus``, refreshed on its own thread.

    ``with DashboardLive(bus, run, scenario): ...`` shows it for the duration of the block
    (see the module docstring). The bus stays open; the monitor's subscriptions close on exit.
    """

    def __init__(
        self,
        bus: Bus,
        run: str,
        scenario: Scenario | None = None,
        *,
        refresh_hz: float = 4.0,
        console: Console | None = None,
        screen: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not refresh_hz > 0:
            raise ValueError(f"refresh_hz: must be > 0, got {refresh_hz}")
        self.monitor = SwarmMonitor(bus, run, scenario, clock=clock)
        self._clock = clock
        self._live = Live(
            console=console,
            refresh_per_second=refresh_hz,
            get_renderable=self._frame,
            screen=screen,
            redirect_stdout=False,
            redirect_stderr=False,
        )

    def _frame(self) -> RenderableType:
        # Called on rich's refresh thread: a bug here must show up, not kill the refresh.
        try:
            return render(self.monitor.snapshot(self._clock()))
        except Exception as e:  # pragma: no cover - shown on screen instead of hidden
            return Text(f"dashboard error: {type(e).__name__}: {e}", "bold red")

    def __enter__(self) -> DashboardLive:
        try:
            self._live.start(refresh=True)
        except BaseException:
            self.monitor.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        try:
            if exc_type is None:
                self._settle()
            self._live.stop()
        finally:
            self.monitor.close()

    def _settle(self) -> None:
        """Wait (up to ``SETTLE_S``) for the run's last messages before the last frame.

        The launcher leaves the block when its UAV processes have exited, but their last truth
        messages travel through the router apart from that: on a loaded machine the last frame
        showed every UAV still ``alive`` at t = 5.9 s of a 6 s flight (tests/integration/
        test_dashboard_pty.py). A UAV whose last loop never comes is shown as it is then.
        """
        deadline = time.monotonic() + SETTLE_S
        while not self.monitor.settled() and time.monotonic() < deadline:
            time.sleep(0.02)


def run_dashboard(
    bus: Bus,
    run: str,
    scenario: Scenario | None = None,
    stop: threading.Event | Callable[[], bool] | None = None,
    *,
    refresh_hz: float = 4.0,
    console: Console | None = None,
) -> None:
    """Show the dashboard until ``stop`` is set / returns True (or forever if ``None``).

    ``KeyboardInterrupt`` propagates after the terminal is restored; the caller owns ``bus``.
    """
    period = 1.0 / refresh_hz
    with DashboardLive(bus, run, scenario, refresh_hz=refresh_hz, console=console):
        while not _stopped(stop):
            if isinstance(stop, threading.Event):
                stop.wait(period)
            else:
                time.sleep(period)


def _stopped(stop: threading.Event | Callable[[], bool] | None) -> bool:
    if stop is None:
        return False
    if isinstance(stop, threading.Event):
        return stop.is_set()
    return bool(stop())

"""The launcher connects to its router before it starts anything else, and waits for it.

50 processes importing at once on 2 cores kept the router from listening for over 10 s, longer
than a client waits, and ``swarm run --uavs 50`` failed at start-up. The launcher now waits up
to ``ROUTER_START_TIMEOUT_S`` for the router alone, and only then spawns radio, recorder and UAVs.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from conftest import ROOT

from swarmnet.config import load_scenario
from swarmnet.errors import TransportError
from swarmnet.runtime.children import Child
from swarmnet.runtime.launcher import Launcher, LaunchOptions
from swarmnet.runtime.proc import Stop
from swarmnet.transport.zenoh import free_tcp_port, loopback_endpoint

pytestmark = pytest.mark.multiprocess


def _launcher(endpoint: str, router: subprocess.Popen[bytes]) -> Launcher:
    scenario = load_scenario(ROOT / "worlds" / "nav_planar_5.toml")
    launcher = Launcher(scenario, LaunchOptions(("nav_planar_5",)))
    launcher.endpoint = endpoint
    launcher.services["router"] = Child("router", [], popen=router)
    return launcher


def _python(code: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-c", code], cwd=ROOT, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def _end(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


def test_a_router_slow_to_listen_is_waited_for() -> None:
    port = free_tcp_port()
    slow = _python(
        "import time\n"
        "from swarmnet.transport.zenoh import open_router\n"
        f"time.sleep(2.0)\nbus = open_router({port})\ntime.sleep(20)\nbus.close()\n"
    )
    try:
        launcher = _launcher(loopback_endpoint(port), slow)
        t0 = time.monotonic()
        bus = launcher._connect()
        waited = time.monotonic() - t0
        assert bus is not None
        bus.close()
        assert waited > 1.0  # longer than one connection attempt: it retried
    finally:
        _end(slow)


def test_a_router_that_dies_is_reported_at_once() -> None:
    dead = _python("raise SystemExit(3)")
    try:
        dead.wait(timeout=10)
        launcher = _launcher(loopback_endpoint(free_tcp_port()), dead)
        t0 = time.monotonic()
        with pytest.raises(TransportError, match="router process ended during start-up"):
            launcher._connect()
        assert time.monotonic() - t0 < 5.0
    finally:
        _end(dead)


def test_an_interrupt_while_waiting_for_the_router_stops_the_wait() -> None:
    sleeper = _python("import time; time.sleep(30)")  # alive, never listens
    try:
        launcher = _launcher(loopback_endpoint(free_tcp_port()), sleeper)
        launcher.inbox.put(Stop("SIGINT"))
        t0 = time.monotonic()
        assert launcher._connect() is None
        assert time.monotonic() - t0 < 5.0
    finally:
        _end(sleeper)

"""What zenoh 1.x does by itself when the router dies and a new one listens on the same endpoint.

DESIGN §8 measured it once by hand; this keeps it true: a client's subscriber, publisher and
liveliness token, declared before the router's SIGKILL, work again after a new router is up,
with no application code. The supervisor (``swarm run``) relies on exactly this.
"""

from __future__ import annotations

import queue
import subprocess
import sys
import time

import pytest
from conftest import ROOT

from swarmnet.errors import TransportError
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

pytestmark = pytest.mark.multiprocess


def _router(endpoint: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "cli", "router", "--listen", endpoint, "--insecure"],
        cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip


def _client(endpoint: str) -> ZenohBus:
    deadline = time.monotonic() + 30
    while True:
        try:
            return ZenohBus(mode="client", connect=[endpoint], open_timeout_s=1.0)
        except TransportError:
            if time.monotonic() > deadline:
                raise


def test_clients_reconnect_and_redeclare_after_a_router_restart() -> None:
    endpoint = loopback_endpoint(free_tcp_port())
    routers = [_router(endpoint)]
    got: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    tokens: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()
    a = b = None
    try:
        a, b = _client(endpoint), _client(endpoint)
        b.subscribe("test/r/data", lambda _k, p: got.put(p))
        b.subscribe_alive(
            "@test/r/*", lambda k: tokens.put((k, True)), lambda k: tokens.put((k, False))
        )
        a.declare_alive("@test/r/a")

        def delivered(within_s: float) -> float | None:
            t0 = time.monotonic()
            while time.monotonic() - t0 < within_s:
                a.put("test/r/data", b"x")
                try:
                    got.get(timeout=0.1)
                    return time.monotonic() - t0
                except queue.Empty:
                    pass
            return None

        assert delivered(10.0) is not None
        assert tokens.get(timeout=10) == ("@test/r/a", True)
        routers[0].kill()
        routers[0].wait(timeout=5)
        assert tokens.get(timeout=10) == ("@test/r/a", False)  # "every token gone"
        while not got.empty():
            got.get()
        assert delivered(1.0) is None  # nothing flows without a router
        routers.append(_router(endpoint))
        t_new = time.monotonic()
        # DESIGN §8: ~3.5-4 s on an idle host; 20 s allows for a loaded one.
        assert delivered(20.0) is not None, "the publisher/subscriber did not come back"
        assert tokens.get(timeout=20) == ("@test/r/a", True), "the token was not re-declared"
        print(f"reconnected {time.monotonic() - t_new:.1f} s after the new router started")
    finally:
        for bus in (a, b):
            if bus is not None:
                bus.close()
        for r in routers:
            if r.poll() is None:
                r.kill()
            r.wait(timeout=5)

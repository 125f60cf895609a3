"""``swarm radio ctl`` against a router nobody runs: ``--timeout`` bounds the whole command.

The connection used to retry for the client session's own 30 s before ``--timeout`` began.
"""

from __future__ import annotations

import time

import pytest
from conftest import run_swarm

from swarmnet.transport.zenoh import free_tcp_port

pytestmark = pytest.mark.multiprocess


def test_radio_ctl_gives_up_on_an_unreachable_router_within_its_timeout() -> None:
    port = free_tcp_port()  # nothing listens there
    start = time.monotonic()
    proc = run_swarm(
        "radio", "ctl", "--connect", f"tcp/127.0.0.1:{port}", "--run", "nobody", "--insecure",
        "--timeout", "2", "heal", timeout=60,
    )  # fmt: skip
    took = time.monotonic() - start
    assert proc.returncode == 3, proc.stderr  # EXIT_INFRASTRUCTURE
    assert "cannot open zenoh client session" in proc.stderr and "Traceback" not in proc.stderr
    assert took < 15.0, f"{took:.1f} s for --timeout 2"  # the interpreter's start included
    assert ".rs:" not in proc.stderr  # Zenoh's Rust source location is left out of the line

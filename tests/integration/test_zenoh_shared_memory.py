"""``zenoh.NO_SHARED_MEMORY`` (what ``swarm uav`` opens its session with): a session that gets
payloads over 3 kB from another process of the host runs no shared-memory watchdog thread,
where a default session does (the thread that woke a realtime UAV process ~2 times a loop)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmnet.transport.zenoh import ZenohBus, free_tcp_port

pytestmark = pytest.mark.multiprocess

# A router, and a client publishing 8 kB (over the 3 kB threshold) every 20 ms, in a process of
# their own: shared memory is only used between processes.
PUBLISHER = """
import sys, time
from swarmnet.transport.zenoh import ZenohBus, open_router
router = open_router(int(sys.argv[1]))
pub = ZenohBus(mode="client", connect=[f"tcp/127.0.0.1:{sys.argv[1]}"], open_timeout_s=10.0)
try:
    for _ in range(1500):
        pub.put("shm/test", bytes(8000))
        time.sleep(0.02)
finally:
    pub.close()
    router.close()
"""


def _threads_receiving(extra: dict[str, str] | None) -> tuple[int, set[str]]:
    """(samples got, names of this process's threads) after 1.5 s of receiving."""
    port = free_tcp_port()
    publisher = subprocess.Popen(
        [sys.executable, "-c", PUBLISHER, str(port)], start_new_session=True
    )
    got: list[int] = []
    try:
        bus = ZenohBus(
            mode="client", connect=[f"tcp/127.0.0.1:{port}"], open_timeout_s=20.0, extra=extra
        )
        try:
            bus.subscribe("shm/test", lambda _k, p: got.append(len(p)))
            deadline = time.monotonic() + 20.0
            while len(got) < 50 and time.monotonic() < deadline:
                time.sleep(0.05)
            names = {(t / "comm").read_text().strip() for t in Path("/proc/self/task").iterdir()}
        finally:
            bus.close()
    finally:
        publisher.kill()
        publisher.wait(timeout=10)
    return len(got), names


def _in_a_process_of_its_own(shared_memory: bool) -> tuple[int, bool]:
    """(samples got, whether a watchdog thread ran) of a receiving session with or without
    ``NO_SHARED_MEMORY``, in a fresh process: a watchdog, once started, stays for the
    process's life."""
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); "
        "from swarmnet.transport.zenoh import NO_SHARED_MEMORY; "
        "from test_zenoh_shared_memory import _threads_receiving; "
        "got, names = _threads_receiving(None if sys.argv[2] == 'on' else NO_SHARED_MEMORY); "
        "print(got, any(n.startswith('Watchdog') for n in names))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(Path(__file__).parent), "on" if shared_memory else "off"],
        capture_output=True, text=True, timeout=60, start_new_session=True,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    got, watchdog = out.stdout.split()
    return int(got), watchdog == "True"


def test_a_uav_session_runs_no_shared_memory_watchdog() -> None:
    got, watchdog = _in_a_process_of_its_own(shared_memory=False)
    assert got >= 50
    assert not watchdog


def test_a_default_session_gets_large_payloads_through_shared_memory() -> None:
    got, watchdog = _in_a_process_of_its_own(shared_memory=True)
    assert got >= 50
    assert watchdog, "zenoh no longer starts its shared-memory watchdog: re-measure issue 13"

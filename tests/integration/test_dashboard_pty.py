"""The live dashboard under a pseudo-terminal: it draws, updates, and leaves cleanly on Ctrl-C.

``swarm dash`` attaches to a real Zenoh router through which a feeder process publishes truth
messages, radio counters and a liveliness token, as a running swarm would. When ``swarm run``
is registered (the runtime's launcher), the same is checked on its built-in dashboard.

Every process gets its own session and is killed in ``finally``; every wait is bounded.
"""

from __future__ import annotations

import fcntl
import os
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import textwrap
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

import pytest
from conftest import SwarmProcess, cmdline, descendants

from swarmnet.transport.zenoh import free_tcp_port

pytestmark = pytest.mark.multiprocess

ROOT = Path(__file__).resolve().parents[2]
SWARM = [sys.executable, "-m", "cli"]
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Z0-9]|\r")

FEEDER = textwrap.dedent(
    """
    import math, sys, time
    import msgpack
    from swarmnet.transport import codec, keys
    from swarmnet.transport.messages import TruthState
    from swarmnet.transport.zenoh import open_client, open_router

    port, run = int(sys.argv[1]), sys.argv[2]
    router = open_router(port)
    bus = open_client(port)
    tokens = [bus.declare_alive(keys.alive(run, u)) for u in range(3)]
    k = 0
    try:
        while True:  # until the test kills the process group
            for u in range(3):
                msg = TruthState(u, k, 0.1 * k, (0.1 * k + 3.0 * u, 2.0 * u, 5.0),
                                 (1.0, 0.0, 0.0), neighbours=2, nearest_neighbour_m=3.0,
                                 health="ok")
                bus.put(keys.truth(run, u), codec.encode(msg))
            bus.put(keys.radio_stats(run), msgpack.packb({"sent": 3 * k, "delivered": 6 * k}))
            k += 1
            time.sleep(0.1)
    finally:
        bus.close()
        router.close()
    """
)


# Sets SIGINT's disposition (argv[1]: SIG_DFL or SIG_IGN), then becomes the command: an ignored
# signal stays ignored across exec, as in a background job that a script started (POSIX).
WITH_SIGINT = (
    "import os, signal, sys; signal.signal(signal.SIGINT, getattr(signal, sys.argv[1])); "
    "os.execv(sys.executable, [sys.executable, *sys.argv[2:]])"
)


class Pty:
    """A process on a 100x30 pseudo-terminal whose output is collected as plain text.

    ``sigint``: the SIGINT disposition it starts with (``SIG_DFL`` as from an interactive
    shell, ``SIG_IGN`` as a script's background job has it); ``None``: this process's own.
    """

    def __init__(self, argv: list[str], sigint: str | None = None) -> None:
        self.master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
        env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "100", "LINES": "30"}
        env.pop("NO_COLOR", None)
        if sigint is not None:
            assert argv[0] == sys.executable, argv
            argv = [sys.executable, "-c", WITH_SIGINT, sigint, *argv[1:]]
        self.proc = subprocess.Popen(
            argv,
            stdin=slave,
            stdout=slave,
            stderr=slave,
            cwd=ROOT,
            env=env,
            start_new_session=True,
        )
        os.close(slave)
        self.raw = b""

    @property
    def text(self) -> str:
        return ANSI.sub("", self.raw.decode("utf-8", errors="replace"))

    def read_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            ready, _, _ = select.select([self.master], [], [], min(left, 0.1))
            if ready:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:  # the child closed the terminal
                    return
                if not chunk:
                    return
                self.raw += chunk

    def wait_for(self, pred: Callable[[str], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.read_for(0.2)
            if pred(self.text):
                return True
            if self.proc.poll() is not None:
                self.read_for(0.2)
                return pred(self.text)
        return False

    def interrupt(self, timeout: float, signum: int = signal.SIGINT) -> int | None:
        """Send ``signum`` (Ctrl-C's SIGINT by default) to its group; its exit code, or None
        if it is still running ``timeout`` seconds later."""
        os.killpg(self.proc.pid, signum)
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            self.read_for(0.1)
        self.read_for(0.2)
        return self.proc.poll()

    def kill(self) -> None:
        kill_group(self.proc)
        os.close(self.master)


def kill_group(proc: subprocess.Popen[bytes]) -> None:
    # The whole group, even if the leader is gone: its children must not outlive the test.
    with suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


@contextmanager
def feeder(run: str) -> Iterator[int]:
    port = free_tcp_port()
    proc = subprocess.Popen(
        [sys.executable, "-c", FEEDER, str(port), run],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        yield port
    finally:
        kill_group(proc)


def sim_times(text: str) -> list[float]:
    return [float(t) for t in re.findall(r"· t (\d+\.\d) s ·", text)]


# Started with SIGINT ignored (as every process of a suite run as a script's background job is),
# `swarm dash` used to draw on after Ctrl-C: 3 of 4 clean-clone suite runs failed both Ctrl-C
# tests here ("not gone 3 s after SIGINT"), which passed whenever started from a terminal.
# SIGTERM leaves the same clean way (cli.leave_signals).
@pytest.mark.parametrize(
    ("sigint", "signum"),
    [("SIG_DFL", signal.SIGINT), ("SIG_IGN", signal.SIGINT), ("SIG_DFL", signal.SIGTERM)],
    ids=["ctrl-c", "ctrl-c-where-sigint-was-ignored", "sigterm"],
)
def test_swarm_dash_attaches_updates_and_exits_on_ctrl_c(sigint: str, signum: int) -> None:
    with feeder("ptyrun") as port:
        term = Pty(
            [
                *SWARM,
                "dash",
                "--connect",
                f"tcp/127.0.0.1:{port}",
                "--run",
                "ptyrun",
                "--scenario",
                "worlds/nav_planar_5.toml",
                "--insecure",  # the feeder poses as three UAVs from one session
            ],
            sigint=sigint,
        )
        try:
            # The table fills in: three UAVs alive (liveliness + truth), two still waiting.
            assert term.wait_for(lambda t: "3 alive 2 waiting" in t, timeout=20), term.text[-3000:]
            # ... and keeps updating: the simulated time shown moves on between frames.
            assert term.wait_for(lambda t: len(set(sim_times(t))) >= 3, timeout=10)
            text = term.text
            assert re.search(r"^\s*2\s+\d+\.\d\s+4\.0\s+5\.0", text, re.M)  # uav 2's row
            assert re.search(r"sent\s+\d+", text) and "uav0 joined" in text
            assert term.interrupt(timeout=3.0, signum=signum) == 0, term.text[-2000:]
            assert "dashboard closed" in term.text and "Traceback" not in term.text
        finally:
            term.kill()


def test_swarm_run_shows_the_dashboard() -> None:
    term = Pty([*SWARM, "run", "worlds/nav_planar_5.toml", "--duration", "8"])
    try:
        assert term.wait_for(lambda t: "nav_planar_5" in t and " alive" in t, timeout=60), (
            term.text[-3000:]
        )
        assert term.wait_for(lambda t: len(set(sim_times(t))) >= 3, timeout=30)
        for uav in range(5):
            assert re.search(rf"^\s*{uav}\s+-?\d+\.\d", term.text, re.M)
        term.interrupt(timeout=5.0)
        assert term.proc.poll() is not None
    finally:
        term.kill()


def test_a_normal_run_ends_with_every_uav_done_and_none_lost() -> None:
    """Issue 9: at the end of a normal run the dashboard showed every UAV ``lost`` (their tokens
    go when they finish, and may overtake the last truth messages)."""
    term = Pty([*SWARM, "run", "worlds/nav_planar_5.toml", "--duration", "6"])
    try:
        assert term.wait_for(lambda _t: term.proc.poll() is not None, timeout=120)
        assert term.proc.returncode == 0, term.text[-3000:]
        # The last frame counts every UAV done; no frame's event log ever had one lost or back.
        assert "0 alive 5 done" in term.text, term.text[-3000:]
        assert re.findall(r"uav\d (?:lost|back) ", term.text) == [], term.text[-3000:]
    finally:
        term.kill()


def test_swarm_dash_attaches_to_a_secure_swarm_run_by_its_run_id_alone(
    swarm_cli: Callable[..., SwarmProcess],
) -> None:
    """Security on (the default): `swarm dash` needs nothing but --connect and --run; it finds
    the run's read-only `monitor` credentials, and a run it has none for is one clear line."""
    run = f"ptysec-{os.getpid()}"
    # The run outlasts the test's steps (each bounded: `swarm dash` may take up to 60 s to show
    # it on a loaded machine, longer than a 30 s run flew), and the test ends it below.
    launcher = swarm_cli(
        "run", "worlds/nav_planar_5.toml", "--headless", "--duration", "600", "--run-id", run,
        name="launcher",
    )  # fmt: skip
    endpoint = None
    deadline = time.monotonic() + 60
    while endpoint is None and time.monotonic() < deadline:
        for pid in descendants(launcher.pid):
            argv = cmdline(pid)
            if "router" in argv and "--listen" in argv:
                endpoint = argv[argv.index("--listen") + 1]
        time.sleep(0.1)
    assert endpoint is not None, launcher.stderr()
    term = Pty([*SWARM, "dash", "--connect", endpoint, "--run", run,
                "--scenario", "worlds/nav_planar_5.toml"])  # fmt: skip
    try:
        assert term.wait_for(lambda t: "5 alive" in t, timeout=60), term.text[-3000:]
        assert term.interrupt(timeout=3.0) == 0, term.text[-2000:]
    finally:
        term.kill()
    other = subprocess.run(
        [*SWARM, "dash", "--connect", endpoint, "--run", "no-such-run"],
        cwd=ROOT, capture_output=True, text=True, timeout=60, start_new_session=True,
    )  # fmt: skip
    assert other.returncode == 2 and "no credentials of user 'monitor'" in other.stderr
    launcher.signal(signal.SIGINT)  # the checks are done: Ctrl-C ends the run
    assert launcher.wait(timeout=60) == 130, launcher.stderr()

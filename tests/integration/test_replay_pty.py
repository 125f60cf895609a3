"""``swarm replay`` under a pseudo-terminal: it plays, pauses, seeks, speeds up and quits on keys.

The recording is a short ``swarm sim``; the replay runs in its own session (``Pty``) and is
killed in ``finally``; every wait is bounded.
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
from conftest import run_swarm
from test_dashboard_pty import SWARM, Pty

pytestmark = pytest.mark.multiprocess


class KeyPty(Pty):
    """``Pty`` that can also type and wait for the process to end by itself."""

    def send(self, keys: str) -> None:
        os.write(self.master, keys.encode())
        self.read_for(0.15)

    def wait_exit(self, timeout: float) -> int | None:
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            self.read_for(0.1)
        self.read_for(0.2)
        return self.proc.poll()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    sim = run_swarm("sim", "nav_planar_5", "--duration", "30", "--quiet", "--out", str(out))
    assert sim.returncode == 0, sim.stderr
    return out


def statuses(text: str) -> list[tuple[str, float, float]]:
    """(state, speed, t) of every status line drawn so far."""
    return [
        (state, float(speed), float(t))
        for state, speed, t in re.findall(r"replay (\w+) · ([\d.]+)x · t (\d+\.\d) / 30\.0 s", text)
    ]


def test_replay_keys_pause_seek_speed_and_quit(recorded: Path) -> None:
    term = KeyPty([*SWARM, "replay", str(recorded)])
    try:
        assert term.wait_for(lambda t: "replay playing · 1x" in t, timeout=30), term.text[-2000:]
        assert "nav_planar_5 (planar)" in term.text and re.search(r"heard\s+\d+", term.text)
        # It plays: the time shown moves on at about real time.
        assert term.wait_for(lambda t: statuses(t)[-1][2] >= 1.0, timeout=10)
        term.raw = b""
        term.send(" ")
        assert term.wait_for(lambda t: "replay paused" in t, timeout=5), term.text[-2000:]
        term.read_for(0.5)
        paused_at = statuses(term.text)[-1][2]
        term.raw = b""
        term.read_for(1.0)  # paused: the time stands still
        assert all(t == paused_at for _, _, t in statuses(term.text))
        term.send("\x1b[C")  # right arrow: 5 s on
        target = round(paused_at + 5.0, 1)
        assert term.wait_for(lambda t: any(s[2] == target for s in statuses(t)), 5), (
            paused_at,
            term.text[-1500:],
        )
        term.send("+")
        term.send(" ")
        assert term.wait_for(lambda t: "replay playing · 2x" in t, timeout=5), term.text[-1500:]
        term.send("q")
        deadline_code = term.wait_exit(timeout=5.0)
        assert deadline_code == 0, term.text[-2000:]
        assert "replay stopped at t" in term.text and "Traceback" not in term.text
    finally:
        term.kill()


def test_replay_ends_by_itself_at_the_end(recorded: Path) -> None:
    term = KeyPty([*SWARM, "replay", str(recorded), "--speed", "32"])
    try:
        assert term.wait_exit(timeout=30.0) == 0, term.text[-2000:]
        assert "replay end · 32x · t 30.0 / 30.0 s" in term.text
        assert "replay stopped at t 30.0 s of 30.0 s" in term.text
    finally:
        term.kill()


# Ctrl-C (or SIGTERM) leaves a playing replay with 0 and its closing line, also where it
# started with SIGINT ignored, as every process of a script's background job does.
@pytest.mark.parametrize(
    ("sigint", "signum"),
    [("SIG_DFL", signal.SIGINT), ("SIG_IGN", signal.SIGINT), ("SIG_DFL", signal.SIGTERM)],
    ids=["ctrl-c", "ctrl-c-where-sigint-was-ignored", "sigterm"],
)
def test_replay_leaves_on_ctrl_c_and_sigterm(recorded: Path, sigint: str, signum: int) -> None:
    term = KeyPty([*SWARM, "replay", str(recorded), "--hold"], sigint=sigint)
    try:
        assert term.wait_for(lambda t: "replay playing · 1x" in t, timeout=30), term.text[-2000:]
        assert term.interrupt(timeout=3.0, signum=signum) == 0, term.text[-2000:]
        assert "replay stopped at t " in term.text and "Traceback" not in term.text
    finally:
        term.kill()


def test_replay_of_a_missing_recording_exits_2(tmp_path: Path) -> None:
    proc = run_swarm("replay", str(tmp_path / "none"), timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no such recording" in proc.stderr

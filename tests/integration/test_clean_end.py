"""Clean ends at scale (issue 13, point 6): at the end of a 64-UAV run every child exits by
itself with 0, and nothing outlives the launcher.

"By itself": the launcher sends no signal to a UAV, a radio or the recorder (``runtime.json``
lists what each child was sent); only the routers, which have no end of their own, get one
SIGTERM once everyone else has closed. 64 kinematic UAVs fly 4 s, lockstep, headless.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import SwarmProcess, cmdline, descendants, read_json, wait_gone

# ``timing``: run alone, after the rest (scripts/test.sh). Its 64 UAV processes, each its own
# session and so its own scheduling group, starting at once take the 2 cores from everything
# beside them for ~15 s. (The dashboard tests' Ctrl-C that was late beside it was not its load:
# `swarm dash` had inherited SIGINT ignored, see test_dashboard_pty.py.)
pytestmark = [pytest.mark.multiprocess, pytest.mark.slow, pytest.mark.timing]

SwarmCli = Callable[..., SwarmProcess]
UAVS = 64
CLOCK = "lockstep"
"""Lockstep: the ends are the same as in realtime (every child ends by itself after the last
loop; the realtime radio a second later), but 64 realtime processes on 2 shared cores overrun
their loops and lose truth samples (exit 3, issue 13 point 4), which is not what is tested here."""


def test_every_child_of_a_64_uav_run_ends_by_itself_with_0(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    launcher = swarm_cli(
        "run", "nav_3d_5", "--uavs", str(UAVS), "--duration", "4", "--headless", "--clock", CLOCK,
        "--out", str(out), name="launcher",
    )  # fmt: skip
    # Every process of the run, seen while it flies: what must be gone at the end.
    tree: list[int] = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and launcher.popen.poll() is None:
        tree = descendants(launcher.pid)
        if sum(1 for p in tree if "uav" in cmdline(p)) >= UAVS:
            break
        time.sleep(0.2)
    assert sum(1 for p in tree if "uav" in cmdline(p)) >= UAVS, launcher.stderr()
    t0 = time.monotonic()
    code = launcher.wait(timeout=180)
    assert code == 0, launcher.stderr()
    assert wait_gone(tree, 1.0) == [], "children outlived the launcher"
    runtime = read_json(out / "runtime.json")
    processes = runtime["processes"]
    assert len(processes) == UAVS + 3  # router, radio, recorder
    assert {n: p["exit"] for n, p in processes.items() if p["exit"] != 0} == {}
    assert {n: p["signals"] for n, p in processes.items() if p["signals"]} == {
        "router": ["SIGTERM"]
    }
    assert runtime["lost"] == [] and runtime["missing_samples"] == 0
    print(
        f"{UAVS} UAVs: run {runtime['wall_s']:.1f} s, shutdown {runtime['shutdown_s']:.2f} s, "
        f"launcher gone {time.monotonic() - t0:.1f} s after the swarm was up"
    )

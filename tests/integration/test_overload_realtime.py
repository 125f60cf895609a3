"""Realtime at and past the 2 cores' capacity (issue 13, points 4 and 6).

Point 4, safe when overloaded: 96 kinematic UAV processes on 2 cores, realtime. At that load
almost no delivery reaches its UAV younger than the 1 s neighbour timeout, so every neighbour
table is empty most of the time; before the reach guard (``swarmnet.core.reach_guard``) the
UAVs flew on alone into each other (11 pairs closer than 0.7 m in one 25 s run, both tables
empty in every one). Now no pair may come closer than the guard's clearance.

Point 6, clean ends: at the end of a realtime 64-UAV run every child ends by itself with 0,
also when UAVs skipped loops for being late (their held truths fill them,
``swarmnet.runtime.overload``; before, such a run ended with exit 3, samples missing).

Both run alone after the parallel part of the suite (``timing``: their processes need the
cores to themselves, and would slow every other test down), each bounded: the launcher has
150 s, then everything it started is killed (``swarm_cli`` fixture, new session).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import SwarmProcess, cmdline, descendants, read_json, wait_gone

from swarmnet.segments import read_run_folder

pytestmark = [pytest.mark.multiprocess, pytest.mark.timing]

SwarmCli = Callable[..., SwarmProcess]
RUN_TIMEOUT_S = 150.0


def _fly(swarm_cli: SwarmCli, out: Path, uavs: int, duration_s: float) -> tuple[int, list[int]]:
    """``swarm run nav_3d_5`` realtime, headless: its exit code, and every process it started
    (seen while flying) for the check that none outlives it."""
    launcher = swarm_cli(
        "run", "nav_3d_5", "--uavs", str(uavs), "--duration", str(duration_s), "--headless",
        "--out", str(out), name="launcher",
    )  # fmt: skip
    tree: list[int] = []
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while time.monotonic() < deadline and launcher.popen.poll() is None:
        tree = descendants(launcher.pid)
        if sum(1 for p in tree if "uav" in cmdline(p)) >= uavs:
            break
        time.sleep(0.2)
    code = launcher.wait(timeout=max(1.0, deadline - time.monotonic()))
    assert wait_gone(tree, 2.0) == [], "children outlived the launcher"
    return code, tree


def _ended_by_themselves(runtime: dict[str, object]) -> None:
    processes = runtime["processes"]
    assert isinstance(processes, dict)
    assert {n: p["exit"] for n, p in processes.items() if p["exit"] != 0} == {}
    # Only the router, which has no end of its own, is sent a SIGTERM once all others closed.
    assert {n: p["signals"] for n, p in processes.items() if p["signals"]} == {
        "router": ["SIGTERM"]
    }
    assert runtime["missing_samples"] == 0 and runtime["lost"] == []


def _skips(out: Path) -> int:
    """Loops skipped for being late, from the UAVs' logs."""
    return sum(
        int(line.split(": ", 2)[2].split()[0])
        for log in (out / "logs").glob("uav*.log")
        for line in log.read_text(errors="replace").splitlines()
        if "skipped (late: held)" in line
    )


def test_96_uav_processes_on_2_cores_get_slower_and_do_not_collide(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    code, _ = _fly(swarm_cli, out, uavs=96, duration_s=20.0)
    metrics = read_json(out / "metrics.json")
    summary = (
        f"min pair {metrics['min_pair_distance_m']:.2f} m, {metrics['collisions']} collisions, "
        f"overrun {metrics['timing']['loop_overrun_ratio']:.1%}"
    )
    assert code == 0, summary
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0, summary
    _ended_by_themselves(read_json(out / "runtime.json"))
    data = read_run_folder(out)
    goal = np.array([40.0, 10.0, 5.0])
    at_goal = np.linalg.norm(data.positions[-1] - goal, axis=1) < 5.0
    start = np.linalg.norm(data.positions[0] - goal, axis=1).mean()
    end = np.linalg.norm(data.positions[-1] - goal, axis=1).mean()
    print(
        f"96 UAVs: {summary}; {int(at_goal.sum())} at the goal, mean goal distance "
        f"{start:.1f} -> {end:.1f} m, mean speed {metrics['mean_speed_mps']:.2f} m/s, "
        f"{_skips(out)} loops skipped late"
    )


def test_every_child_of_a_realtime_64_uav_run_ends_by_itself_with_0(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    code, tree = _fly(swarm_cli, out, uavs=64, duration_s=10.0)
    runtime = read_json(out / "runtime.json")
    assert code == 0, runtime["infrastructure"]
    assert len(runtime["processes"]) == 64 + 3  # router, radio, recorder
    _ended_by_themselves(runtime)
    metrics = read_json(out / "metrics.json")
    assert metrics["coverage"] == 1.0
    print(
        f"64 UAVs realtime: run {runtime['wall_s']:.1f} s, shutdown {runtime['shutdown_s']:.2f} s, "
        f"overrun {metrics['timing']['loop_overrun_ratio']:.1%}, {_skips(out)} loops skipped late "
        f"and held, {len(tree)} processes"
    )

"""Faults injected into a running ``swarm run``: a UAV killed, a UAV frozen, the run interrupted."""

from __future__ import annotations

import os
import signal
import time

import pytest
from conftest import SwarmRunner, descendants, pid_alive, wait_gone

pytestmark = pytest.mark.multiprocess


@pytest.mark.slow
def test_sigkill_of_one_uav_others_finish_and_forget_it(swarm_out: SwarmRunner) -> None:
    launcher = swarm_out(
        "run", "nav_planar_5", "--clock", "realtime", "--headless", "--duration", "25"
    )  # fmt: skip
    before = launcher.wait_loops(60)
    assert 2 in before.neighbours[-1][0], "UAV 0 should hear UAV 2 before the kill"
    victim = launcher.process.uav_pid(2)
    os.kill(victim, signal.SIGKILL)
    launcher.finish(90)
    assert "[lost] UAV 2" in launcher.stderr()
    metrics, runtime = launcher.metrics(), launcher.runtime()
    assert metrics["collisions"] == 0
    assert runtime["lost"] == [2]
    lost = [e for e in runtime["events"] if e["kind"] == "lost"]
    assert [e["uav_id"] for e in lost] == [2] and "SIGKILL" in lost[0]["detail"]
    assert runtime["processes"]["uav2"]["exit"] == -signal.SIGKILL
    for uid in (0, 1, 3, 4):
        assert runtime["processes"][f"uav{uid}"]["exit"] == 0
    # The loss is in the recording, and within the neighbour timeout (1 s) plus a loop of
    # slack every survivor has dropped UAV 2 from its table, for good.
    data = launcher.recording()
    recorded = [e for e in data.events if e["kind"] == "lost" and e["uav_id"] == 2]
    assert recorded and "SIGKILL" in recorded[0]["detail"]
    t_lost = recorded[0]["t"]
    assert len(data.loops) == 250
    for k, t in enumerate(data.t):
        if t > t_lost + 1.0 + 0.3:
            for uid, ids in data.neighbours[k].items():
                assert 2 not in ids, f"UAV {uid} still lists 2 at t={t:.1f} (lost {t_lost:.1f})"
    # The survivors flew on to the end; the dead one's samples stop.
    assert data.t[-1] == pytest.approx(25.0)
    assert set(data.neighbours[-1]) == {0, 1, 3, 4}


@pytest.mark.slow
def test_sigstop_of_one_uav_in_lockstep_is_declared_dead_and_the_run_completes(
    swarm_out: SwarmRunner,
) -> None:
    launcher = swarm_out(
        "run", "nav_3d_5", "--clock", "lockstep", "--headless", "--duration", "30",
        "--lockstep-timeout", "2",
    )  # fmt: skip
    launcher.wait_loops(40)
    frozen = launcher.process.uav_pid(3)
    os.kill(frozen, signal.SIGSTOP)
    t_frozen = time.monotonic()
    try:
        launcher.finish(90)
    finally:
        # If the launcher did not end it, it must not stay frozen behind us.
        if pid_alive(frozen):
            os.kill(frozen, signal.SIGKILL)
    assert "[dropped] UAV 3" in launcher.stderr()
    runtime = launcher.runtime()
    assert runtime["lost"] == [3], launcher.stderr()
    dropped = [e for e in runtime["events"] if e["kind"] == "dropped"]
    assert [e["uav_id"] for e in dropped] == [3]
    assert runtime["processes"]["uav3"]["exit"] == -signal.SIGKILL  # ended by the launcher
    metrics = launcher.metrics()
    assert metrics["loops"] == 300 and metrics["collisions"] == 0
    data = launcher.recording()
    assert len(data.loops) == 300
    assert set(data.neighbours[-1]) == {0, 1, 2, 4}
    # Declared dead after the 2 s timeout, not after Zenoh's 10 s lease.
    assert time.monotonic() - t_frozen < 30


def test_sigint_stops_every_process_within_3_s_and_the_recording_is_readable(
    swarm_out: SwarmRunner,
) -> None:
    launcher = swarm_out(
        "run", "nav_planar_5", "--clock", "realtime", "--headless", "--duration", "60"
    )  # fmt: skip
    launcher.wait_loops(30)
    tree = descendants(launcher.pid)
    assert len(tree) >= 8  # router, radio, recorder, 5 UAVs
    t0 = time.monotonic()
    launcher.process.signal(signal.SIGINT)
    code = launcher.wait(timeout=10)
    left = wait_gone(tree, max(0.0, 3.0 - (time.monotonic() - t0)))
    elapsed = time.monotonic() - t0
    assert left == [], f"still alive after {elapsed:.2f} s: {left}"
    assert elapsed < 3.0
    assert code == 130, launcher.stderr()
    data = launcher.recording()
    assert len(data.loops) >= 30
    assert data.positions.shape[1:] == (5, 3)
    assert list(data.loops) == list(range(data.loops[0], data.loops[0] + len(data.loops)))
    # Nothing lost: metrics.json describes the loops flown before the interrupt.
    metrics = launcher.metrics()
    assert metrics["interrupted"] is True
    assert 30 <= metrics["loops"] < 600
    assert metrics["duration_s"] == pytest.approx(metrics["loops"] * 0.1)
    assert metrics["collisions"] == 0 and metrics["uavs"] == 5
    assert metrics["timing"]["loops"] > 0 and "interrupted" in launcher.stderr()

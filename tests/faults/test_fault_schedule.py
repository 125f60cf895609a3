"""The fault schedule and the verdict on real runs: 5-UAV worlds, short, one fault each.

Each test runs ``swarm run`` with ``[[faults]]`` given by ``--set`` (as a user would in a
scenario file) and checks the exit code, ``metrics.json`` (``faults``, ``coverage``,
``aborted``), ``runtime.json`` and the recording against what happened.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from conftest import SwarmOutputs, SwarmRunner, cmdline, descendants, run_swarm, wait_gone

pytestmark = pytest.mark.multiprocess


def _run(swarm_out: SwarmRunner, *sets: str, duration: float = 15.0) -> SwarmOutputs:
    args = ["run", "nav_3d_5", "--headless", "--duration", f"{duration:g}"]
    for item in sets:
        args += ["--set", item]
    return swarm_out(*args)


def test_a_run_whose_router_stays_dead_exits_3_not_0(swarm_out: SwarmRunner) -> None:
    """The verdict check can fail: the same world without the fault exits 0 (the next test)."""
    launcher = _run(
        swarm_out,
        'faults=[{t_s=4.0, action="kill", target="router"}]',
        "supervision.max_restarts=0",
    )
    launcher.finish(90, code=3)
    metrics = launcher.metrics()
    assert metrics["aborted"] == "the router died and was not restarted"
    assert [(f["action"], f["target"], f["outcome"]) for f in metrics["faults"]] == [
        ("kill", "router", "aborted")
    ]
    assert 40 <= metrics["loops"] < 150  # what was flown, not the 150 planned
    assert "interrupted" not in metrics
    assert "infrastructure: aborted" in launcher.stderr()
    runtime = launcher.runtime()
    assert runtime["lost"] == []  # the UAVs did not die: the router did
    assert "router died and stayed dead" in runtime["infrastructure"]


def test_a_killed_radio_is_restarted_and_the_run_succeeds(swarm_out: SwarmRunner) -> None:
    launcher = _run(swarm_out, 'faults=[{t_s=4.0, action="kill", target="radio"}]')
    launcher.finish(90)
    metrics = launcher.metrics()
    assert metrics["aborted"] is None and metrics["coverage"] == 1.0
    assert metrics["collisions"] == 0
    [fault] = metrics["faults"]
    assert (fault["action"], fault["target"], fault["outcome"]) == ("kill", "radio", "recovered")
    assert fault["t_s"] == pytest.approx(4.0, abs=0.3)
    runtime = launcher.runtime()
    assert runtime["restarts"] == {"radio": 1}
    assert [p["name"] for p in runtime["restarted"]] == ["radio"]
    assert runtime["restarted"][0]["exit"] == -9
    # The new radio relays again: every UAV hears neighbours at the end.
    data = launcher.folder()
    assert all(len(ids) > 0 for ids in data.neighbours[-1].values())
    kinds = [(e["kind"], e["detail"]) for e in data.events]
    assert any(k == "fault" and "kill radio" in d for k, d in kinds), kinds
    assert any(k == "restarted" and d.startswith("radio") for k, d in kinds), kinds
    # The channel counters cover both radios: ~15 s of 5 UAVs x 4 receivers at 10 Hz.
    assert metrics["radio"]["sent"] > 0.8 * 15 * 10 * 5 * 4


def test_swarm_fault_applies_a_live_fault(swarm_out: SwarmRunner) -> None:
    # The run outlasts the test's steps (each bounded; two `swarm fault` commands and the 2 s
    # stop took longer than a 20 s run flew on a loaded machine, and a command after its end
    # finds nobody to answer), and the test ends it once the stopped UAV is resumed.
    launcher = _run(swarm_out, duration=600.0)
    deadline = time.monotonic() + 60
    line = ""
    while time.monotonic() < deadline and "[run]" not in line:
        line = launcher.stderr()
        time.sleep(0.2)
    words = line.split("[run] ", 1)[1].split()
    run_id, endpoint = words[0], words[2]
    time.sleep(5.0)  # flying
    answer = run_swarm(
        "fault", "--connect", endpoint, "--run", run_id, "stop", "uav1", "--duration", "2",
        timeout=30,
    )  # fmt: skip
    assert answer.returncode == 0, answer.stderr
    assert "stop uav1" in answer.stdout and "SIGSTOP" in answer.stdout
    bad = run_swarm("fault", "--connect", endpoint, "--run", run_id, "kill", "uav7", timeout=30)
    assert bad.returncode == 2, bad.stderr
    deadline = time.monotonic() + 60
    while "SIGCONT after 2 s" not in launcher.stderr() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert "SIGCONT after 2 s" in launcher.stderr(), launcher.stderr()
    time.sleep(1.0)  # flying again
    launcher.process.signal(signal.SIGINT)  # the checks are done: Ctrl-C ends the run
    launcher.finish(90, code=130)
    metrics = launcher.metrics()
    faults = [(f["action"], f["target"], f["outcome"], f["source"]) for f in metrics["faults"]]
    assert faults[0][:3] == ("stop", "uav1", "survived") and faults[0][3].startswith("live")
    # The frozen UAV flew no loops for ~2 s: missing, but excused by its fault (exit 0).
    assert 0.9 < metrics["coverage"] < 1.0 and metrics["collisions"] == 0
    assert len(faults) == 1  # the refused request (no UAV 7) is not a fault


def test_a_killed_recorder_loses_at_most_1_s_and_the_folder_holds_the_whole_run(
    swarm_out: SwarmRunner,
) -> None:
    launcher = _run(swarm_out, 'faults=[{t_s=5.0, action="kill", target="recorder"}]')
    launcher.finish(90)
    metrics, runtime = launcher.metrics(), launcher.runtime()
    [fault] = metrics["faults"]
    assert (fault["target"], fault["outcome"]) == ("recorder", "recovered")
    # The killed recorder's own file: readable, and it lost at most its last second.
    first = launcher.recording()
    killed_at = round(fault["t_s"] / 0.1)
    assert killed_at - 10 <= first.loops[-1] + 1 <= killed_at + 1, first.loops[-1]
    # The restarted recorder's segment and the launcher's backfill hold the rest.
    assert (launcher.out / "run-1.mcap").is_file()
    assert runtime["backfill"]["samples"] > 0
    data = launcher.folder()
    assert list(data.loops) == list(range(150))
    assert not np.isnan(data.positions).any(), "recording lost"


def test_a_killed_router_is_restarted_and_the_uavs_catch_up(swarm_out: SwarmRunner) -> None:
    """Clients reconnect by themselves; UAVs deaf meanwhile hover, then send their truth again.

    The restart waits 2 s, longer than the 1.5 s deaf timeout: on a quiet machine clients are
    back within a second of a new router, which leaves no deaf spell to check (that shorter
    outage is caught up too: ``test_a_gap_shorter_than_the_deaf_timeout_...`` in unit tests).
    """
    launcher = _run(
        swarm_out,
        'faults=[{t_s=4.0, action="kill", target="router"}]',
        "supervision.backoff_s=2.0",
    )
    launcher.finish(90)
    metrics, runtime = launcher.metrics(), launcher.runtime()
    [fault] = metrics["faults"]
    assert (fault["target"], fault["outcome"]) == ("router", "recovered")
    assert metrics["coverage"] == 1.0 and metrics["collisions"] == 0
    assert runtime["lost"] == [] and runtime["restarts"] == {"router": 1}
    assert all(runtime["processes"][f"uav{u}"]["exit"] == 0 for u in range(5))
    kinds = [e["kind"] for e in runtime["events"]]
    assert "deaf" in kinds and "resumed" in kinds, kinds
    data = launcher.folder()
    assert list(data.loops) == list(range(150))
    assert not np.isnan(data.positions).any(), "recording lost"


def test_a_frozen_radio_makes_the_uavs_hover_and_its_backlog_is_not_news(
    swarm_out: SwarmRunner,
) -> None:
    launcher = _run(swarm_out, 'faults=[{t_s=4.0, action="stop", target="radio", duration_s=3.0}]')
    launcher.finish(90)
    metrics, runtime = launcher.metrics(), launcher.runtime()
    [fault] = metrics["faults"]
    assert (fault["target"], fault["outcome"]) == ("radio", "survived")
    assert metrics["coverage"] == 1.0 and metrics["collisions"] == 0
    deaf = [e for e in runtime["events"] if e["kind"] == "deaf"]
    assert sorted(e["uav_id"] for e in deaf) == [0, 1, 2, 3, 4]
    assert all(5.0 <= e["t"] <= 6.5 for e in deaf), deaf  # 1.5 s after the last batch
    # Hovering: while deaf a UAV stays near where it turned deaf.
    data = launcher.folder()
    row = {int(k): i for i, k in enumerate(data.loops)}
    for e in deaf:
        col = data.uav_ids.index(e["uav_id"])
        k = round(e["t"] / 0.1)
        drift = np.linalg.norm(data.positions[row[k + 8], col] - data.positions[row[k], col])
        assert drift < 1.5, f"UAV {e['uav_id']} moved {drift:.2f} m while deaf"
    # The radio's backlog after SIGCONT is refused as stale, not flown on (issue: p99 2601 ms).
    assert metrics["timing"]["odom_age_p99_ms"] < 1100


def test_nothing_outlives_a_sigkilled_launcher_by_more_than_2_s(swarm_out: SwarmRunner) -> None:
    launcher = _run(swarm_out, duration=60.0)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (launcher.out / "run.mcap").exists():
        time.sleep(0.2)
    time.sleep(3.0)  # flying
    tree = descendants(launcher.pid)
    names = sorted({cmdline(p)[3] for p in tree if len(cmdline(p)) > 3})
    assert names == ["radio", "record", "router", "uav"], names
    os.kill(launcher.pid, signal.SIGKILL)
    t0 = time.monotonic()
    left = wait_gone(tree, 5.0)
    elapsed = time.monotonic() - t0
    assert left == [], f"still alive after 5 s: {[cmdline(p) for p in left]}"
    print(f"every child gone {elapsed:.2f} s after the launcher's SIGKILL")
    assert elapsed <= 2.0, f"the last child took {elapsed:.2f} s"

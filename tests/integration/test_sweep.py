"""``swarm sweep`` end to end: a small grid, an interrupt and its resume, bad input, Dask."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import run_swarm

SMALL = ["nav_planar_5", "--uavs", "3,4", "--seeds", "1-5", "--duration", "12"]


def swarm(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return run_swarm(*args, timeout=timeout)


def rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_an_interrupted_sweep_keeps_its_cells_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli", "sweep", *SMALL, "--jobs", "1", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "results.csv").exists() and len(rows(out)) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole process group
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 130, stderr
    assert "to resume" in stderr
    kept = rows(out)
    assert 2 <= len(kept) < 10
    partial = json.loads((out / "summary.json").read_text())
    assert partial["runs"] == len(kept) and not partial["complete"]

    again = swarm("sweep", *SMALL, "--jobs", "2", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert f"{len(kept)} already done, {10 - len(kept)} to fly" in again.stderr
    final = rows(out)
    keys = [(r["uavs"], r["seed"]) for r in final]
    assert sorted(keys) == sorted({(n, str(s)) for n in ("3", "4") for s in range(1, 6)})
    # The cells flown before the interrupt were kept as they were, not flown again.
    by_key = {(r["uavs"], r["seed"]): r for r in final}
    for r in kept:
        assert by_key[(r["uavs"], r["seed"])] == r
    for r in final:
        assert r["error"] == "" and r["collisions"] == "0" and r["fidelity"] == "kinematic"
        assert r["layout_seed"] == "" and float(r["wall_s"]) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == summary["cells"] == 10 and summary["complete"]
    assert set(summary["by_size"]) == {"3", "4"}
    assert (out / "sweep.png").stat().st_size > 10_000


def test_a_forest_sweep_writes_liveness_columns_and_resumes_nothing_twice(
    tmp_path: Path,
) -> None:
    out = tmp_path / "forest"
    args = ["sweep", "forest9_planar", "--uavs", "9,12", "--layouts", "3-4", "--duration", "90"]
    first = swarm(*args, "--keep-density", "--jobs", "2", "--out", str(out), "--quiet")
    assert first.returncode == 0, first.stderr
    table = rows(out)
    assert {(r["uavs"], r["layout_seed"]) for r in table} == {
        ("9", "3"), ("9", "4"), ("12", "3"), ("12", "4"),
    }  # fmt: skip
    for r in table:
        assert r["success"] == "true", r
        assert 20.0 < float(r["all_reached_at_s"]) < 90.0
        assert float(r["longest_stall_s"]) < 10.0
        assert float(r["min_pair_distance_m"]) > 0.5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success_rate"] == 1.0 and summary["failing"] == []
    ratio = summary["time_to_goal_vs_smallest"]
    assert ratio["reference_uavs"] == 9 and ratio["compared"] == 2
    # Everything is done: a second call flies nothing and changes nothing.
    second = swarm(*args, "--keep-density", "--jobs", "2", "--out", str(out))
    assert second.returncode == 0 and "4 already done, 0 to fly" in second.stderr
    assert rows(out) == table
    # Other settings in the same folder are refused, not mixed in.
    other = swarm(*args, "--out", str(out), "--quiet")
    assert other.returncode == 2 and "--out" in other.stderr and "keep_density" in other.stderr


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["nav_planar_5", "--uavs", "9-3"], "--uavs"),
        (["nav_planar_5", "--seeds", "1-x"], "--seeds"),
        (["forest9_3d", "--layouts", "4,,5"], "--layouts"),
        (["nav_planar_5", "--uavs", "0,3"], "--uavs"),
        (["nav_planar_5", "--layouts", "1-3"], "--layouts"),  # no [forest]
        (["two_swarms", "--uavs", "4,8"], "--uavs"),  # two groups
        (["nav_planar_5", "--jobs", "0"], "--jobs"),
        (["nav_planar_5", "--fidelity", "fast"], "--fidelity"),
        (["nav_planar_5", "--cluster", "localhost:8786"], "--cluster"),
    ],
)
def test_bad_input_is_exit_2_naming_the_argument(
    tmp_path: Path, args: list[str], named: str
) -> None:
    proc = swarm("sweep", *args, "--out", str(tmp_path / "x"), timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert named in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x" / "results.csv").exists()


@pytest.mark.slow
def test_a_dask_cluster_flies_the_same_cells_and_resumes(tmp_path: Path) -> None:
    import distributed  # the cluster extra (in dev)

    local, remote = tmp_path / "local", tmp_path / "remote"
    grid = ["nav_planar_5", "--uavs", "3,4", "--seeds", "1-2", "--duration", "10"]
    assert swarm("sweep", *grid, "--jobs", "2", "--out", str(local), "--quiet").returncode == 0
    # Half of it done locally first: the cluster run resumes from there.
    first = swarm("sweep", *grid[:2], "3", *grid[3:], "--jobs", "1", "--out", str(remote))
    assert first.returncode == 0, first.stderr
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        proc = swarm("sweep", *grid, "--cluster", cluster.scheduler_address, "--out", str(remote))
    finally:
        cluster.close()
    assert proc.returncode == 0, proc.stderr
    assert "2 already done, 2 to fly on tcp://" in proc.stderr
    sha = {(r["uavs"], r["seed"]): r["trajectory_sha256"] for r in rows(local)}
    assert {(r["uavs"], r["seed"]): r["trajectory_sha256"] for r in rows(remote)} == sha
    assert json.loads((remote / "summary.json").read_text())["runs"] == 4

"""``swarm sim --out`` writes the contracted metrics.json and a readable run.mcap."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from conftest import run_swarm

from swarmnet.config import load_scenario
from swarmnet.record import read_run
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"
KEYS = {
    "scenario", "seed", "uavs", "fidelity", "clock", "duration_s", "loops",
    "min_pair_distance_m", "collisions", "min_obstacle_distance_m", "obstacle_penetrations",
    "lattice", "goal", "order", "union", "connectivity", "components", "side_split",
    "trajectory_sha256", "radio", "timing",
}  # fmt: skip


def test_sim_out_writes_metrics_and_recording(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = run_swarm(
        "sim", "cylinder_3d_5", "--seed", "2", "--duration", "20", "--out", str(out), "--quiet"
    )
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) >= KEYS
    assert set(metrics["lattice"]) == {"edge_mean_m", "edge_std_m"}
    assert {"reached", "distance_spread_m"} <= set(metrics["goal"])
    assert {"sent", "delivered", "dropped_range", "dropped_loss"} <= set(metrics["radio"])
    assert metrics["radio"]["sent"] == 20 * 10 * 5 * 4  # loops x senders x receivers
    run = read_run(out / "run.mcap")
    assert run.positions.shape == (200, 5, 3)
    assert run.meta["name"] == "cylinder_3d_5" and len(run.meta["obstacles"]) == 1
    # The recording holds the very states the metrics were computed from.
    again = simulate(load_scenario(WORLDS / "cylinder_3d_5.toml", seed=2, duration_s=20))
    assert np.allclose(run.positions, again.positions)
    assert again.metrics["trajectory_sha256"] == metrics["trajectory_sha256"]


def test_plot_command_writes_figures(tmp_path: Path) -> None:
    out = tmp_path / "run"
    scenario = load_scenario(WORLDS / "gap_planar_5.toml", duration_s=15)
    from swarmnet.record import RunRecorder

    with RunRecorder(out / "run.mcap", scenario.meta()) as rec:
        simulate(scenario, recorder=rec)
    proc = run_swarm("plot", str(out))
    assert proc.returncode == 0, proc.stderr
    names = {p.name for p in out.glob("*.png")}
    assert {"trajectories_top.png", "pair_distances.png", "goal_distance.png"} <= names
    assert "trajectories_3d.png" not in names  # planar

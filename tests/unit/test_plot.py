"""Figures from a recorded run: which PNGs get written, errors, and the distance geometry."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmnet.core.types import Box, Cylinder
from swarmnet.errors import ConfigError
from swarmnet.plot import closest_obstacle_distance, obstacle_distance, pair_distances, plot_run
from swarmnet.record import RunRecorder, UavSample

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ALL_FIGURES = {
    "trajectories_top.png",
    "trajectories_3d.png",
    "pair_distances.png",
    "goal_distance.png",
    "obstacle_distance.png",
}


def write_run(
    run_dir: Path, mode: str, goal: bool = True, obstacles: bool = True, linked: bool = False
) -> None:
    """Four UAVs flying past a tree and a wall toward a goal; UAV 4 stops reporting halfway."""
    meta: dict[str, Any] = {
        "name": f"synthetic_{mode}",
        "seed": 3,
        "uavs": 4,
        "mode": mode,
        "loop_rate": 10.0,
        "uav_radius": 0.4,
        "separation_distance": 4.0,
        "goal": [30.0, 0.0, 5.0] if goal else None,
        "goal_tolerance": 2.0,
        "obstacles": [
            {"type": "cylinder", "x": 12.0, "y": 0.0, "radius": 1.0, "z_min": 0.0, "z_max": 20.0},
            {"type": "box", "center": [20.0, -6.0, 5.0], "size": [1.0, 4.0, 10.0]},
        ]
        if obstacles
        else [],
    }
    with RunRecorder(run_dir / "run.mcap", meta) as rec:
        for k in range(40):
            t = 0.1 * k
            samples = []
            for uav in range(1, 5):
                if uav == 4 and k >= 20:
                    continue
                z = 5.0 if mode == "planar" else 4.0 + 0.5 * uav
                pos = (7.0 * t, 3.0 * (uav - 2.5) + math.sin(t), z)
                samples.append(UavSample(uav, pos, (7.0, math.cos(t), 0.0), pos))
            ids = [s.uav_id for s in samples]
            # linked: everyone hears everyone, but UAV 1 stops hearing UAV 3 at loop 30.
            heard = {
                i: tuple(j for j in ids if linked and j != i and not (k >= 30 and (i, j) == (1, 3)))
                for i in ids
            }
            rec.loop(k, t, samples, heard)
    (run_dir / "metrics.json").write_text('{"min_pair_distance_m": 2.0, "collisions": 0}')


def assert_png(path: Path) -> None:
    assert path.stat().st_size > 10_000, f"{path.name} looks empty"
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_3d_run_with_goal_and_obstacles_writes_every_figure(tmp_path: Path) -> None:
    write_run(tmp_path, "3d")
    written = plot_run(tmp_path, at_loops=[0, 15, 39])
    assert {p.name for p in written} == ALL_FIGURES
    assert all(p.parent == tmp_path for p in written)
    for path in written:
        assert_png(path)


def test_planar_run_without_goal_or_obstacles_writes_only_what_applies(tmp_path: Path) -> None:
    run_dir, out = tmp_path / "run", tmp_path / "figures"
    run_dir.mkdir()
    write_run(run_dir, "planar", goal=False, obstacles=False)
    written = plot_run(run_dir, out_dir=out)
    assert {p.name for p in written} == {"trajectories_top.png", "pair_distances.png"}
    assert sorted(p.name for p in out.iterdir()) == ["pair_distances.png", "trajectories_top.png"]
    assert not list(run_dir.glob("*.png"))
    for path in written:
        assert_png(path)


def test_radio_graph_figure_when_the_recording_has_links(tmp_path: Path) -> None:
    from swarmnet.radio_figure import default_loops

    write_run(tmp_path, "3d", linked=True)
    written = plot_run(tmp_path, at_loops=[0, 15, 39])
    assert {p.name for p in written} == ALL_FIGURES | {"radio_graph.png"}
    assert_png(tmp_path / "radio_graph.png")
    # The default panels include the loop where links were lost: 20 (UAV 4 gone), or 30.
    from swarmnet.record import read_run

    assert {20, 30} & set(default_loops(read_run(tmp_path / "run.mcap")))


def test_missing_recording_is_a_config_error_naming_the_path(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=str(tmp_path / "run.mcap")):
        plot_run(tmp_path)


def test_unknown_loop_and_bad_metrics_are_config_errors(tmp_path: Path) -> None:
    write_run(tmp_path, "planar")
    with pytest.raises(ConfigError, match="at_loops: loop 99 is not in the recording"):
        plot_run(tmp_path, at_loops=[0, 99])
    (tmp_path / "metrics.json").write_text("{not json")
    with pytest.raises(ConfigError, match="metrics.json"):
        plot_run(tmp_path)


def test_missing_matplotlib_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    with pytest.raises(ConfigError, match=r'pip install "swarmnet\[plot\]"'):
        plot_run(tmp_path)


def test_obstacle_distance_geometry() -> None:
    tree = Cylinder(x=0.0, y=0.0, radius=1.0, z_min=0.0, z_max=10.0)
    points = np.array(
        [
            [3.0, 0.0, 5.0],  # beside: 2 m from the side
            [0.0, 0.0, 13.0],  # above the top cap: 3 m
            [4.0, 0.0, 14.0],  # off the rim: (3, 4) -> 5 m
            [0.5, 0.0, 5.0],  # inside: 0.5 m to the side
        ]
    )
    np.testing.assert_allclose(obstacle_distance(points, tree), [2.0, 3.0, 5.0, -0.5])
    wall = Box(center=(0.0, 0.0, 0.0), size=(2.0, 4.0, 6.0))
    points = np.array([[4.0, 0.0, 0.0], [4.0, 5.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(obstacle_distance(points, wall), [3.0, math.hypot(3, 3), -1.0])
    both = closest_obstacle_distance(np.array([[[4.0, 0.0, 5.0], [np.nan] * 3]]), [tree, wall])
    assert both[0, 0] == pytest.approx(3.0) and np.isnan(both[0, 1])


def test_pair_distances() -> None:
    positions = np.array([[[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [np.nan, 0.0, 0.0]]])
    dist, pairs = pair_distances(positions)
    assert pairs == [(0, 1), (0, 2), (1, 2)]
    assert dist[0, 0] == 5.0 and np.isnan(dist[0, 1:]).all()

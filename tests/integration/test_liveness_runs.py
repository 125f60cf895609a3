"""Liveness on whole runs (issue 12): a stalled swarm is seen as stalled, a straggler does not
hold the swarm forever, and the forest that trapped one lets all through."""

from __future__ import annotations

import math
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"

WALL_WORLD = """
description = "A wall across the way to the goal, {width} m wide."
mode = "planar"
seed = 1
duration_s = 60.0

[altitude]
min_m = 5.0
max_m = 5.0

[[groups]]
count = 6
center = [0.0, 0.0, 5.0]
spread_m = 4.0

[goal]
position = [30.0, 0.0, 5.0]
tolerance_m = 5.0

[[obstacles]]
type = "box"
center = [15.0, 0.0, 6.0]
size = [1.0, {width}, 12.0]
"""


def _fly_at_wall(tmp_path: Path, width: float) -> dict[str, object]:
    path = tmp_path / f"wall_{width:g}.toml"
    path.write_text(WALL_WORLD.format(width=width))
    return simulate(load_scenario(path)).metrics


def test_longest_stall_detects_a_swarm_held_by_a_wall_too_long_to_pass(tmp_path: Path) -> None:
    # 400 m of wall: going round it takes far longer than the run, and sliding sideways along
    # it brings the centroid no closer to the goal.
    stuck = _fly_at_wall(tmp_path, 400.0)
    goal, progress = stuck["goal"], stuck["progress"]
    assert isinstance(goal, dict) and isinstance(progress, dict)
    assert goal["all_reached_at_s"] is None
    assert set(goal["reached_at_s"].values()) == {None}
    # The wall is reached within ~10 s; from then on the swarm makes no progress.
    assert progress["longest_stall_s"] > 40.0
    # A short wall is passed: everyone arrives, and no stall comes near that.
    passed = _fly_at_wall(tmp_path, 10.0)
    goal, progress = passed["goal"], passed["progress"]
    assert isinstance(goal, dict) and isinstance(progress, dict)
    assert goal["all_reached_at_s"] is not None
    assert all(
        t is not None and t <= goal["all_reached_at_s"] for t in goal["reached_at_s"].values()
    )
    assert progress["longest_stall_s"] < 15.0


ROOM_WORLD = """
description = "One UAV shut in a room, eight outside on the way to the goal."
mode = "planar"
seed = 1
duration_s = 120.0

[altitude]
min_m = 5.0
max_m = 5.0

[[groups]]
count = 1
center = [0.0, 0.0, 5.0]
spread_m = 0.5

[[groups]]
count = 8
center = [12.0, 0.0, 5.0]
spread_m = 5.0

[goal]
position = [80.0, 0.0, 5.0]
tolerance_m = 6.0
""" + "".join(
    f"""
[[obstacles]]
type = "box"
center = [{x}, {y}, 6.0]
size = [{sx}, {sy}, 12.0]
"""
    for x, y, sx, sy in ((4.0, 0.0, 0.5, 8.5), (-4.0, 0.0, 0.5, 8.5), (0.0, 4.0, 8.5, 0.5),
                         (0.0, -4.0, 8.5, 0.5))
)  # fmt: skip


def test_the_swarm_waits_for_a_straggler_a_while_but_not_forever(tmp_path: Path) -> None:
    path = tmp_path / "room.toml"
    path.write_text(ROOM_WORLD)
    scenario = load_scenario(path)
    metrics = simulate(scenario).metrics
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
    reached = metrics["goal"]["reached_at_s"]
    shut_in, *outside = (str(u) for u in scenario.uav_ids)
    assert reached[shut_in] is None
    assert all(reached[u] is not None for u in outside)
    # They waited (the room is 12 m behind; free flight to the goal takes about 40 s) ...
    patience = scenario.swarm.cohesion.patience_s
    assert metrics["progress"]["longest_stall_s"] >= patience
    # ... but went on: all eight there within the run.
    assert max(reached[u] for u in outside) < scenario.duration_s


def test_issue_12_forest_lets_all_twelve_through() -> None:
    """``swarm sim forest9_3d --uavs 12 --set forest.layout_seed=23 --set
    groups.0.spread_m=7 --duration 150`` ended with 0 of 12 at the goal."""
    scenario = load_scenario(
        WORLDS / "forest9_3d.toml",
        uavs=12,
        duration_s=150.0,
        overrides=["forest.layout_seed=23", "groups.0.spread_m=7"],
    )
    metrics = simulate(scenario).metrics
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
    assert metrics["goal"]["reached"] == 12 and metrics["goal"]["all_reached_at_s"] is not None
    assert metrics["progress"]["longest_stall_s"] < 10.0


def test_a_planar_crowd_squeezed_between_trees_keeps_clear() -> None:
    """20 UAVs of ``swarm sweep forest9_planar --keep-density``, layout 14: at 30 s one was
    squeezed between a tree and a neighbour and came to 0.66 m of it (a collision) before
    the clearance rule (``separation.clearance_m``, docs/design.md)."""
    spread = 5.0 * math.sqrt(20 / 9)
    scenario = load_scenario(
        WORLDS / "forest9_planar.toml",
        uavs=20,
        duration_s=35.0,
        overrides=[
            "forest.layout_seed=14",
            f"groups.0.spread_m={spread:.3f}",
            f"forest.clear_m={1.6 * spread:.3f}",
        ],
    )
    metrics = simulate(scenario).metrics
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
    clearance = scenario.swarm.separation.clearance_m
    # The clearance, less what relative odometry drift takes off it (about 0.07 m, 1 sigma).
    assert metrics["min_pair_distance_m"] > clearance - 0.2

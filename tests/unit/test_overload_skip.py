"""Loops a realtime UAV skips: held when it was late, a gap when it was stopped
(``swarmnet.runtime.overload``)."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.runtime.overload import ThawWatch, guard_params, held_loops, reach_guard_for

WORLDS = Path(__file__).resolve().parents[2] / "worlds"


def test_a_resumed_process_is_told_apart_from_a_late_one() -> None:
    previous = signal.getsignal(signal.SIGCONT)
    watch = ThawWatch()
    try:
        watch.install()
        assert not watch.take()  # late, never stopped
        os.kill(os.getpid(), signal.SIGCONT)  # what the kernel sends a stopped process resumed
        assert watch.take() and watch.thaws == 1
        assert not watch.take()  # once per resumption
    finally:
        signal.signal(signal.SIGCONT, previous)


def test_skipped_loops_are_flown_holding_where_the_vehicle_was() -> None:
    scenario = load_scenario(WORLDS / "nav_3d_5.toml", duration_s=5.0)
    node = UavNode.create(scenario, scenario.uav_ids[0], ObstacleField(()))
    node.broadcast(0.0)
    node.step(0.0)  # flying: not at rest
    moved = node.vehicle.position
    assert math.hypot(*node.vehicle.velocity) > 0.0
    assert list(held_loops(node, 7, 4)) == [7, 8, 9, 10]
    assert node.vehicle.position == moved and node.vehicle.velocity == (0.0, 0.0, 0.0)


def test_the_guard_knows_every_other_uav_at_its_spawn_point() -> None:
    scenario = load_scenario(WORLDS / "nav_3d_5.toml", duration_s=5.0)
    guard = reach_guard_for(scenario, scenario.uav_ids[2])
    assert len(guard.stamps) == len(scenario.uav_ids) - 1 and not any(guard.stamps)
    assert scenario.initial_positions[0] in guard.positions
    params = guard_params(scenario)
    # 2 m/s flown by Algorithm 1 at most, with the slack; contact plus 4 sigma of odometry.
    assert params.speed_mps == 2.5
    assert 2 * scenario.uav_radius_m < params.clearance_m < 2 * scenario.uav_radius_m + 0.5

"""A UAV's step through the compiled kernel is its Python step, bit for bit (issue 13).

Along flights of several worlds (obstacles, a goal, none, planar, a crowd of 12), every UAV
decides each loop with three agents fed the same radio entries: ``SwarmAgent`` stepping with
``flocking.swarm_step`` (the reference, which flies the vehicle), ``SwarmAgent`` with a
``KernelStep`` (from its ``Neighbour`` list) and ``ColumnAgent`` with a ``KernelStep`` (from
its columns). Entries are lost at random, some come late beyond a loop (the late-data rule
widens the separation and shortens the step), some loops lag (own overrun), and every agent
steps through its reach guard; the targets, velocities and five forces are compared on their
bytes, and so are the sides kept. The kernel is the flock module built ahead of time
(``swarmnet.runtime.uav_kernel``, as a UAV process loads it) and ``step_fleet`` interpreted.
"""

from __future__ import annotations

import random
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.core.agent import SwarmAgent
from swarmnet.core.column_agent import ColumnAgent
from swarmnet.core.flocking import StepResult
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.kernel_step import KernelStep
from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.reach_guard_columns import ColumnGuard
from swarmnet.node import UavNode
from swarmnet.runtime import uav_kernel
from swarmnet.runtime.overload import reach_guard_for
from swarmnet.sim.flock_compiled import step_fleet

ROOT = Path(__file__).resolve().parents[2]

WORLDS = [
    ("forest9_3d", 12, 120, ()),  # trees, a goal, a crowd (vectorized column hearing)
    ("wall_planar_6", None, 300, ()),  # a wall across the way, planar
    ("cylinder_3d_5", None, 200, ()),
    ("boids_3d_4", None, 100, ()),  # no goal
    ("nav_3d_5", 9, 100, (
        "swarm.cohesion.patience_s=0.5", "swarm.cohesion.behind_m=0.5",
        "swarm.cohesion.progress_m=100.0",
    )),
]  # fmt: skip
"""(world, UAVs or the world's own, loops, overrides): the last marks stragglers early (no
one ever makes 100 m of progress)."""


def result_bits(r: StepResult) -> bytes:
    f = r.forces
    values = (*r.target, *r.velocity, *f.separation, *f.alignment, *f.cohesion, *f.obstacle,
              *f.navigation)  # fmt: skip
    return struct.pack(f"<{len(values)}d", *values)


def kernels() -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = [("interpreted", step_fleet)]
    built = uav_kernel.step_fleet()
    if built is not None:
        out.append(("built ahead of time", built))
    return out


def fly(world: str, uavs: int | None, overrides: tuple[str, ...], kernel: Any, loops: int) -> dict:
    """Fly the world with the reference agents, checking the kernel agents every step."""
    scenario = load_scenario(
        ROOT / "worlds" / f"{world}.toml", uavs=uavs, duration_s=loops / 10.0,
        overrides=list(overrides),
    )  # fmt: skip
    field = ObstacleField(scenario.obstacles)
    nodes = [UavNode.create(scenario, uid, field) for uid in scenario.uav_ids]
    rng = random.Random(7)
    seen = {"steps": 0, "late": 0, "sides": 0, "stalled": 0, "neighbours": 0}

    def counted(*args: Any) -> Any:
        seen["stalled"] += int(args[6].sum())  # the stalled flags the kernel was given
        return kernel(*args)

    twins: dict[int, tuple[SwarmAgent, ColumnAgent]] = {}
    for node in nodes:
        ref = node.agent
        listed = SwarmAgent(ref.uav_id, ref.params, ref.field, ref.goal, ref.altitude_limits)
        columns = ColumnAgent.like(ref)
        for agent in (listed, columns):
            agent.kernel = KernelStep(counted, agent.field, agent.goal, agent.altitude_limits)
        guard = reach_guard_for(scenario, node.uav_id)
        ref.guard = guard
        listed.guard = reach_guard_for(scenario, node.uav_id)
        columns.guard = ColumnGuard.like(reach_guard_for(scenario, node.uav_id))
        twins[node.uav_id] = (listed, columns)
    dt = scenario.swarm.loop_period_s
    for k in range(scenario.loops):
        t = k * dt
        odometry = [node.broadcast(t).odometry for node in nodes]
        for node in nodes:
            ref = node.agent
            listed, columns = twins[node.uav_id]
            entries = [o for o in odometry if o.uav_id != node.uav_id and rng.random() > 0.2]
            lateness = [rng.choice((0.0, 0.0, 0.0, 0.05, 0.25, 0.6)) for _ in entries]
            for o, late in zip(entries, lateness, strict=True):
                ref.hear(o, t, late)
                listed.hear(o, t, late)
            if entries:
                columns.hear_rows(OdometryRows.of(entries), t, np.array(lateness))
            lag = rng.choice((0.0, 0.0, 0.0, 0.3))
            for agent in (ref, listed, columns):
                agent.lag_s = lag
            own = node.odometry
            assert own is not None
            got = [listed.decide(own, t), columns.decide(own, t)]
            want = node.step(t)  # the reference agent, flying the vehicle
            for name, r in zip(("listed", "columns"), got, strict=True):
                assert result_bits(r) == result_bits(want), (world, k, node.uav_id, name)
                assert r.sides == want.sides, (world, k, node.uav_id, name)
            assert listed.sides == columns.sides == ref.sides
            seen["steps"] += 1
            seen["late"] += bool(ref.late)
            seen["sides"] += bool(want.sides)
            seen["neighbours"] += len(ref.table)
    return seen


@pytest.mark.parametrize(("world", "uavs", "loops", "overrides"), WORLDS)
def test_the_kernel_step_is_the_python_step_along_a_flight(
    world: str, uavs: int | None, loops: int, overrides: tuple[str, ...]
) -> None:
    for name, kernel in kernels():
        seen = fly(world, uavs, overrides, kernel, 40 if name == "interpreted" else loops)
        assert seen["steps"] > 0 and seen["late"] > 0 and seen["neighbours"] > 0, (name, seen)
        if world in ("forest9_3d", "wall_planar_6") and name != "interpreted":
            assert seen["sides"] > 0, seen  # steering round an obstacle was compared
        if world == "nav_3d_5" and name != "interpreted":
            assert seen["stalled"] > 0, seen


def test_a_difference_is_seen() -> None:
    """The comparison can fail: a kernel fed one neighbour shifted by an ulp differs."""
    scenario = load_scenario(ROOT / "worlds" / "nav_3d_5.toml")
    params = scenario.swarm
    goal = scenario.goal.position if scenario.goal else None
    step = KernelStep(step_fleet, None, goal, scenario.altitude)
    ids = np.array([1], np.int64)
    vel = np.array([[0.1, 0.0, 0.0]])
    stalled = np.zeros(1, bool)
    p, v = (0.0, 0.0, 5.0), (0.1, 0.0, 0.0)
    shifted = np.array([[np.nextafter(1.0, 2.0), 0.5, 0.0]])
    a = step.step(p, v, ids, np.array([[1.0, 0.5, 0.0]]), vel, stalled, params, {})
    b = step.step(p, v, ids, shifted, vel, stalled, params, {})
    assert result_bits(a) != result_bits(b)

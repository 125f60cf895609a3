"""On every world in worlds/, the batched step decides each loop what the scalar steps decided.

The scalar ``swarm sim`` (its reference engine, a SwarmAgent per UAV) flies the first 40 s of
the world (the test-time budget; every world meets its obstacles by then, which the test
checks); every loop, the inputs of its N ``swarm_step`` calls go through one
``swarm_step_batch`` and every row must equal, in its bytes, what the scalar step returned
(targets, velocities, the five forces, the sides kept).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import swarmnet.core.agent as agent_module
from swarmnet.config import load_scenario
from swarmnet.core.batch_step import NeighbourSlots, swarm_step_batch
from swarmnet.core.flocking import StepResult, swarm_step
from swarmnet.sim import simulate

WORLDS = sorted(Path(__file__).resolve().parents[2].joinpath("worlds").glob("*.toml"))


def _bits(r: StepResult) -> bytes:
    f = r.forces
    v = r.target + r.velocity + f.separation + f.alignment + f.cohesion + f.obstacle + f.navigation
    return struct.pack("21d", *v)


@pytest.mark.parametrize("world", WORLDS, ids=[w.stem for w in WORLDS])
def test_batch_step_equals_the_scalar_steps_of_a_world(
    world: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = load_scenario(str(world), duration_s=40.0)
    calls: list[tuple[tuple[Any, ...], StepResult]] = []

    def recorded(*args: Any) -> StepResult:
        result = swarm_step(*args)
        calls.append((args, result))
        return result

    monkeypatch.setattr(agent_module, "swarm_step", recorded)
    checked = {"loops": 0, "uavs": 0, "with_obstacle": 0, "sides": 0}

    def compare(_done: int, _total: int) -> None:
        assert len(calls) == len(scenario.uav_ids)
        first = calls[0][0]
        field, goal, limits, params = first[3], first[4], first[5], first[6]
        assert all(a[3] is field and a[4] == goal and a[6] == params for a, _ in calls)
        step = swarm_step_batch(
            np.array([a[0] for a, _ in calls], dtype=float),
            np.array([a[1] for a, _ in calls], dtype=float),
            NeighbourSlots.from_neighbours([a[2] for a, _ in calls]),
            field,
            goal,
            limits,
            params,
            [a[7] for a, _ in calls],
        )
        for i, (_args, scalar) in enumerate(calls):
            batched = step.result(i)
            assert _bits(batched) == _bits(scalar), (world.stem, _done, i)
            assert batched.sides == scalar.sides
            checked["with_obstacle"] += any(scalar.forces.obstacle)
            checked["sides"] += bool(scalar.sides)
        checked["uavs"] += len(calls)
        checked["loops"] += 1
        calls.clear()

    simulate(scenario, progress=compare, engine="reference")
    assert checked["loops"] == scenario.loops
    if scenario.obstacles:
        # The obstacle terms were exercised, not only the free-space forces.
        assert checked["with_obstacle"] > 0

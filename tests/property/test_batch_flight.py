"""``MultirotorBatch`` gives every UAV bit for bit what its own ``MultirotorVehicle`` gives.

A UAV process flies ``MultirotorVehicle`` (Python floats, N = 1); the simulator may fly the
same vehicles as a batch over arrays. Both must give the same bytes (a ``-0.0`` for a ``+0.0``
fails): for every world's vehicles and spawn points, for a batch of one, with wind gusts, and
through solver failures long enough to run out of plan (the braking law).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import SolverOutage

from swarmnet.config import load_scenario
from swarmnet.core.batch_flight import MultirotorBatch
from swarmnet.core.dynamics import WindParams
from swarmnet.core.flight import FlightParams, MultirotorVehicle
from swarmnet.core.types import Vec3
from swarmnet.node import make_vehicle

WORLDS = sorted((Path(__file__).resolve().parents[2] / "worlds").glob("*.toml"))


def bits(values: list[float]) -> bytes:
    """The exact bytes of some floats (tells -0.0 from +0.0)."""
    return struct.pack(f"{len(values)}d", *values)


def scalar_state(v: MultirotorVehicle) -> list[float]:
    b = v.body
    return [b.px, b.py, b.pz, b.vx, b.vy, b.vz, b.qw, b.qx, b.qy, b.qz, b.wx, b.wy, b.wz,
            *b.motors, *b.gust, *v.controller.integral, v.controller.last_thrust]  # fmt: skip


def batch_state(batch: MultirotorBatch, i: int) -> list[float]:
    return [
        *batch.position[:, i].tolist(),
        *batch.state[:, i].tolist(),
        *batch.motors[:, i].tolist(),
        *batch.gust[:, i].tolist(),
        *batch.integral[:, i].tolist(),
        float(batch.thrust[i]),
    ]


def command(start: Vec3, loop: int, i: int) -> tuple[Vec3, Vec3 | None]:
    """A swarm-like command: a moving setpoint that turns, with a hold now and then."""
    heading = 0.3 * loop + 0.7 * i
    speed = 1.0 + 0.4 * (i % 4)
    vel = (speed * math.cos(heading), speed * math.sin(heading), 0.3 * math.sin(0.5 * loop))
    target = (start[0] + 0.2 * loop * vel[0], start[1] + 0.2 * loop * vel[1], start[2] + 0.1 * i)
    if (loop + i) % 7 == 3:
        return target, None  # stop and hold
    return target, vel


def fly_both(
    scalar: list[MultirotorVehicle], batch: MultirotorBatch, starts: list[Vec3], loops: int,
    outages: tuple[SolverOutage, SolverOutage] | None = None,
) -> None:  # fmt: skip
    """Fly both sides with the same commands; compare every UAV's bytes after every loop."""
    for loop in range(loops):
        if outages is not None and loop == 2:
            for outage in outages:  # > 8 s of failed solves: the plan runs out, then brakes
                outage.fail(len(scalar) * 95)
        for i, (vehicle, start) in enumerate(zip(scalar, starts, strict=True)):
            target, vel = command(start, loop, i)
            vehicle.fly_to(target, vel)
            batch.fly_to(i, target, vel)
            vehicle.advance(0.1)
        batch.advance(0.1)
        for i, vehicle in enumerate(scalar):
            assert bits(batch_state(batch, i)) == bits(scalar_state(vehicle)), (loop, i)
        assert np.array_equal(batch.position.T, np.array([v.position for v in scalar]))


@pytest.mark.parametrize("world", WORLDS, ids=lambda p: p.stem)
def test_every_worlds_vehicles_fly_the_same_in_a_batch(world: Path) -> None:
    scenario = load_scenario(world, fidelity="multirotor")
    starts = list(scenario.initial_positions)

    def vehicles() -> list[MultirotorVehicle]:
        out = [make_vehicle(scenario, u, p) for u, p in zip(scenario.uav_ids, starts, strict=True)]
        assert all(isinstance(v, MultirotorVehicle) for v in out)
        return out  # type: ignore[return-value]

    fly_both(vehicles(), MultirotorBatch(vehicles()), starts, loops=15)


@pytest.mark.parametrize("n", [1, 5])
def test_gusty_wind_batch_of_one_and_of_five(n: int) -> None:
    params = FlightParams(wind=WindParams(steady=(2.0, -1.0, 0.3), gust_std=1.5))
    starts = [(3.0 * i, -2.0 * i, 4.0 + i) for i in range(n)]

    def vehicles() -> list[MultirotorVehicle]:
        return [MultirotorVehicle(params, s, seed=11 + i) for i, s in enumerate(starts)]

    fly_both(vehicles(), MultirotorBatch(vehicles()), starts, loops=20)


def test_solver_outage_runs_out_of_plan_the_same_in_a_batch() -> None:
    params = FlightParams()
    starts = [(0.0, 0.0, 5.0), (4.0, 1.0, 6.0)]
    a, b = SolverOutage(), SolverOutage()
    scalar = [MultirotorVehicle(params, s, seed=i, planner=a.planner) for i, s in enumerate(starts)]
    batch = MultirotorBatch(
        [MultirotorVehicle(params, s, seed=i, planner=b.planner) for i, s in enumerate(starts)]
    )
    fly_both(scalar, batch, starts, loops=110, outages=(a, b))
    assert scalar[0].mpc.failures >= 90  # the plan (8 s) ran out: the braking law flew


def test_batch_refuses_mixed_or_used_vehicles() -> None:
    v = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), seed=1)
    other = MultirotorVehicle(FlightParams(preset="fast"), (0.0, 0.0, 5.0), seed=2)
    with pytest.raises(ValueError, match="vehicles"):
        MultirotorBatch([v, other])
    v.advance(0.1)
    with pytest.raises(ValueError, match="vehicles"):
        MultirotorBatch([v])
    with pytest.raises(ValueError, match="vehicles"):
        MultirotorBatch([])

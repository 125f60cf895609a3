"""Benchmark of the flight stack (plain script): prints a markdown table.

    .venv/bin/python benchmarks/bench_flight.py [--seconds 60]

Measures: one physics step (RK4), one controller update, one MPC solve (all three axes,
median and p99, while flying a realistic swarm-like goal sequence, held goals and with the
velocity feed-forward) and the wall time per simulated second of one complete UAV at the
default rates (200 Hz physics, 10 Hz MPC).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

from swarmnet.core.dynamics import WindParams
from swarmnet.core.flight import FlightParams, MultirotorVehicle

Goals = Callable[[MultirotorVehicle, int], None]


def physics_step_us(n: int) -> float:
    uav = MultirotorVehicle(FlightParams(wind=WindParams(gust_std=1.0)), (0.0, 0.0, 5.0), 1)
    body, cmd, dt = uav.body, (760.0, 761.0, 759.0, 760.0), uav.dt
    start = time.perf_counter()
    for _ in range(n):
        body.step(cmd, dt)
    return (time.perf_counter() - start) / n * 1e6


def controller_us(n: int) -> float:
    uav = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), 1)
    ref = ((0.5, -0.2, 5.1), (1.0, 0.5, 0.0), (0.3, 0.1, 0.0), (2.0, 0.0, 0.0))
    start = time.perf_counter()
    for _ in range(n):
        uav.controller.update(uav.body, ref, 0.0, uav.dt)
    return (time.perf_counter() - start) / n * 1e6


def swarm_like_goals(uav: MultirotorVehicle, k: int) -> None:
    """A goal ~0.4 m ahead on a slowly turning course, plus an occasional big jump."""
    if k % 150 == 0:
        p = uav.position
        uav.fly_to((p[0] + 8.0 * math.cos(k), p[1] + 8.0 * math.sin(k), 5.0 + (k % 3)))
    elif k % 150 > 60:
        p, heading = uav.position, 0.01 * k
        uav.fly_to((p[0] + 0.4 * math.cos(heading), p[1] + 0.4 * math.sin(heading), p[2]))


def feedforward_goals(uav: MultirotorVehicle, k: int) -> None:
    """The swarm loop with feed-forward: fly_to(p + v dt, velocity=v), |v| <= 3 m/s, turning."""
    heading = 3.0 * math.sin(0.01 * k)  # turning at up to 0.3 rad/s
    speed = min(0.01 * k, 1.0) * (2.0 + math.cos(0.05 * k))
    # The setpoint advanced 0.1 s along the last command is where the next one starts.
    uav.fly_to(uav.setpoint, velocity=(speed * math.cos(heading), speed * math.sin(heading), 0.0))


def mpc_solve_ms(seconds: float, goals: Goals) -> list[float]:
    uav = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), 1)
    samples = []
    for k in range(round(seconds / 0.1)):
        goals(uav, k)
        start = time.perf_counter()
        uav.mpc.solve()
        samples.append((time.perf_counter() - start) * 1e3)
        for _ in range(20):  # propagate and fly the 0.1 s between solves
            uav.advance(uav.dt)
    return samples


def uav_wall_ms_per_sim_s(seconds: float, goals: Goals) -> float:
    wind = WindParams(steady=(2.0, 1.0, 0.0), gust_std=0.8)
    uav = MultirotorVehicle(FlightParams(wind=wind), (0.0, 0.0, 5.0), 1)
    start = time.perf_counter()
    for k in range(round(seconds / 0.1)):
        goals(uav, k)
        uav.advance(0.1)
    return (time.perf_counter() - start) / seconds * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    args = parser.parse_args()
    step = min(physics_step_us(20_000) for _ in range(3))
    ctrl = min(controller_us(20_000) for _ in range(3))
    print("| quantity | measured | target |")
    print("|---|---|---|")
    print(f"| physics step (RK4, plain floats) | {step:.1f} µs | ≤ 20 µs |")
    print(f"| SE(3) controller update | {ctrl:.1f} µs | – |")
    for name, goals in (("held goals", swarm_like_goals), ("feed-forward", feedforward_goals)):
        solves = sorted(mpc_solve_ms(args.seconds, goals))
        median = statistics.median(solves)
        p99 = solves[min(len(solves) - 1, int(0.99 * len(solves)))]
        wall = uav_wall_ms_per_sim_s(args.seconds, goals)
        n = len(solves)
        print(f"| MPC solve, 3 axes, {name}, median ({n} solves) | {median:.3f} ms | ≤ 0.4 ms |")
        print(f"| MPC solve, 3 axes, {name}, p99 | {p99:.3f} ms | ≤ 3 ms |")
        print(f"| one UAV, {name}, wall time per simulated s | {wall:.1f} ms | ≤ 20 ms |")
        print(f"| one UAV, {name}, CPU share of a core | {wall / 10.0:.2f} % | ≤ 2 % |")


if __name__ == "__main__":
    main()

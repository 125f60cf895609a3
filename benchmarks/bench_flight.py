"""Benchmark of the flight stack (plain script): prints a markdown table.

    .venv/bin/python benchmarks/bench_flight.py [--seconds 60] [--world forest9_3d]
        [--sim-seconds 10] [--repeat 3] [--no-profile]

Measures: one physics step (RK4), one controller update, one MPC solve (all three axes,
median and p99, while flying a realistic swarm-like goal sequence, held goals and with the
velocity feed-forward) and the wall time per simulated second of one complete UAV at the
default rates (200 Hz physics, 10 Hz MPC). Then a fleet's MPC solves as ``swarm sim`` makes
them, per loop: ``simulate()`` of ``--world``'s multirotors with every tracker solved one by
one (``MpcTracker.solve``, what a UAV process does) and all at once
(``mpc_batch.solve_all``), alternated, with OSQP's own share, the same trajectory both ways
(checked), and a cProfile of each way.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from swarmnet.core import mpc_batch, mpc_osqp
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


class Clock:
    """Seconds inside ``owner.name`` while installed (a context manager)."""

    def __init__(self, owner: type, name: str) -> None:
        self.seconds = 0.0
        self._owner, self._name = owner, name
        self._original = getattr(owner, name)

    def __enter__(self) -> Clock:
        original, clock = self._original, self

        def timed(*args: object, **kwargs: object) -> object:
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                clock.seconds += time.perf_counter() - start

        setattr(self._owner, self._name, timed)
        return self

    def __exit__(self, *_: object) -> None:
        setattr(self._owner, self._name, self._original)


def fleet_solves(world: str, seconds: float, one_by_one: bool, profile: bool) -> dict[str, float]:
    """``simulate()`` of ``world``'s multirotors for ``seconds``: per loop, µs, the MPC
    solves of the fleet (``CompiledFlight._solve``) and OSQP's own solves among them; the
    trajectory's hash. ``one_by_one``: each tracker's own ``solve`` (what a UAV process
    runs), else ``mpc_batch.solve_all``."""
    from swarmnet.config import load_scenario
    from swarmnet.sim import flight_compiled, simulate

    scenario = load_scenario(
        Path(__file__).resolve().parents[1] / "worlds" / f"{world}.toml",
        duration_s=seconds, fidelity="multirotor",
    )  # fmt: skip
    batchable = mpc_batch.batchable
    if one_by_one:
        mpc_batch.batchable = lambda _trackers: False  # type: ignore[assignment]
    profiler = cProfile.Profile() if profile else None
    try:
        with (
            Clock(flight_compiled.CompiledFlight, "_solve") as solves,
            Clock(mpc_osqp.BuiltinSolver, "solve") as osqp,
        ):
            if profiler is not None:
                profiler.enable()
            result = simulate(scenario)
            if profiler is not None:
                profiler.disable()
    finally:
        mpc_batch.batchable = batchable  # type: ignore[assignment]
    if profiler is not None:
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(14)
        how = "one by one" if one_by_one else "mpc_batch.solve_all"
        print(f"\ncProfile of simulate(), {world} multirotor {seconds:g} s, {how}:\n\n```")
        print("\n".join(line for line in text.getvalue().splitlines()[4:] if line.strip()))
        print("```\n")
    loops = scenario.loops
    return {
        "solves": solves.seconds / loops * 1e6,
        "osqp": osqp.seconds / loops * 1e6,
        "hash": result.metrics["trajectory_sha256"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    parser.add_argument("--world", default="forest9_3d", help="the fleet's world")
    parser.add_argument("--sim-seconds", type=float, default=10.0, help="the fleet's run, s")
    parser.add_argument("--repeat", type=int, default=3, help="fleet runs each way (median)")
    parser.add_argument("--no-profile", action="store_true", help="no cProfile of the fleet")
    args = parser.parse_args()
    fleet_solves(args.world, 0.5, one_by_one=False, profile=False)  # set-up, caches
    fleet: dict[bool, list[dict[str, float]]] = {True: [], False: []}
    for _ in range(args.repeat):  # alternated
        for one_by_one in (True, False):
            fleet[one_by_one].append(fleet_solves(args.world, args.sim_seconds, one_by_one, False))
    if not args.no_profile:  # passes of their own: the profiler's cost is not timed
        for one_by_one in (True, False):
            fleet_solves(args.world, args.sim_seconds, one_by_one, profile=True)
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
    hashes = {run["hash"] for runs in fleet.values() for run in runs}
    if len(hashes) != 1:
        raise AssertionError(f"the two ways flew different trajectories: {hashes}")
    for one_by_one, how in ((True, "one by one"), (False, "at once (mpc_batch)")):
        total = statistics.median(run["solves"] for run in fleet[one_by_one])
        osqp = statistics.median(run["osqp"] for run in fleet[one_by_one])
        print(
            f"| {args.world} multirotor, the fleet's MPC solves a loop, {how} "
            f"(median of {args.repeat}) | {total:.0f} µs (OSQP {osqp:.0f}, "
            f"the rest {total - osqp:.0f}) | – |"
        )


if __name__ == "__main__":
    main()

"""What the reach guard (``swarmnet.core.reach_guard``) costs a realtime UAV loop.

Plain script: ``.venv/bin/python benchmarks/bench_reach_guard.py [--uavs N] [--loops L]``.
One UAV of an N-UAV swarm on a 1.6 m grid (the spawn density of ``nav_3d_5 --uavs 96``), each
loop hearing every other UAV once (``SwarmAgent.hear``, which notes the guard) and deciding one
step (``SwarmAgent.decide``, which asks the guard), twice: without a guard (what ``swarm sim``
and lockstep run) and with one, with the data fresh (steps pass) and with it 0.8 s old (the
guard holds: the overloaded case). Prints the microseconds per loop of each, and the cProfile
table of the guarded, stale case (the guard's own lines next to Algorithm 1's).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import time

from swarmnet.core.agent import SwarmAgent
from swarmnet.core.params import SwarmParams
from swarmnet.core.reach_guard import GuardParams, ReachGuard
from swarmnet.core.types import Odometry, Vec3

PARAMS = SwarmParams()
GUARD = GuardParams(speed_mps=2.5, clearance_m=0.98)


def grid(n: int) -> list[Vec3]:
    side = math.ceil(math.sqrt(n))
    return [(1.6 * (i % side), 1.6 * (i // side), 5.0) for i in range(n)]


def fly(n: int, loops: int, guarded: bool, age_s: float) -> tuple[float, SwarmAgent]:
    """Microseconds per loop of UAV 0 hearing the N-1 others (data ``age_s`` old) and stepping."""
    spawn = grid(n)
    agent = SwarmAgent(0, PARAMS, None, (40.0, 10.0, 5.0), (2.0, 10.0))
    if guarded:
        agent.guard = ReachGuard(0, dict(enumerate(spawn)), GUARD)
    dt = PARAMS.loop_period_s
    start = time.perf_counter()
    for k in range(loops):
        t = 1.0 + k * dt
        for j in range(1, n):
            agent.hear(Odometry(j, k, t - age_s, spawn[j], (0.0, 0.0, 0.0)), t)
        agent.decide(Odometry(0, k, t, spawn[0], (0.0, 0.0, 0.0)), t)
    return (time.perf_counter() - start) / loops * 1e6, agent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=96, help="swarm size (default 96)")
    parser.add_argument("--loops", type=int, default=2000, help="loops per case (default 2000)")
    args = parser.parse_args()
    n, loops = args.uavs, args.loops
    print(f"{n} UAVs, {loops} loops, best of 3 (us per loop of one UAV: hear {n - 1}, decide)\n")
    print("| case | us / loop | steps shortened / held |")
    print("|---|---:|---:|")
    for label, guarded, age in (
        ("no guard (sim, lockstep)", False, 0.05),
        ("guard, data 0.05 s old", True, 0.05),
        ("guard, data 0.8 s old (overloaded)", True, 0.8),
    ):
        runs = [fly(n, loops, guarded, age) for _ in range(3)]
        us, agent = min(runs, key=lambda r: r[0])
        g = agent.guard
        counts = f"{g.scaled} / {g.held}" if g is not None else "-"
        print(f"| {label} | {us:.1f} | {counts} |")
    profile = cProfile.Profile()
    profile.enable()
    fly(n, loops, True, 0.8)
    profile.disable()
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(8)
    print("\ncProfile, guard with 0.8 s old data (tottime order):\n")
    print("\n".join(line for line in text.getvalue().splitlines() if line.strip())[:3000])


if __name__ == "__main__":
    main()

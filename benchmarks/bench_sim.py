"""How fast ``swarm sim`` runs: simulated seconds per wall second, and its growth with N.

    .venv/bin/python benchmarks/bench_sim.py [--repeat 3] [--fidelity kinematic]

Prints a markdown table (the README's "Benchmarks" figures come from here). One process, so
one core; the median of ``--repeat`` runs is reported to damp a noisy machine.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def timed_run(n: int | None, duration: float | None, fidelity: str) -> tuple[float, float, int]:
    """(wall seconds, simulated seconds, UAVs) for forest9_3d with ``n`` UAVs."""
    overrides = []
    if n is not None:
        # Keep the take-off density of the 9-UAV scenario: spread grows with sqrt(N).
        spread = 5.0 * math.sqrt(n / 9.0)
        overrides = [f"groups.0.spread_m={spread:.2f}", f"forest.clear_m={spread * 1.6:.2f}"]
    scenario = load_scenario(
        WORLDS / "forest9_3d.toml",
        uavs=n,
        duration_s=duration,
        fidelity=fidelity,
        overrides=overrides,
    )
    start = time.perf_counter()
    simulate(scenario)
    return time.perf_counter() - start, scenario.duration_s, len(scenario.uav_ids)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--fidelity", default="kinematic", choices=("kinematic", "multirotor"))
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 25, 50, 100])
    args = parser.parse_args()

    print(f"forest9_3d, {args.fidelity}, median of {args.repeat} runs, one process\n")
    print("| UAVs | simulated s | wall s | sim s / wall s | µs per UAV-loop |")
    print("|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        duration = None if n == 9 else 30.0
        runs = [
            timed_run(None if n == 9 else n, duration, args.fidelity) for _ in range(args.repeat)
        ]
        wall = statistics.median(r[0] for r in runs)
        sim_s, uavs = runs[0][1], runs[0][2]
        loops = sim_s * 10.0
        print(
            f"| {uavs} | {sim_s:.0f} | {wall:.2f} | {sim_s / wall:.0f}x | "
            f"{wall / (loops * uavs) * 1e6:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

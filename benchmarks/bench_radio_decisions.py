"""Link decisions per second of the vectorized radio (``swarmnet.radio.batch.decide``), one core.

Plain script: ``.venv/bin/python benchmarks/bench_radio_decisions.py [--ticks N]``. Each tick
every UAV broadcasts once and every other UAV is a receiver, so a tick is N x (N - 1) link
decisions (counted whether the pair is culled by range or decided); the swarm is a jittering
grid 15 m apart. Cases: swarm sizes with the ideal channel and a rich lossy channel, and a
large sparse swarm where the range grid culls most pairs. Best of ``--repeats`` (the machine
may be shared). Ends with a cProfile table of the rich 64-UAV case (top entries by own time).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import time

import numpy as np

from swarmnet.radio.batch import decide
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import BurstParams, DelayParams, LossParams, RadioParams

RICH = RadioParams(
    model="quadratic",
    range_m=60.0,
    duplicate_p=0.01,
    loss=LossParams(iid_p=0.05),
    burst=BurstParams(bad_fraction=0.1),
    delay=DelayParams(base_s=0.05, jitter="uniform", jitter_s=0.01, fifo=True),
)
CASES: list[tuple[str, int, RadioParams, float]] = [
    ("ideal disk 50 m", 64, RadioParams(), 15.0),
    ("quadratic + iid + bursts + jitter + FIFO + dup", 64, RICH, 15.0),
    ("ideal disk 50 m", 256, RadioParams(), 15.0),
    ("quadratic + iid + bursts + jitter + FIFO + dup", 256, RICH, 15.0),
    ("ideal disk 50 m, sparse (grid culls)", 1024, RadioParams(), 40.0),
]


def layout(n: int, spacing: float, tick: int) -> np.ndarray:
    side = math.ceil(math.sqrt(n))
    i = np.arange(n)
    return np.stack(
        [spacing * (i % side) + np.sin(0.05 * tick + i), spacing * (i // side), 10.0 + np.cos(i)],
        axis=1,
    )


def one_run(n: int, params: RadioParams, spacing: float, ticks: int) -> tuple[float, int]:
    """CPU seconds of ``ticks`` ticks of decisions and the decisions made."""
    channel = RadioChannel(params, seed=1)
    ids = list(range(n))
    frames = [layout(n, spacing, k) for k in range(ticks)]
    start = time.process_time()
    for k, pos in enumerate(frames):
        decide(channel, np.full(n, 0.1 * k), ids, [k] * n, pos, ids, pos)
    return time.process_time() - start, ticks * n * (n - 1)


def profile_table(ticks: int, top: int = 12) -> str:
    profiler = cProfile.Profile()
    profiler.enable()
    one_run(64, RICH, 15.0, ticks)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=200, help="ticks per repeat (default 200)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"best of {args.repeats} repeats; CPU time of this process (one core)\n")
    print("| case | UAVs | decisions / tick | µs / tick | M decisions / s |")
    print("|---|---:|---:|---:|---:|")
    for name, n, params, spacing in CASES:
        ticks = max(5, args.ticks * 64 // n)
        runs = [one_run(n, params, spacing, ticks) for _ in range(args.repeats)]
        best = min(cpu for cpu, _ in runs)
        decisions = runs[0][1]
        per_tick = best / ticks * 1e6
        print(
            f"| {name} | {n} | {n * (n - 1):,} | {per_tick:,.0f} | {decisions / best / 1e6:.2f} |"
        )
    print("\ncProfile, rich channel, 64 UAVs (top entries by own time):\n")
    print(profile_table(args.ticks))


if __name__ == "__main__":
    main()

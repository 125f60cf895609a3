"""The streaming evaluation at scale: time per loop and peak memory for N UAVs x 600 loops.

    .venv/bin/python benchmarks/bench_evaluator.py [--sizes 100 1000 5000] [--loops 600]
        [--profile 1000]

Each size runs in its own child process, so its peak RSS (``ru_maxrss``) is its own. The
trajectory is synthetic (the evaluation does not care who flew it): ``nav_3d_5`` with N UAVs
at its take-off density (spread grown with sqrt(N)), all flying at 1 m/s towards the goal
with a small deterministic wobble, so pairs, lattice edges and radio links are those of a
flock. Prints a markdown table; "dense" is what the whole-trajectory evaluation
(``compute_metrics`` with every pair's distance over the run and the (T, N, N) reach graphs)
would have to hold, for comparison. ``--profile N`` ends with the cProfile table (by own
time) of the evaluation of N UAVs, in this process.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import pstats
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

WORLD = Path(__file__).resolve().parents[1] / "worlds" / "nav_3d_5.toml"


def one(n: int, loops: int) -> dict[str, float]:
    """Evaluate one synthetic run in this process; figures as a dict."""
    from swarmnet.config import load_scenario
    from swarmnet.evaluator import Evaluator

    dt = 0.1
    spread = 5.0 * math.sqrt(n / 9.0)
    sc = load_scenario(
        WORLD, uavs=n, duration_s=loops * dt, overrides=[f"groups.0.spread_m={spread:.2f}"]
    )
    assert sc.goal is not None
    p = np.array(sc.initial_positions, dtype=float)
    heading = np.asarray(sc.goal.position) - p.mean(axis=0)
    heading /= np.linalg.norm(heading)
    phase = np.arange(n) * 0.7
    ev = Evaluator(sc)
    counts = np.zeros(n, dtype=np.int32)
    start = time.perf_counter()
    for k in range(sc.loops):
        v = heading + 0.05 * np.stack([np.sin(phase + 0.1 * k), np.cos(phase + 0.13 * k),
                                       np.zeros(n)], axis=1)  # fmt: skip
        p = p + v * dt
        ev.loop(k, (k + 1) * dt, sc.uav_ids, p, v, counts)
    looped = time.perf_counter() - start
    metrics = ev.finish()
    finished = time.perf_counter() - start - looped
    return {
        "uavs": n,
        "loops": sc.loops,
        "ms_per_loop": looped / sc.loops * 1e3,
        "finish_s": finished,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "dense_gb": (sc.loops * n * (n - 1) / 2 * 8 + sc.loops * n * n) / 1e9,
        "collisions": metrics["collisions"],
        "components": metrics["components"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 5000])
    parser.add_argument("--loops", type=int, default=600)
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--profile", type=int, nargs="*", default=[], metavar="N",
                        help="also profile the evaluation of N UAVs (cProfile)")  # fmt: skip
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(one(args.child, args.loops)))
        return
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"nav_3d_5 synthetic flock, {args.loops} loops, one process per size (load {load})\n")
    print("| UAVs | ms per loop | finish s | peak RSS MB | dense evaluation would hold |")
    print("|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        cmd = [sys.executable, __file__, "--child", str(n), "--loops", str(args.loops)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=3600)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(
            f"| {r['uavs']} | {r['ms_per_loop']:.1f} | {r['finish_s']:.2f} | "
            f"{r['peak_rss_mb']:.0f} | {r['dense_gb']:.2f} GB |",
            flush=True,
        )
    for n in args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        one(n, args.loops)
        profiler.disable()
        buf = io.StringIO()
        pstats.Stats(profiler, stream=buf).sort_stats("tottime").print_stats(15)
        print(f"\ncProfile of the evaluation of {n} UAVs, {args.loops} loops (by own time):\n")
        print("```")
        print(buf.getvalue().strip())
        print("```")


if __name__ == "__main__":
    main()

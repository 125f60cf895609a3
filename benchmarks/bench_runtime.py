"""Benchmark of the distributed runtime: N UAV processes in realtime on this machine.

For each swarm size, runs ``swarm run nav_3d_5 --uavs N --clock realtime --headless`` (one OS
process per UAV, plus router, radio, recorder) and reports, as a markdown table:

- CPU use while flying: the CPU time of every process of the run (from ``/proc``), sampled
  once the swarm is airborne and again near the end, divided by the wall time in between
  (in cores; this machine has ``os.cpu_count()``);
- CPU use overall: the run's total CPU time (``RUSAGE_CHILDREN``, start-up included) / wall;
- loop overrun ratio and odometry age p50/p99 (``metrics.json``'s ``timing``).

Usage: ``.venv/bin/python benchmarks/bench_runtime.py [--uavs 10 30 50] [--duration 30]
[--fidelity kinematic]``. Linux only (reads ``/proc``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TICKS = os.sysconf("SC_CLK_TCK")


def descendants(pid: int) -> list[int]:
    out, stack = [], [pid]
    while stack:
        parent = stack.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            out += [int(c) for c in children]
            stack += [int(c) for c in children]
    return out


def cpu_seconds(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / TICKS


def recorded_loops(mcap: Path) -> int:
    from swarmnet.errors import ConfigError
    from swarmnet.record import read_run

    try:
        return len(read_run(mcap).loops) if mcap.exists() else 0
    except ConfigError:
        return 0


def bench(
    n: int, duration: float, fidelity: str, out: Path, extra: tuple[str, ...] = ()
) -> dict[str, float | None]:
    """One run; ``extra`` is added to its command line (``--insecure``, say)."""
    spread = max(5.0, 2.0 * n ** (1 / 3) * 1.5)
    argv = [
        sys.executable, "-m", "cli", "run", "nav_3d_5", "--uavs", str(n), "--clock", "realtime",
        "--headless", "--fidelity", fidelity, "--duration", f"{duration:g}",
        "--set", f"groups.0.spread_m={spread:.1f}", "--out", str(out), *extra,
    ]  # fmt: skip
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True,
    )  # fmt: skip
    try:
        loop_rate = 10.0
        deadline = time.monotonic() + 120
        while recorded_loops(out / "run.mcap") < 2 * loop_rate and time.monotonic() < deadline:
            if proc.poll() is not None:
                break
            time.sleep(0.5)
        pids = descendants(proc.pid)
        c0, w0 = cpu_seconds([proc.pid, *pids]), time.monotonic()
        time.sleep(max(1.0, duration - 2 * 2.0 - 1.0))
        c1, w1 = cpu_seconds([proc.pid, *pids]), time.monotonic()
        _, stderr = proc.communicate(timeout=duration + 120)
    finally:
        if proc.poll() is None:
            for pid in [proc.pid, *descendants(proc.pid)]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            proc.wait(timeout=10)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"swarm run exited {proc.returncode}: {stderr.decode()[-2000:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    runtime = json.loads((out / "runtime.json").read_text())
    total_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    timing = metrics["timing"]
    return {
        "uavs": n,
        "processes": len(runtime["processes"]),
        "flight_cores": (c1 - c0) / (w1 - w0),
        "overall_cores": total_cpu / wall,
        "wall_s": wall,
        "overrun": timing["loop_overrun_ratio"],
        "age_p50": timing["odom_age_p50_ms"],
        "age_p99": timing["odom_age_p99_ms"],
        "lost": len(runtime["lost"]),
        "missing": runtime["missing_samples"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, nargs="+", default=[10, 30, 50])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--fidelity", choices=("kinematic", "multirotor"), default="kinematic")
    args = parser.parse_args()
    rows = []
    for n in args.uavs:
        with tempfile.TemporaryDirectory(prefix=f"bench_runtime_{n}_") as tmp:
            rows.append(bench(n, args.duration, args.fidelity, Path(tmp) / "run"))
        print(f"done: {n} UAVs", file=sys.stderr, flush=True)
    cores = os.cpu_count()
    print(
        f"\n`swarm run nav_3d_5 --uavs N --clock realtime --fidelity {args.fidelity}`, "
        f"{args.duration:g} s simulated at 10 Hz, radio 100 Hz, {cores} cores\n"
    )
    print("| UAVs | processes | CPU flying (cores) | CPU overall (cores) | loop overrun | "
          "odom age p50 (ms) | odom age p99 (ms) | lost | missing samples |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['uavs']} | {r['processes']} | {r['flight_cores']:.2f} | "
            f"{r['overall_cores']:.2f} | {100 * (r['overrun'] or 0):.2f} % | "
            f"{r['age_p50'] or float('nan'):.1f} | {r['age_p99'] or float('nan'):.1f} | "
            f"{r['lost']} | {r['missing']} |"
        )


if __name__ == "__main__":
    main()

"""Part 3 of ``bench_uav_cpu.py``: a real ``swarm run``, its CPU by process class and by thread.

``swarm run nav_3d_5 --uavs N`` realtime, headless, sampled from ``/proc`` between the swarm
being airborne and well before the end (``real_run``); printed as one line of cores by process
class and a table of the UAV processes' threads and of each service, per UAV-loop
(``real_report``).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from bench_runtime import (
    ROOT,
    cpu_seconds,
    descendants,
    kill_run,
    process_class,
    recorded_loops,
)
from uav_cpu_threads import ThreadSample, by_thread_group, thread_samples


@dataclass(frozen=True)
class RealRun:
    """Part 3's figures: cores by process class while flying, µs of UAV CPU per UAV-loop, the
    radio's µs per tick, the counters of the UAV processes' threads by ``thread_group`` and of
    each service's process (all its threads), over ``loops`` UAV-loops of wall time, and the
    run's own loop overrun and odometry age p99 (``metrics.json``)."""

    cores: dict[str, float]
    uav_us: float
    radio_us_per_tick: float | None
    threads: dict[str, ThreadSample]
    services: dict[str, ThreadSample]
    loops: float
    overrun: float | None
    age_p99_ms: float | None


def real_run(n: int, duration: float, extra: tuple[str, ...] = ()) -> RealRun:
    """A realtime ``swarm run`` of ``n`` UAVs, sampled between airborne and near the end."""
    out = Path(tempfile.mkdtemp(prefix="bench_uav_cpu-"))
    spread = max(5.0, 2.0 * n ** (1 / 3) * 1.5)
    argv = [
        sys.executable, "-m", "cli", "run", "nav_3d_5", "--uavs", str(n), "--clock", "realtime",
        "--headless", "--duration", f"{duration:g}", "--set", f"groups.0.spread_m={spread:.1f}",
        "--out", str(out), *extra,
    ]  # fmt: skip
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while recorded_loops(out / "run.mcap") < 20 and time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"swarm run exited {proc.returncode} before flying")
            time.sleep(0.5)
        pids = descendants(proc.pid)
        classes: dict[str, list[int]] = defaultdict(list)
        for pid in pids:
            classes[process_class(pid)].append(pid)
        c0 = {name: cpu_seconds(group) for name, group in classes.items()}
        t0 = thread_samples(pids)
        w0 = time.monotonic()
        time.sleep(max(1.0, duration / 2.0))  # well before the end, also on a loaded machine
        c1 = {name: cpu_seconds(group) for name, group in classes.items()}
        t1 = thread_samples(pids)
        wall = time.monotonic() - w0
        proc.wait(timeout=duration + 120)
        timing: dict[str, float] = {}
        with contextlib.suppress(OSError, ValueError):
            timing = json.loads((out / "metrics.json").read_text()).get("timing", {})
    finally:
        kill_run(proc)
        shutil.rmtree(out, ignore_errors=True)  # the run folder (recording, logs): not kept
    loops = wall * 10.0 * n
    uavs = set(classes["uav"])
    services: dict[str, ThreadSample] = {}
    for key, after in t1.items():
        name = process_class(key[0]) if key[0] not in uavs else "uav"
        if key in t0 and key[0] not in uavs:
            cls = next((c for c, group in classes.items() if key[0] in group), name)
            delta = after.minus(t0[key])
            services[cls] = services[cls].plus(delta) if cls in services else delta
    threads = by_thread_group({k: v for k, v in t0.items() if k[0] in uavs},
                              {k: v for k, v in t1.items() if k[0] in uavs})  # fmt: skip
    return RealRun(
        cores={name: (c1[name] - c0[name]) / wall for name in classes},
        uav_us=(c1["uav"] - c0["uav"]) / loops * 1e6,
        radio_us_per_tick=(c1["radio"] - c0["radio"]) / (wall * 100.0) * 1e6
        if "radio" in classes
        else None,
        threads=threads,
        services=services,
        loops=loops,
        overrun=timing.get("loop_overrun_ratio"),
        age_p99_ms=timing.get("odom_age_p99_ms"),
    )


def real_report(n: int, duration: float) -> None:
    """Part 3 for ``n`` UAVs, printed: CPU by process class, then by UAV thread and service."""
    load = os.getloadavg()[0]
    run = real_run(n, duration)
    radio = f", radio {run.radio_us_per_tick:,.0f} µs per tick" if run.radio_us_per_tick else ""
    overrun = f"{run.overrun:.2%}" if run.overrun is not None else "-"
    age = f"{run.age_p99_ms:.0f} ms" if run.age_p99_ms is not None else "-"
    print(f"\nswarm run, {n} UAVs, realtime, load average {load:.1f} before; loop overrun "
          f"{overrun}, odometry age p99 {age}; UAV processes {run.uav_us:,.0f} µs of CPU per "
          f"UAV-loop{radio}; cores: " + ", ".join(
              f"{name} {value:.2f}" for name, value in sorted(run.cores.items())))  # fmt: skip
    print(thread_table(run))


def thread_table(run: RealRun) -> str:
    """The UAV processes' threads and the services, per UAV-loop: CPU in user / kernel mode,
    voluntary (it waited) and involuntary (preempted) context switches, time waiting in the
    run queue for a CPU (``schedstat``)."""
    rows = [
        "| thread (UAV processes) or service | user µs | kernel µs | voluntary switches | "
        "involuntary switches | run-queue wait µs |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    total = None
    named = [*sorted(run.threads.items()), *((f"service: {k}", v)
             for k, v in sorted(run.services.items()))]  # fmt: skip
    for name, t in named:
        if not name.startswith("service"):
            total = t if total is None else total.plus(t)
        rows.append(_thread_row(name, t, run.loops))
    if total is not None:
        rows.insert(2 + len(run.threads), _thread_row("**all UAV threads**", total, run.loops))
    return "\n".join(rows)


def _thread_row(name: str, t: ThreadSample, loops: float) -> str:
    per = 1e6 / loops
    return (f"| {name} | {t.user_s * per:,.0f} | {t.sys_s * per:,.0f} | "
            f"{t.voluntary / loops:.2f} | {t.involuntary / loops:.2f} | "
            f"{t.wait_s * per:,.0f} |")  # fmt: skip

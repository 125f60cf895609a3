"""Benchmark of the distributed runtime: N UAV processes in realtime on this machine.

For each swarm size, runs ``swarm run nav_3d_5 --uavs N --clock realtime --headless`` (one OS
process per UAV, plus router, radio, recorder) and reports, as a markdown table:

- CPU use while flying: the CPU time of every process of the run (from ``/proc``), sampled
  once the swarm is airborne and again near the end, divided by the wall time in between
  (in cores; this machine has ``os.cpu_count()``);
- CPU use overall: the run's total CPU time (``RUSAGE_CHILDREN``, start-up included) / wall;
- CPU per process class while flying (UAV processes together, radio, router, recorder,
  launcher);
- how long each class's threads stood runnable without a CPU while flying (ms per second,
  ``/proc/<pid>/task/<tid>/schedstat``): the wait of a radio or router that serves every UAV
  shows whether the scheduler serves it when it wakes (docs/runtime.md "Priorities");
- loop overrun ratio and odometry age p50/p99 (``metrics.json``'s ``timing``), collisions,
  penetrations, UAVs lost, and the machine's load average (it is shared);
- the exit code, and for a run that failed why (the launcher's infrastructure failures,
  children it had to signal at the end);
- how fast the host itself was, to tell a bad run from a slow host (issue 13: the 64-UAV runs
  of the same code were bimodal on a quiet machine): a fixed pure-Python workload
  (:func:`calibrate`, the interpreter work a UAV loop is made of) timed alone just before and
  just after the run, µs of CPU and of wall time (the best of a few repeats), and the
  hypervisor's steal time over the measured part of the run (``/proc/stat``'s ``steal``
  column, in cores: time a virtual CPU was ready but the host ran something else).

``--tree PATH`` runs another checkout's ``swarm`` (its own ``.venv``) with this script, so
main and a branch alternate under the same measurement.

Usage: ``.venv/bin/python benchmarks/bench_runtime.py [--uavs 10 30 50] [--duration 30]
[--fidelity kinematic] [--repeats 1] [--tree PATH]``. Linux only (reads ``/proc``).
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
from typing import Any

import numpy as np
from host_speed import calibrate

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


def kill_run(proc: subprocess.Popen[Any]) -> None:
    """A run still going when its benchmark stops (an error, Ctrl-C): SIGKILL it and everything
    it started, and wait for it (bounded)."""
    if proc.poll() is None:
        for pid in [proc.pid, *descendants(proc.pid)]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=10)


def cpu_by_pid(pids: list[int]) -> dict[int, float]:
    """CPU seconds (user + system) of each process still there."""
    out = {}
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[pid] = (int(fields[11]) + int(fields[12])) / TICKS  # utime, stime
    return out


def wait_by_pid(pids: list[int]) -> dict[int, float]:
    """Seconds each process's threads together stood runnable without a CPU (the second field
    of ``/proc/<pid>/task/<tid>/schedstat``, summed over the threads still there)."""
    out = {}
    for pid in pids:
        total = 0
        try:
            for task in Path(f"/proc/{pid}/task").iterdir():
                with contextlib.suppress(OSError, IndexError, ValueError):
                    total += int((task / "schedstat").read_text().split()[1])
        except OSError:
            continue
        out[pid] = total / 1e9
    return out


def cpu_seconds(pids: list[int]) -> float:
    return sum(cpu_by_pid(pids).values())


def machine_busy_s() -> float:
    """CPU seconds the whole machine spent busy since boot, all cores (``/proc/stat``)."""
    fields = [int(f) for f in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle, iowait
    return (sum(fields[:8]) - idle) / TICKS


def machine_steal_s() -> float:
    """CPU seconds the hypervisor took from this machine's virtual CPUs since boot, all cores
    (``/proc/stat``'s eighth column, ``steal``)."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    return int(fields[7]) / TICKS if len(fields) > 7 else 0.0


def used_between(a: dict[int, float], b: dict[int, float], pids: list[int]) -> float:
    """CPU seconds ``pids`` used from sample ``a`` to ``b`` (only those alive at both)."""
    return sum(b[p] - a[p] for p in pids if p in a and p in b)


def python_of(tree: Path) -> str:
    """``tree``'s virtualenv interpreter (this one's for this checkout)."""
    if tree.resolve() == ROOT.resolve():
        return sys.executable
    return str(tree / ".venv" / "bin" / "python")


def process_class(pid: int) -> str:
    """What a process of the run is: ``uav``, ``radio``, ``router``, ``record``, ... (the
    ``swarm`` subcommand of its command line), ``other`` for anything else."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "gone"
    if len(argv) > 3 and argv[1] == b"-m" and argv[2] == b"cli":
        return argv[3].decode()
    return "other"


AIRBORNE_WAIT_S = 15.0
"""How long after the last UAV process appeared the flight counts as airborne if the recording
shows no 2 s of loops yet (a 64-UAV launch took 13-15 s from ``swarm run`` to the first loop,
session 12, most of it the processes' imports)."""


def recorded_loops(mcap: Path) -> int:
    from swarmnet.errors import ConfigError
    from swarmnet.record import read_run

    try:
        return len(read_run(mcap).loops) if mcap.exists() else 0
    except ConfigError:
        return 0


Sample = tuple[dict[int, float], float, float, float, dict[int, float]]
"""CPU seconds by pid, the machine's busy and steal seconds, ``time.monotonic()``, seconds
runnable without a CPU by pid."""


def sample(pids: list[int]) -> Sample:
    return (
        cpu_by_pid(pids),
        machine_busy_s(),
        machine_steal_s(),
        time.monotonic(),
        wait_by_pid(pids),
    )


def host_during(
    seconds: float, pids: list[int], every_s: float = 1.0
) -> tuple[list[float], Sample]:
    """Sleep ``seconds``, timing ``_calibration_work`` (CPU µs, best of 3) every ``every_s``
    meanwhile: the core's speed while the run flies (~1 % of one core; the run's processes
    pollute the caches, so it reads higher than alone, the same way in every run). Also the
    last :func:`sample` of ``pids`` taken while all of them were alive: on a loaded machine
    the recording (by which the end is planned) lags, and a sample after the run's end would
    count none of its processes (the last one with 90 % of them still there)."""
    out: list[float] = []
    end = time.monotonic() + seconds
    last = sample(pids)
    alive = len(last[0])
    while True:
        left = end - time.monotonic()
        if left <= 0.0:
            return out, last
        time.sleep(min(every_s, left))
        now = sample(pids)
        if len(now[0]) < 0.9 * alive:
            return out, last  # the run is ending: keep the sample before
        last = now
        if end - time.monotonic() > 0.05:
            out.append(calibrate(3)[0])


def bench(
    n: int,
    duration: float,
    fidelity: str,
    out: Path,
    extra: tuple[str, ...] = (),
    tree: Path = ROOT,
) -> dict[str, Any]:
    """One run of ``tree``'s ``swarm``; ``extra`` is added to its command line (``--insecure``,
    say).

    A run that fails (exit 3: truth samples missing, a service dead) is a row too, with
    ``reason`` saying why (``metrics.json``'s ``infrastructure``, the children the launcher had
    to signal at the end); only a run that leaves no report at all has no figures."""
    spread = max(5.0, 2.0 * n ** (1 / 3) * 1.5)
    argv = [
        python_of(tree), "-m", "cli", "run", "nav_3d_5", "--uavs", str(n), "--clock", "realtime",
        "--headless", "--fidelity", fidelity, "--duration", f"{duration:g}",
        "--set", f"groups.0.spread_m={spread:.1f}", "--out", str(out), *extra,
    ]  # fmt: skip
    load = os.getloadavg()[0]  # before the run: the others' share (the run's own comes on top)
    host_before = calibrate()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.Popen(
        argv, cwd=tree, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True,
    )  # fmt: skip
    try:
        loop_rate = 10.0
        deadline = time.monotonic() + 120
        pids: list[int] = []
        all_seen: float | None = None
        airborne = "never"
        while time.monotonic() < deadline and proc.poll() is None:
            # Airborne: every UAV process seen and 2 s of loops recorded. On a slow or loaded
            # host the recording can show no loop until the flight is nearly over, and the
            # samples would then come after the run's end and count none of its processes;
            # so AIRBORNE_WAIT_S after the last UAV appeared it counts as airborne anyway.
            pids = [proc.pid, *descendants(proc.pid)]
            uavs = sum(1 for p in pids if process_class(p) == "uav")
            if uavs >= n:
                all_seen = time.monotonic() if all_seen is None else all_seen
                if recorded_loops(out / "run.mcap") >= 2 * loop_rate:
                    airborne = "recorded"
                    break
                if time.monotonic() - all_seen > AIRBORNE_WAIT_S:
                    airborne = "timed"
                    break
            time.sleep(0.5)
        classes: dict[str, list[int]] = {"launcher": [proc.pid]}
        for pid in pids[1:]:
            classes.setdefault(process_class(pid), []).append(pid)
        # The flight is this far along (the recorder lags ~1 s): measure until ~3 s before
        # its end, while every process is still there.
        left = duration - recorded_loops(out / "run.mcap") / loop_rate - 3.0
        a, m0, s0, w0, qa = sample(pids)
        during, (b, m1, s1, w1, qb) = host_during(max(1.0, left), pids)
        _, stderr = proc.communicate(timeout=duration + 120)
    finally:
        kill_run(proc)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    host_after = calibrate()
    row: dict[str, Any] = {
        "uavs": n,
        "exit": proc.returncode,
        "load": load,
        "host_cpu_us": (host_before[0], host_after[0]),
        "host_wall_us": (host_before[1], host_after[1]),
        "host_memory_us": (host_before[2], host_after[2]),
        "steal_cores": (s1 - s0) / (w1 - w0),
        "host_during_us": (min(during), float(np.median(during))) if during else (0.0, 0.0),
        "flight_cores": used_between(a, b, pids) / (w1 - w0),
        "other_cores": (m1 - m0 - used_between(a, b, pids)) / (w1 - w0),
        "overall_cores": ((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime))
        / wall,
        "wall_s": wall,
        "airborne": airborne,
        **{
            f"cores_{name}": used_between(a, b, group) / (w1 - w0)
            for name, group in classes.items()
        },
        # Runnable without a CPU, ms per second of flight: for a class of one process (the
        # radio, the router), how long its threads queued for a CPU each second.
        **{
            f"wait_{name}": 1e3 * used_between(qa, qb, group) / (w1 - w0)
            for name, group in classes.items()
        },
    }
    try:
        metrics = json.loads((out / "metrics.json").read_text())
        runtime = json.loads((out / "runtime.json").read_text())
    except (OSError, ValueError):
        # No report at all: the row says why from the run's own last words.
        lines = stderr.decode(errors="replace").strip().splitlines()
        row["reason"] = lines[-1] if lines else f"exit {proc.returncode}, no report"
        return row
    timing = metrics["timing"]
    # Routers always end on the launcher's SIGTERM (launch_stop); anyone else should not.
    signalled = sorted(
        name for name, p in runtime["processes"].items() if p["signals"] and "router" not in name
    )
    reasons = list(metrics.get("infrastructure") or [])
    if signalled:
        reasons.append(f"signalled at the end: {', '.join(signalled)}")
    row.update(
        processes=len(runtime["processes"]),
        overrun=timing["loop_overrun_ratio"],
        age_p50=timing["odom_age_p50_ms"],
        age_p99=timing["odom_age_p99_ms"],
        lost=len(runtime["lost"]),
        missing=runtime["missing_samples"],
        collisions=metrics.get("collisions"),
        penetrations=metrics.get("obstacle_penetrations"),
        reason="; ".join(reasons),
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, nargs="+", default=[10, 30, 50])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--fidelity", choices=("kinematic", "multirotor"), default="kinematic")
    parser.add_argument("--repeats", type=int, default=1, help="runs per swarm size")
    parser.add_argument("--keep", type=Path, help="keep each run's folder under this one")
    parser.add_argument(
        "--tree", type=Path, default=ROOT, help="the checkout whose swarm runs (its .venv)"
    )
    args = parser.parse_args()
    tree = args.tree.resolve()
    rows = []
    for n in args.uavs:
        for i in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix=f"bench_runtime_{n}_") as tmp:
                out = Path(tmp) / "run"
                if args.keep is not None:
                    out = args.keep / f"{args.fidelity}-{n}-{i}-{int(time.time())}"
                rows.append(bench(n, args.duration, args.fidelity, out, tree=tree))
            print(f"done: {n} UAVs: {rows[-1]}", file=sys.stderr, flush=True)
    cores = os.cpu_count()
    print(
        f"\n`swarm run nav_3d_5 --uavs N --clock realtime --fidelity {args.fidelity}`, "
        f"{args.duration:g} s simulated at 10 Hz, radio 100 Hz, {cores} cores (shared machine: "
        "others = CPU of everything else on it while flying; load average = the 1-minute "
        "figure just before the run; host = a fixed Python workload's CPU µs, best of 7, "
        "just before / just after the run, and best / median of its timings every second while "
        "flying; a 32 MB memory read's wall µs before / after; steal = the hypervisor's, while "
        "flying)" + ("" if tree == ROOT else f"; tree {tree}") + "\n"
    )
    print("| UAVs | exit | CPU flying (cores) | UAV | radio | router | recorder | launcher | "
          "loop overrun | "
          "odom age p50 / p99 (ms) | collisions | penetrations | lost | others (cores) | "
          "load avg before | host µs before / after | host µs flying, best / median | "
          "memory µs before / after | steal (cores) | "
          "runnable ms/s: UAVs / radio / router / recorder / launcher | "
          "why it failed |")  # fmt: skip
    print("|" + "---:|" * 20 + "---|")
    for r in rows:
        overrun = f"{100 * r['overrun']:.2f} %" if r.get("overrun") is not None else "-"
        p50, p99 = (r.get(k) for k in ("age_p50", "age_p99"))
        ages = f"{p50:.0f} / {p99:.0f}" if p50 is not None and p99 is not None else "-"
        print(
            f"| {r['uavs']} | {r['exit']} | {r['flight_cores']:.2f} | "
            f"{r.get('cores_uav', 0):.2f} | {r.get('cores_radio', 0):.2f} | "
            f"{r.get('cores_router', 0):.2f} | {r.get('cores_record', 0):.2f} | "
            f"{r.get('cores_launcher', 0):.2f} | "
            f"{overrun} | {ages} | {r.get('collisions', '-')} | {r.get('penetrations', '-')} | "
            f"{r.get('lost', '-')} | {r['other_cores']:.2f} | {r['load']:.1f} | "
            f"{r['host_cpu_us'][0]:,.0f} / {r['host_cpu_us'][1]:,.0f} | "
            f"{r['host_during_us'][0]:,.0f} / {r['host_during_us'][1]:,.0f} | "
            f"{r['host_memory_us'][0]:,.0f} / {r['host_memory_us'][1]:,.0f} | "
            f"{r['steal_cores']:.3f} | "
            + " / ".join(
                f"{r.get('wait_' + c, 0):.0f}"
                for c in ("uav", "radio", "router", "record", "launcher")
            )
            + f" | {r.get('reason') or ''} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

"""Benchmark of the radio end to end: delay excess through Zenoh with N UAV processes.

Starts a router, ``swarm radio --decision-log`` and N ``swarm uav --probe-log`` processes (the
set-up of tests/integration/test_radio_runtime.py) for each case, joins the logs
(``swarmnet.runtime.probe``) and reports, as a markdown table:

- delay excess = delivered to the UAV's node - delivery time the channel decided (median, p99,
  max), over every frame delivered;
- late: the share of entries that reached their receiver after their delivery time (with
  ``--release-at receiver`` those are delivered on arrival);
- CPU of all the run's processes while flying, in cores (``/proc``, sampled 8 s apart).

Cases: where the delay is applied (``--release-at receiver`` and ``radio``) x the configured
delay (``50±20`` ms uniform, and ``0``). ``--busy`` adds a process spinning on one core (what a
second test worker does to the end-to-end test).

Usage: ``.venv/bin/python benchmarks/bench_radio_e2e.py [--uavs 20] [--duration 20] [--busy]``.
Linux only (reads ``/proc``).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from bench_runtime import cpu_seconds

from swarmnet.runtime.credentials import create_run_credentials
from swarmnet.runtime.probe import join_logs
from swarmnet.transport.zenoh import free_tcp_port, loopback_endpoint

ROOT = Path(__file__).resolve().parent.parent
DELAYS = {
    "50±20 ms": ("radio.delay.base_s=0.05", 'radio.delay.jitter="uniform"',
                 "radio.delay.jitter_s=0.02"),
    "0": ("radio.delay.base_s=0.0",),
}  # fmt: skip
"""Configured delay: the ``--set`` overrides that give it."""


@contextlib.contextmanager
def _processes() -> Iterator[list[subprocess.Popen[bytes]]]:
    procs: list[subprocess.Popen[bytes]] = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


def _spawn(procs: list[subprocess.Popen[bytes]], *args: str) -> subprocess.Popen[bytes]:
    p = subprocess.Popen(
        [sys.executable, "-m", "cli", *args],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    procs.append(p)
    return p


def run_case(
    uavs: int, duration: float, release_at: str, delay: tuple[str, ...], out: Path
) -> dict[str, float]:
    scen = ["nav_3d_5", "--uavs", str(uavs), "--duration", f"{duration:g}",
            "--set", "radio.loss.iid_p=0.1"]  # fmt: skip
    for item in delay:
        scen += ["--set", item]
    endpoint = loopback_endpoint(free_tcp_port())
    # Every run is authenticated (docs/security.md): each process takes its own credentials.
    creds = create_run_credentials(out / "credentials", "bench", range(uavs))
    secure = ["--credentials", str(creds.directory)]
    link = ["--connect", endpoint, "--run", "bench", *secure]
    with _processes() as procs:
        _spawn(procs, "router", "--listen", endpoint, *secure)
        radio = _spawn(
            procs, "radio", *scen, *link, "--release-at", release_at,
            "--decision-log", str(out / "decisions.csv"),
        )  # fmt: skip
        flyers = [
            _spawn(procs, "uav", *scen, "--id", str(k), *link,
                   "--probe-log", str(out / f"probe{k}.csv"))
            for k in range(uavs)
        ]  # fmt: skip
        pids = [p.pid for p in procs]
        # Start-up (imports, MPC set-up) takes a few seconds; sample inside the flight.
        time.sleep(8.0 + duration / 2 - 4.0)
        c0, t0 = cpu_seconds(pids), time.monotonic()
        time.sleep(8.0)
        cores = (cpu_seconds(pids) - c0) / (time.monotonic() - t0)
        codes = [p.wait(timeout=duration + 120) for p in flyers]
        codes.append(radio.wait(timeout=30))
        if any(codes):
            raise SystemExit(f"a process failed: exit codes {codes} (UAVs, then the radio)")
    join = join_logs(
        out / "decisions.csv", {k: out / f"probe{k}.csv" for k in range(uavs)}, duration - 1.0
    )
    excess, lead = join.excess_ms(), join.lead_ms()
    return {
        "frames": float(excess.size),
        "missing": float(len(join.missing)),
        "p50": float(np.median(excess)),
        "p99": float(np.percentile(excess, 99)),
        "max": float(excess.max()),
        "late": float(np.mean(lead < 0.0)),
        "cores": cores,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--uavs", type=int, default=20)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--release-at", nargs="+", default=["receiver", "radio"])
    parser.add_argument("--busy", action="store_true", help="spin a process on one core too")
    args = parser.parse_args()
    busy = None
    if args.busy:
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
    try:
        print(f"{args.uavs} UAV processes, {args.duration:g} s, i.i.d. loss 0.1"
              + (", one core kept busy" if busy else ""))  # fmt: skip
        print()
        print("| delay applied at | configured delay | frames | lost in transport "
              "| excess p50 (ms) | p99 (ms) | max (ms) | late | CPU (cores) |")  # fmt: skip
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
        for release_at in args.release_at:
            for name, delay in DELAYS.items():
                with tempfile.TemporaryDirectory() as tmp:
                    r = run_case(args.uavs, args.duration, release_at, delay, Path(tmp))
                print(
                    f"| {release_at} | {name} | {r['frames']:.0f} | {r['missing']:.0f} "
                    f"| {r['p50']:.2f} | {r['p99']:.2f} | {r['max']:.1f} "
                    f"| {100 * r['late']:.1f} % | {r['cores']:.2f} |",
                    flush=True,
                )
    finally:
        if busy is not None:
            busy.kill()
            busy.wait(timeout=5)
    return 0


if __name__ == "__main__":
    sys.exit(main())

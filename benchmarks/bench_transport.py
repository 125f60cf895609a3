"""Transport benchmark: codec cost per message, ZenohBus loopback latency through a router.

    .venv/bin/python benchmarks/bench_transport.py [--n 2000] [--interval-ms 1.0]

Prints markdown tables. Latency is measured two ways:
- one-way, two client sessions in this process through a router in this process (send stamp
  in the payload, ``perf_counter_ns`` in the handler): the cost of the Zenoh path alone;
- round trip to an echo client in a *separate process* (what UAVs do), halved for a one-way
  estimate; this one includes the second process being scheduled on a shared 2-core machine.
Messages are paced (``--interval-ms``) so the figures are latency, not queueing under a burst.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import statistics
import subprocess
import sys
import textwrap
import threading
import time
import timeit
from collections.abc import Callable, Sequence

from swarmnet.core.types import Odometry
from swarmnet.transport.codec import decode, encode
from swarmnet.transport.messages import ClockAck, ClockTick, Message, RxBatch, TruthState, TxFrame
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, open_client, open_router


def sample_messages() -> list[tuple[str, Message]]:
    odom = Odometry(3, 41, 12.5, (1.25, -2.5, 3.75), (0.5, 0.1, -0.25))
    others = tuple(Odometry(i, 41, 12.5, (float(i), 2.0, 3.0), (0.5, 0.0, 0.0)) for i in range(20))
    return [
        ("Odometry", odom),
        ("TxFrame", TxFrame(odom, (1.2, -2.4, 3.7))),
        ("RxBatch (20 entries)", RxBatch(3, 9, 12.6, others)),
        ("RxBatch (1 entry)", RxBatch(3, 9, 12.6, others[:1])),
        (
            "TruthState (all extras)",
            TruthState(3, 41, 12.5, (1.0, 2.0, 3.0), (0.0, 1.0, 0.0), 4, 2.75, 8.5, 0.12, "ok"),
        ),  # fmt: skip
        ("ClockTick", ClockTick(17, 1.7)),
        ("ClockAck", ClockAck(3, 17, 1.7)),
    ]


def per_call_us(fn: Callable[[], object], number: int = 5000, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean time per call: the least disturbed by the other processes."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def bench_codec() -> None:
    print("## Codec (msgpack, validated both ways)\n")
    print("| message | bytes | encode µs | decode µs |")
    print("|---|---:|---:|---:|")
    for name, msg in sample_messages():
        payload = encode(msg)
        enc = per_call_us(functools.partial(encode, msg))
        dec = per_call_us(functools.partial(decode, payload))
        print(f"| {name} | {len(payload)} | {enc:.2f} | {dec:.2f} |")
    print()


def percentiles(samples_us: Sequence[float]) -> tuple[float, float, float]:
    qs = statistics.quantiles(samples_us, n=100, method="inclusive")
    return qs[49], qs[98], max(samples_us)


def wait_ready(pub: ZenohBus, key: str, got: threading.Event, timeout: float = 5.0) -> None:
    """Put probes on ``key`` until the subscriber side sees one (routes are set up)."""
    deadline = time.monotonic() + timeout
    while not got.wait(0.01):
        if time.monotonic() > deadline:
            raise RuntimeError(f"no route for {key} after {timeout} s")
        pub.put(key, b"probe")


def bench_in_process(n: int, interval_s: float, size: int) -> list[float]:
    port = free_tcp_port()
    latencies: list[float] = []
    done, ready = threading.Event(), threading.Event()

    def on_sample(key: str, payload: bytes) -> None:
        now = time.perf_counter_ns()
        if payload == b"probe":
            ready.set()
            return
        latencies.append((now - int.from_bytes(payload[:8], "little")) / 1e3)
        if len(latencies) >= n:
            done.set()

    with open_router(port), open_client(port) as a, open_client(port) as b:
        b.subscribe("bench/lat", on_sample)
        wait_ready(a, "bench/lat", ready)
        pad = b"\x00" * max(0, size - 8)
        for _ in range(n):
            a.put("bench/lat", time.perf_counter_ns().to_bytes(8, "little") + pad)
            time.sleep(interval_s)
        done.wait(10.0)
    return latencies


ECHO = textwrap.dedent(
    """
    import sys, threading
    from swarmnet.transport.zenoh import open_client
    bus = open_client(int(sys.argv[1]), open_timeout_s=10.0)
    try:
        bus.subscribe("bench/ping", lambda k, p: bus.put("bench/pong", p))
        threading.Event().wait(float(sys.argv[2]))   # killed by the parent before this ends
    finally:
        bus.close()
    """
)


def bench_cross_process(n: int, interval_s: float, size: int) -> list[float]:
    port = free_tcp_port()
    rtts: list[float] = []
    done, ready = threading.Event(), threading.Event()

    def on_pong(key: str, payload: bytes) -> None:
        now = time.perf_counter_ns()
        if payload == b"probe":
            ready.set()
            return
        rtts.append((now - int.from_bytes(payload[:8], "little")) / 1e3)
        if len(rtts) >= n:
            done.set()

    with open_router(port), open_client(port) as a:
        a.subscribe("bench/pong", on_pong)
        child = subprocess.Popen(
            [sys.executable, "-c", ECHO, str(port), "120"], start_new_session=True
        )
        try:
            wait_ready(a, "bench/ping", ready, timeout=20.0)
            pad = b"\x00" * max(0, size - 8)
            for _ in range(n):
                a.put("bench/ping", time.perf_counter_ns().to_bytes(8, "little") + pad)
                time.sleep(interval_s)
            done.wait(10.0)
        finally:
            os.killpg(child.pid, signal.SIGTERM)
            try:
                child.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait(timeout=5)
    return rtts


def bench_latency(n: int, interval_s: float) -> None:
    print(f"## ZenohBus loopback latency ({n} messages, one every {interval_s * 1e3:g} ms)\n")
    print("| path | payload B | received | p50 µs | p99 µs | max µs |")
    print("|---|---:|---:|---:|---:|---:|")
    for size in (100, 1400):
        lat = bench_in_process(n, interval_s, size)
        p50, p99, worst = percentiles(lat)
        print(f"| one-way, 2 clients + router, 1 process | {size} | {len(lat)}/{n} "
              f"| {p50:.0f} | {p99:.0f} | {worst:.0f} |")  # fmt: skip
    for size in (100, 1400):
        rtt = bench_cross_process(n, interval_s, size)
        p50, p99, worst = percentiles(rtt)
        print(f"| round trip to an echo process (÷2 ≈ one-way) | {size} | {len(rtt)}/{n} "
              f"| {p50:.0f} | {p99:.0f} | {worst:.0f} |")  # fmt: skip
    print()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="messages per latency run")
    parser.add_argument("--interval-ms", type=float, default=1.0, help="pause between sends")
    args = parser.parse_args(argv)
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs\n")
    bench_codec()
    bench_latency(args.n, args.interval_ms / 1e3)


if __name__ == "__main__":
    main()

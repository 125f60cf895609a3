"""Relay throughput and added latency: ``RadioRelay`` over a MemoryBus and through Zenoh.

Plain script: ``.venv/bin/python benchmarks/bench_relay.py [--loops N]``. For 10, 30 and 50
UAVs (all in range, ideal channel, so every frame goes to every other UAV) it runs loops of
"every UAV broadcasts one frame, the relay ticks":

- MemoryBus: relay deliveries per second of CPU on one core (decide + batch + encode + put;
  the receivers only count), i.e. what one radio process can relay at most;
- Zenoh: a router, the relay's client session and one client session standing in for all the
  UAVs (publishing the frames, subscribed to every ``rx`` key), all in this process on
  loopback. Deliveries per second of wall time, and the added latency of a delivery: arrival
  in the receiver's handler minus the moment the frames were published (two hops each way:
  frame to the relay, batch back).

Prints a markdown table. ``--uavs 64 --profile`` also profiles the relay as the realtime radio
runs it (``send_ahead``, one batch a loop, MemoryBus, every UAV in range): µs per tick and
the cProfile table of where that goes (decide, count, encode, put).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import threading
import time

import numpy as np

from swarmnet.core.types import Odometry
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.coalesce import OneBatchPerLoop
from swarmnet.radio.params import RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.transport import codec, keys
from swarmnet.transport.base import Bus
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import TxFrame
from swarmnet.transport.zenoh import free_tcp_port, open_client, open_router

RUN = "bench"
RATE_HZ = 10.0


def _frames(n: int, k: int) -> list[bytes]:
    t = k / RATE_HZ
    out = []
    for i in range(n):
        p = (float(i % 7), float(i // 7), 5.0)
        odom = Odometry(i, k, t, p, (0.5, 0.0, 0.0))
        out.append(codec.encode(TxFrame(odom, p)))
    return out


def _run(bus_tx: Bus, relay: RadioRelay, n: int, loops: int, wait: threading.Event | None,
         arrivals: list[float] | None, sent_at: list[float]) -> float:  # fmt: skip
    """Run ``loops`` loops; returns the CPU seconds the relay's tick took."""
    cpu = 0.0
    for k in range(loops):
        frames = _frames(n, k)
        sent_at.append(time.perf_counter())
        for i, payload in enumerate(frames):
            bus_tx.put(keys.tx_odom(RUN, i), payload)
        if wait is not None:  # Zenoh: the frames must have reached the relay
            deadline = time.perf_counter() + 1.0
            while len(relay._pending) < n and time.perf_counter() < deadline:
                time.sleep(0.0002)
        c0 = time.process_time()
        relay.tick(k / RATE_HZ)
        cpu += time.process_time() - c0
        if wait is not None:
            wait.wait(1.0)
            wait.clear()
    return cpu


def bench_memory(n: int, loops: int) -> float:
    bus = MemoryBus()
    for i in range(n):
        bus.subscribe(keys.rx(RUN, i), lambda _k, _p: None)
    relay = RadioRelay(bus, RadioChannel(RadioParams(), seed=1), RUN)
    relay.start()
    cpu = _run(bus, relay, n, loops, None, None, [])
    relay.close()
    bus.close()
    return n * (n - 1) * loops / cpu


def bench_zenoh(n: int, loops: int) -> tuple[float, float, float]:
    port = free_tcp_port()
    router = open_router(port)
    radio_bus = open_client(port, open_timeout_s=10.0, congestion="block")
    uav_bus = open_client(port, open_timeout_s=10.0, congestion="block")
    arrivals: list[tuple[int, float]] = []
    got = threading.Event()
    expected = [n]
    counter = [0]

    def on_rx(_key: str, payload: bytes) -> None:
        now = time.perf_counter()
        batch = codec.decode(payload)
        arrivals.append((len(batch.odometry), now))  # type: ignore[union-attr]
        counter[0] += 1
        if counter[0] >= expected[0]:
            counter[0] = 0
            got.set()

    try:
        for i in range(n):
            uav_bus.subscribe(keys.rx(RUN, i), on_rx)
        relay = RadioRelay(radio_bus, RadioChannel(RadioParams(), seed=1), RUN)
        relay.start()
        time.sleep(0.5)  # subscriptions reach the router
        sent_at: list[float] = []
        w0 = time.perf_counter()
        _run(uav_bus, relay, n, loops, got, None, sent_at)
        wall = time.perf_counter() - w0
        relay.close()
    finally:
        uav_bus.close()
        radio_bus.close()
        router.close()
    # Batches of loop k arrive after sent_at[k]: latency of each, from its loop's publish.
    lat = []
    starts = np.array(sent_at)
    for _count, at in arrivals:
        k = int(np.searchsorted(starts, at)) - 1
        lat.append((at - starts[k]) * 1e3)
    return n * (n - 1) * loops / wall, float(np.median(lat)), float(np.percentile(lat, 99))


def profile_radio(n: int, loops: int) -> None:
    """The realtime radio's relay (send ahead, one batch a loop) at ``n`` UAVs: CPU µs per
    loop's frame tick and the cProfile table of ``tick``."""
    bus = MemoryBus()
    for i in range(n):
        bus.subscribe(keys.rx(RUN, i), lambda _k, _p: None)
    phases = {i: 0.03 + 0.02 * ((i * 0.618034) % 1.0) for i in range(n)}
    rule = OneBatchPerLoop(1 / RATE_HZ, 0.01, phases)
    relay = RadioRelay(bus, RadioChannel(RadioParams(), seed=1), RUN, send_ahead=True,
                       coalesce=rule)  # fmt: skip
    relay.start()
    profiler = cProfile.Profile()
    cpu = 0.0
    for k in range(loops):
        for i, payload in enumerate(_frames(n, k)):
            bus.put(keys.tx_odom(RUN, i), payload)
        for tick in range(10):  # 100 Hz, half a tick off the loop times
            now = k / RATE_HZ + (tick + 0.5) / 100
            c0 = time.process_time()
            if k >= 5:
                profiler.enable()
            relay.tick(now)
            profiler.disable()
            cpu += time.process_time() - c0 if k >= 5 else 0.0
    relay.close()
    print(f"\nrealtime relay, {n} UAVs: {cpu / (loops - 5) * 1e6:,.0f} µs of CPU per loop "
          f"(10 ticks), profiled:\n")  # fmt: skip
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(14)
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, default=200)
    parser.add_argument("--uavs", type=int, nargs="+", default=[10, 30, 50])
    parser.add_argument("--profile", action="store_true", help="profile the realtime relay")
    args = parser.parse_args()
    if args.profile:
        for n in args.uavs:
            profile_radio(n, args.loops)
        return
    print("| UAVs | links | MemoryBus deliveries/s (1 core) | Zenoh deliveries/s | "
          "Zenoh added latency p50 (ms) | p99 (ms) |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|")
    for n in args.uavs:
        mem = max(bench_memory(n, args.loops) for _ in range(3))
        zen, p50, p99 = bench_zenoh(n, args.loops)
        print(f"| {n} | {n * (n - 1)} | {mem:,.0f} | {zen:,.0f} | {p50:.2f} | {p99:.2f} |")


if __name__ == "__main__":
    main()

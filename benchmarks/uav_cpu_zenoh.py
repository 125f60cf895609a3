"""Part 2 of ``bench_uav_cpu.py``: what one UAV loop puts and gets through Zenoh in this process.

A router and two client sessions on loopback: the UAV's frame and truth out, its batch of
N - 1 entries in, handed from Zenoh's callback thread to the main thread through an inbox, or
polled by the main thread after its wait (``swarmnet.runtime.uav_poll``); CPU of the whole
process, router forwarding included, so an upper bound for the UAV side.
"""

from __future__ import annotations

import time

from uav_cpu_loop import ROOT, RUN

from swarmnet.config import load_scenario
from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.runtime.proc import Inbox
from swarmnet.transport import codec, keys
from swarmnet.transport.messages import RxBatch
from swarmnet.transport.zenoh import free_tcp_port, open_client, open_router


def zenoh_loop(n: int, loops: int, sizes: dict[str, int], *, polled: bool = False) -> float:
    """CPU µs per UAV loop of puts, one batch's callback and the hand-off to the main thread;
    ``polled``: the batch waits in Zenoh until the main thread drains it after a short wait, as
    a realtime UAV of a radio without delay does (``swarmnet.runtime.uav_poll``)."""
    scenario = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", uavs=n)
    field = ObstacleField(scenario.obstacles)
    nodes = [UavNode.create(scenario, uid, field) for uid in scenario.uav_ids[:n]]
    frames = [node.broadcast(0.0) for node in nodes]
    frame = codec.encode(frames[0])
    batch = codec.encode(RxBatch(0, 0, 0.0, tuple(f.odometry for f in frames[1:]), ()))
    truth = b"\x00" * sizes.get("truth", 200)
    port = free_tcp_port()
    router = open_router(port)
    uav = open_client(port, open_timeout_s=10.0)
    radio = open_client(port, open_timeout_s=10.0)
    inbox = Inbox()
    try:
        sub = uav.subscribe_polled(keys.rx(RUN, 0)) if polled else None
        if sub is None:
            uav.subscribe(keys.rx(RUN, 0), lambda _k, p: inbox.put(p))
        time.sleep(0.5)
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(loops):
            uav.put(keys.tx_odom(RUN, 0), frame)
            radio.put(keys.rx(RUN, 0), batch)
            # The loop's own timed wait (5 ms slices here, the same wall time both ways: Zenoh's
            # threads cost CPU by the second too), then it takes what came: from the handler
            # (which ran on zenoh-python's thread when the batch came) or from the channel.
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                time.sleep(0.005)
                if (inbox.get(0) is not None) if sub is None else sub.drain():
                    break
            uav.put(keys.truth(RUN, 0), truth)
        cpu = time.process_time() - c0
        _wall = time.perf_counter() - w0
    finally:
        uav.close()
        radio.close()
        router.close()
    return cpu / loops * 1e6

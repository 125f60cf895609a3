"""Where a kinematic UAV process's CPU goes, per loop, and the radio's per tick.

Plain script: ``.venv/bin/python benchmarks/bench_uav_cpu.py [--uavs 40] [--loops 100]``.

Part 1, in one process, the work of every UAV's loop as ``swarmnet.runtime.uav`` does it,
phase by phase, on the bytes (a relay on a MemoryBus, ``send_ahead`` as the realtime radio),
for ``nav_3d_5`` with N UAVs after a warm-up: measure and encode the frame, decode the batch,
hold and release it (``ReleaseQueue``), hear, Algorithm 1 + the vehicle (``node.step``;
cProfile splits off the obstacle queries of ``swarmnet.core.geometry``), build and encode the
truth. CPU time of this thread (``time.thread_time_ns``), per UAV-loop.

Part 2, Zenoh in this process (a router and two client sessions on loopback): what one UAV
loop puts and gets (its frame and truth out, its batch of N - 1 entries in, the batch's bytes
handed from Zenoh's callback thread to a waiting main thread as the UAV's inbox does), CPU of
the whole process per loop (router forwarding included, so an upper bound for the UAV side).

Part 3 (``--real N``), the real thing: ``swarm run nav_3d_5 --uavs N`` realtime, headless;
CPU of every process of the run by class (UAV, radio, router, recorder, launcher, from
``/proc``) between the swarm being airborne and near the end: µs per UAV-loop of the UAV
processes, and the radio's µs per tick (100 Hz). Parts 1 and 2 sum to less than part 3's UAV
figure; the difference is the interpreter and Zenoh runtime of each process (its threads
waking up), which no in-process measurement sees.

The radio's decide + encode per tick is part 1's relay. The machine may be shared: repeat it.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import threading
import time
from collections import defaultdict
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.relay import RadioRelay
from swarmnet.radio.release import ReleaseQueue
from swarmnet.runtime.proc import Inbox
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch, TruthState
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import free_tcp_port, open_client, open_router

ROOT = Path(__file__).resolve().parent.parent
RUN = "cpu"
PHASES = (
    "measure + encode frame",
    "decode batch",
    "hold + release",
    "hear",
    "Algorithm 1 + vehicle (step)",
    "truth: build + encode",
)


def truth_of(node: UavNode, k: int, dt: float) -> TruthState:
    own = node.odometry
    assert own is not None
    table = node.agent.table
    distances = [math.dist(o.position, own.position) for o in table.values()]
    return TruthState(
        node.uav_id,
        k,
        (k + 1) * dt,
        node.vehicle.position,
        node.vehicle.velocity,
        neighbours=len(table),
        nearest_neighbour_m=min(distances) if distances else None,
        neighbour_age_s=0.0,
        health="ok",
        odom_position=own.position,
        neighbour_ids=tuple(sorted(table)),
        heard_ids=node.take_heard(),
    )


def in_process(
    n: int, warm: int, loops: int, world: str = "nav_3d_5"
) -> tuple[dict[str, float], float, float, dict]:
    """µs per UAV-loop by phase, the radio's µs per tick, obstacle share of step, payloads."""
    scenario = load_scenario(ROOT / "worlds" / f"{world}.toml", uavs=n)
    field = ObstacleField(scenario.obstacles)
    nodes = [UavNode.create(scenario, uid, field) for uid in scenario.uav_ids]
    bus = MemoryBus()
    inbox: dict[int, list[bytes]] = defaultdict(list)
    for node in nodes:
        bus.subscribe(keys.rx(RUN, node.uav_id), lambda k, p: inbox[keys.parse_uav(k)].append(p))
    relay = RadioRelay(bus, RadioChannel(scenario.radio, scenario.seed), RUN, send_ahead=True)
    relay.start()
    held = {node.uav_id: ReleaseQueue() for node in nodes}
    rejects = RejectCounter()
    dt = scenario.swarm.loop_period_s
    spent = dict.fromkeys(PHASES, 0)
    radio_ns = 0
    clock = time.thread_time_ns
    sizes: dict[str, int] = {}
    profiler = cProfile.Profile()
    for k in range(warm + loops):
        t = k * dt
        timed = k >= warm
        for node in nodes:
            c0 = clock()
            payload = codec.encode(node.broadcast(t))
            if timed:
                spent[PHASES[0]] += clock() - c0
            sizes["frame"] = len(payload)
            bus.put(keys.tx_odom(RUN, node.uav_id), payload)
        c0 = clock()
        relay.tick(t)
        if timed:
            radio_ns += clock() - c0
        for node in nodes:
            uid = node.uav_id
            c0 = clock()
            batches = [rejects.decode(keys.rx(RUN, uid), p, RxBatch) for p in inbox.pop(uid, [])]
            c1 = clock()
            for b in batches:
                if b is not None:
                    held[uid].push(b.odometry, b.due, b.seq, t)
                    sizes["batch"] = max(sizes.get("batch", 0), len(b.odometry))
            released = held[uid].pop_due(t + dt / 2)
            c2 = clock()
            node.hear((r.odometry for r in released), t)
            c3 = clock()
            if timed and uid == nodes[0].uav_id:
                profiler.enable()
            node.step(t)
            if timed and uid == nodes[0].uav_id:
                profiler.disable()
            c4 = clock()
            truth = codec.encode(truth_of(node, k, dt))
            c5 = clock()
            sizes["truth"] = len(truth)
            if timed:
                for name, a, b in zip(PHASES[1:], (c0, c1, c2, c3, c4), (c1, c2, c3, c4, c5),
                                      strict=True):  # fmt: skip
                    spent[name] += b - a
    relay.close()
    bus.close()
    stats = pstats.Stats(profiler)
    total = own = 0.0
    for (filename, _line, _name), row in stats.stats.items():  # type: ignore[attr-defined]
        total += row[2]
        if filename.endswith("core/geometry.py"):
            own += row[2]
    per = {name: ns / 1e3 / (n * loops) for name, ns in spent.items()}
    return per, radio_ns / 1e3 / loops, own / total if total else 0.0, sizes


def zenoh_loop(n: int, loops: int, sizes: dict[str, int]) -> float:
    """CPU µs per UAV loop of puts, one batch's callback and the hand-off to the main thread."""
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
        uav.subscribe(keys.rx(RUN, 0), lambda _k, p: inbox.put(p))
        time.sleep(0.5)
        got = threading.Event()
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(loops):
            uav.put(keys.tx_odom(RUN, 0), frame)
            radio.put(keys.rx(RUN, 0), batch)
            item = inbox.get(1.0)  # the UAV's main thread waits, Zenoh's thread wakes it
            got.set() if item is not None else got.clear()
            uav.put(keys.truth(RUN, 0), truth)
        cpu = time.process_time() - c0
        _wall = time.perf_counter() - w0
    finally:
        uav.close()
        radio.close()
        router.close()
    return cpu / loops * 1e6


def process_class(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "gone"
    if len(argv) > 3 and argv[1] == b"-m" and argv[2] == b"cli":
        return argv[3].decode()
    return "other"


def real_run(n: int, duration: float) -> dict[str, float]:
    """µs of CPU per UAV-loop by process class of a realtime ``swarm run`` (radio: per tick)."""
    import contextlib
    import os
    import signal
    import subprocess
    import sys
    import tempfile

    from bench_runtime import cpu_seconds, descendants, recorded_loops

    out = Path(tempfile.mkdtemp(prefix="bench_uav_cpu-"))
    spread = max(5.0, 2.0 * n ** (1 / 3) * 1.5)
    argv = [
        sys.executable, "-m", "cli", "run", "nav_3d_5", "--uavs", str(n), "--clock", "realtime",
        "--headless", "--duration", f"{duration:g}", "--set", f"groups.0.spread_m={spread:.1f}",
        "--out", str(out),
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
        w0 = time.monotonic()
        time.sleep(max(1.0, duration - 6.0))
        c1 = {name: cpu_seconds(group) for name, group in classes.items()}
        wall = time.monotonic() - w0
        proc.wait(timeout=duration + 120)
    finally:
        if proc.poll() is None:
            for pid in [proc.pid, *descendants(proc.pid)]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            proc.wait(timeout=10)
    out_ = {f"{name} (cores)": (c1[name] - c0[name]) / wall for name in classes}
    out_["uav µs per UAV-loop"] = (c1["uav"] - c0["uav"]) / (wall * 10.0 * n) * 1e6
    if "radio" in classes:
        out_["radio µs per tick"] = (c1["radio"] - c0["radio"]) / (wall * 100.0) * 1e6
    return out_


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=40)
    parser.add_argument("--loops", type=int, default=100, help="measured loops (after 30)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--real", type=int, nargs="*", default=[], metavar="N",
                        help="also run swarm run with N UAVs (part 3): --real 20 40")  # fmt: skip
    parser.add_argument("--duration", type=float, default=20.0, help="part 3 simulated s")
    parser.add_argument("--world", default="nav_3d_5", help="parts 1-2 (forest9_3d: obstacles)")
    args = parser.parse_args()
    runs = [in_process(args.uavs, 30, args.loops, args.world) for _ in range(args.repeats)]
    zen = [zenoh_loop(args.uavs, 20 * args.loops, runs[0][3]) for _ in range(args.repeats)]
    print(f"{args.uavs} UAVs, {args.world}, kinematic; {args.loops} loops after 30 of warm-up;")
    print(f"min–max of {args.repeats} repeats, µs of CPU per UAV-loop (shared machine)\n")
    print("| phase | µs per UAV-loop |")
    print("|---|---:|")
    for name in PHASES:
        values = [r[0][name] for r in runs]
        print(f"| {name} | {min(values):.0f}–{max(values):.0f} |")
    share = [r[2] for r in runs]
    step = [r[0][PHASES[4]] for r in runs]
    print(f"| … of which obstacle queries (cProfile) | {min(share):.0%}–{max(share):.0%} of step, "
          f"{min(s * f for s, f in zip(step, share, strict=True)):.0f}–"
          f"{max(s * f for s, f in zip(step, share, strict=True)):.0f} |")  # fmt: skip
    sums = [sum(r[0].values()) for r in runs]
    print(f"| **sum of the loop's own work** | {min(sums):.0f}–{max(sums):.0f} |")
    print(f"| Zenoh: 2 puts + 1 batch callback + hand-off (router included) | "
          f"{min(zen):.0f}–{max(zen):.0f} |")  # fmt: skip
    radio = [r[1] for r in runs]
    print(f"\nradio (relay.tick: decide + encode + put, MemoryBus): {min(radio):,.0f}–"
          f"{max(radio):,.0f} µs per tick for {args.uavs} UAVs")  # fmt: skip
    print(f"payloads: {runs[0][3]}")
    for n in args.real:
        result = real_run(n, args.duration)
        print(f"\nswarm run, {n} UAVs, realtime: " + ", ".join(
            f"{name} {value:,.2f}" for name, value in sorted(result.items())))  # fmt: skip


if __name__ == "__main__":
    main()

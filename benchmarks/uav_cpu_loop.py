"""Part 1 of ``bench_uav_cpu.py``: a kinematic UAV process's loop, phase by phase, in one process.

Every UAV's loop as the realtime ``swarmnet.runtime.uav`` does it, on the bytes, with a relay on
a MemoryBus as the realtime radio runs it (sent ahead, one batch a loop, ten ticks a loop):
CPU time of this thread by phase (``PHASES``), the radio's per tick, the garbage collector's
runs, and optionally a cProfile of it all (``profile_table``) or the caches swept between two
UAVs' turns (``CacheSweep``).
"""

from __future__ import annotations

import cProfile
import gc
import pstats
import time
from collections import defaultdict
from functools import partial
from pathlib import Path

import numpy as np

from swarmnet.config import load_scenario
from swarmnet.core.column_agent import COLUMNS_FROM_UAVS, ColumnAgent
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.reach_guard_columns import ColumnGuard
from swarmnet.node import UavNode
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.coalesce import OneBatchPerLoop
from swarmnet.radio.relay import RadioRelay
from swarmnet.runtime.inbox_guard import bounded_hold
from swarmnet.runtime.lost_link import LinkWatch
from swarmnet.runtime.overload import reach_guard_for
from swarmnet.runtime.proc import freeze_heap
from swarmnet.runtime.timing import RX_WINDOW_S, LoopTiming, step_phase_s
from swarmnet.runtime.uav_kernel import kernel_for
from swarmnet.runtime.uav_rx import Chunk, RadioInbox, Rx, hear_all
from swarmnet.runtime.uav_truth import truth_state
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.rx_rows import RxRows

ROOT = Path(__file__).resolve().parent.parent
RUN = "cpu"
PHASES = (
    "measure + encode frame",
    "decode batch",
    "hold + release + ages",
    "hear (reach guard note included)",
    "Algorithm 1 + vehicle (step)",
    "truth: build + encode",
)


def in_process(
    n: int,
    warm: int,
    loops: int,
    world: str = "nav_3d_5",
    profile: bool = False,
    cold_mb: int = 0,
    python_step: bool = False,
) -> tuple[dict[str, float], float, float, dict, pstats.Stats | None, tuple[float, ...]]:
    """µs per UAV-loop by phase, the radio's µs per tick, obstacle share of step, payloads,
    (``profile``) a cProfile of every UAV's loop work over the measured loops, and the
    garbage collector's collections per UAV-loop by generation and µs in it per UAV-loop
    (the UAV process freezes its start-up heap, ``proc.freeze_heap``: so does this). The
    step goes through the compiled kernel where the UAV process's does
    (``swarmnet.runtime.uav_kernel``), unless ``python_step``."""
    scenario = load_scenario(ROOT / "worlds" / f"{world}.toml", uavs=n)
    field = ObstacleField(scenario.obstacles)
    nodes = [UavNode.create(scenario, uid, field) for uid in scenario.uav_ids]
    columns = n >= COLUMNS_FROM_UAVS  # as swarmnet.runtime.uav chooses
    for node in nodes:  # a realtime UAV steps through its reach guard
        guard = reach_guard_for(scenario, node.uav_id)
        if columns:
            node.agent = ColumnAgent.like(node.agent)
            guard = ColumnGuard.like(guard)
        node.agent.guard = guard
        node.agent.kernel = None if python_step else kernel_for(node.agent)
    bus = MemoryBus()
    inbox: dict[int, list[bytes]] = defaultdict(list)
    for node in nodes:
        bus.subscribe(keys.rx(RUN, node.uav_id), partial(_keep, inbox, node.uav_id))
    dt = scenario.swarm.loop_period_s
    # The realtime radio's path: sent ahead, one batch a loop (the receivers' phases say when).
    phases = {uid: step_phase_s(RX_WINDOW_S, dt, uid) for uid in scenario.uav_ids}
    coalesce = OneBatchPerLoop(dt, 0.01, phases)
    relay = RadioRelay(
        bus, RadioChannel(scenario.radio, scenario.seed), RUN, send_ahead=True, coalesce=coalesce
    )
    relay.start()
    timeout = scenario.swarm.neighbour_timeout_s
    radios = {
        node.uav_id: RadioInbox(
            bounded_hold(scenario), LinkWatch(scenario.lost_link), LoopTiming(), timeout
        )
        for node in nodes
    }
    for radio in radios.values():
        radio.live = True
    rejects = RejectCounter()
    spent = dict.fromkeys(PHASES, 0)
    radio_ns = 0
    clock = time.thread_time_ns
    sizes: dict[str, int] = {}
    step_profile = cProfile.Profile()
    loop_profile = cProfile.Profile() if profile else None
    ticks = round(dt / 0.01)
    evict = CacheSweep(cold_mb << 20)
    collector = GcCount()
    for k in range(warm + loops):
        t = k * dt
        timed = k >= warm
        if k == warm:
            freeze_heap()
            collector.start()
        for node in nodes:
            evict()
            c0 = clock()
            payload = codec.encode(node.broadcast(t))
            if timed:
                spent[PHASES[0]] += clock() - c0
            sizes["frame"] = len(payload)
            bus.put(keys.tx_odom(RUN, node.uav_id), payload)
        for j in range(ticks):  # the radio's ticks of this loop, half a tick off the loop time
            c0 = clock()
            relay.tick(t + (j + 0.5) * 0.01)
            if timed:
                radio_ns += clock() - c0
        if loop_profile is not None and timed:
            loop_profile.enable()
        for node in nodes:
            uid = node.uav_id
            now = t + phases[uid]
            evict()
            c0 = clock()
            key = keys.rx(RUN, uid)
            batches = [
                rejects.decode_rx_rows(key, p) if columns else rejects.decode(key, p, RxBatch)
                for p in inbox.pop(uid, [])
            ]
            c1 = clock()
            heard: list[Chunk] = []
            radio = radios[uid]
            for b in batches:  # as the realtime handler and loop: pass through, else hold
                if b is None:
                    continue
                rows = len(b.rows) if isinstance(b, RxRows) else len(b.odometry)
                sizes["batch"] = max(sizes.get("batch", 0), rows)
                radio.on_batch(Rx(b, now), now)
            radio.collect(now, heard)
            c2 = clock()
            hear_all(node, heard, t, columns=columns)
            c3 = clock()
            if timed and uid == nodes[0].uav_id and loop_profile is None:
                step_profile.enable()
            node.step(t)
            if timed and uid == nodes[0].uav_id and loop_profile is None:
                step_profile.disable()
            c4 = clock()
            truth = codec.encode(truth_state(node, field, k, dt, "ok"))
            c5 = clock()
            sizes["truth"] = len(truth)
            if timed:
                for name, begin, end in zip(PHASES[1:], (c0, c1, c2, c3, c4),
                                            (c1, c2, c3, c4, c5), strict=True):  # fmt: skip
                    spent[name] += end - begin
        if loop_profile is not None and timed:
            loop_profile.disable()
    collector.stop()
    relay.close()
    bus.close()
    total = own = 0.0
    if loop_profile is None:
        stats = pstats.Stats(step_profile)
        for (filename, _line, _name), row in stats.stats.items():  # type: ignore[attr-defined]
            total += row[2]
            if filename.endswith("core/geometry.py"):
                own += row[2]
    per = {name: ns / 1e3 / (n * loops) for name, ns in spent.items()}
    out_stats = pstats.Stats(loop_profile) if loop_profile is not None else None
    gc_per = (*(c / (n * loops) for c in collector.counts), collector.ns / 1e3 / (n * loops))
    return per, radio_ns / 1e3 / loops, own / total if total else 0.0, sizes, out_stats, gc_per


def _keep(inbox: dict[int, list[bytes]], uav_id: int, _key: str, payload: bytes) -> None:
    """A batch for ``uav_id`` kept until its loop takes it (the bus's subscription callback)."""
    inbox[uav_id].append(payload)


class GcCount:
    """Counts the cyclic collector's runs by generation and the time inside them
    (``gc.callbacks``) between ``start`` and ``stop``."""

    def __init__(self) -> None:
        self.counts = [0, 0, 0]
        self.ns = 0
        self._t0 = 0

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t0 = time.perf_counter_ns()
        else:
            self.counts[info["generation"]] += 1
            self.ns += time.perf_counter_ns() - self._t0

    def start(self) -> None:
        gc.callbacks.append(self)

    def stop(self) -> None:
        if self in gc.callbacks:
            gc.callbacks.remove(self)


class CacheSweep:
    """Writes a buffer of ``size`` bytes, one byte a cache line, when called (untimed): what the
    other processes of a real run do to this one's caches between its turns (``--cold``)."""

    def __init__(self, size: int) -> None:
        self.buffer = np.zeros(size, np.uint8)
        self.calls = 0

    def __call__(self) -> None:
        if self.buffer.size:
            self.calls += 1
            self.buffer[::64] = self.calls & 0xFF


def profile_table(stats: pstats.Stats, calls_per: int, top: int = 18) -> list[str]:
    """The ``top`` functions by own time, as markdown rows, in µs per UAV-loop."""
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])  # type: ignore[attr-defined]
    out = [
        "| function (cProfile, own time) | calls per UAV-loop | µs per UAV-loop |",
        "|---|---:|---:|",
    ]
    for (filename, line, name), (_cc, nc, tt, _ct, _callers) in rows[:top]:
        where = f"{Path(filename).name}:{line}" if line else filename
        out.append(f"| {name} ({where}) | {nc / calls_per:.1f} | {tt / calls_per * 1e6:.1f} |")
    return out

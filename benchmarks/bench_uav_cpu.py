"""Where a kinematic UAV process's CPU goes, per loop, and the radio's per tick.

Plain script: ``.venv/bin/python benchmarks/bench_uav_cpu.py [--uavs 40] [--loops 100]``.

Part 1, in one process, the work of every UAV's loop as the realtime ``swarmnet.runtime.uav``
does it, phase by phase, on the bytes (a relay on a MemoryBus as the realtime radio runs it:
sent ahead, one batch a loop, ten ticks a loop), for ``nav_3d_5`` with N UAVs after a warm-up:
measure and encode the frame, decode the batch (as columns from ``COLUMNS_FROM_UAVS`` UAVs,
as the realtime UAV does), hold and release it and bin the ages (``RadioInbox``: pass
through, else hold), hear (``hear_all``, with the reach guard's note), Algorithm 1 + the
vehicle (``node.step``; cProfile splits off the obstacle queries of
``swarmnet.core.geometry``), build and encode the truth. CPU time of this thread
(``time.thread_time_ns``), per UAV-loop; then one more run under cProfile, whose table of
functions by own time is printed too.

Part 2, Zenoh in this process (a router and two client sessions on loopback): what one UAV
loop puts and gets (its frame and truth out, its batch of N - 1 entries in, the batch's bytes
handed from Zenoh's callback thread to the main thread through an inbox, and again polled by
the main thread after its wait, as a realtime UAV of a radio without delay takes it,
``swarmnet.runtime.uav_poll``), CPU of the whole process per loop (router forwarding
included, so an upper bound for the UAV side). Part 1 also counts the garbage collector's runs
per UAV-loop by generation and the time in it (``gc.callbacks``; the start-up heap frozen as
the UAV process does).

Part 1 is run again with the caches cold (``--cold MB``, default 16: that many MB written
between two UAVs' turns, untimed), which is what a real run's other processes do to each one.

Part 3 (``--real N``), the real thing: ``swarm run nav_3d_5 --uavs N`` realtime, headless;
CPU of every process of the run by class (UAV, radio, router, recorder, launcher, from
``/proc``) between the swarm being airborne and near the end: µs per UAV-loop of the UAV
processes, and the radio's µs per tick (100 Hz); then a table of the UAV processes' threads
(main loop, zenoh-python's callback thread, Zenoh's runtimes) and of each service, per
UAV-loop: CPU in user and kernel mode, voluntary and involuntary context switches, and time
spent runnable but waiting for a CPU (``/proc/<pid>/task/<tid>/schedstat``). Parts 1 and 2 sum
to less than part 3's UAV figure; the difference is what 64 interpreters taking turns on 2
cores cost each other (every phase 3-4x its hot figure, as in the cold column).

The radio's decide + encode per tick is part 1's relay. The machine may be shared: repeat it.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import os
import pstats
import time
from collections import defaultdict
from dataclasses import dataclass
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
from swarmnet.runtime.proc import Inbox, freeze_heap
from swarmnet.runtime.timing import RX_WINDOW_S, LoopTiming, step_phase_s
from swarmnet.runtime.uav_kernel import kernel_for, step_fleet
from swarmnet.runtime.uav_rx import Chunk, RadioInbox, Rx, hear_all
from swarmnet.runtime.uav_truth import truth_state
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import free_tcp_port, open_client, open_router

ROOT = Path(__file__).resolve().parent.parent
TICKS = os.sysconf("SC_CLK_TCK")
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
        bus.subscribe(keys.rx(RUN, node.uav_id), lambda k, p: inbox[keys.parse_uav(k)].append(p))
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
                sizes["batch"] = max(sizes.get("batch", 0), len(b.rows if columns else b.odometry))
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
                for name, a, b in zip(PHASES[1:], (c0, c1, c2, c3, c4), (c1, c2, c3, c4, c5),
                                      strict=True):  # fmt: skip
                    spent[name] += b - a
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


def process_class(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "gone"
    if len(argv) > 3 and argv[1] == b"-m" and argv[2] == b"cli":
        return argv[3].decode()
    return "other"


@dataclass(frozen=True)
class ThreadSample:
    """One thread's counters from ``/proc/<pid>/task/<tid>``: CPU in user and kernel mode (s),
    voluntary and involuntary context switches (``status``), time on a CPU and waiting in the
    run queue (s) and time slices (``schedstat``)."""

    name: str
    user_s: float
    sys_s: float
    voluntary: int
    involuntary: int
    run_s: float
    wait_s: float
    slices: int

    def minus(self, before: ThreadSample) -> ThreadSample:
        return ThreadSample(
            self.name,
            self.user_s - before.user_s,
            self.sys_s - before.sys_s,
            self.voluntary - before.voluntary,
            self.involuntary - before.involuntary,
            self.run_s - before.run_s,
            self.wait_s - before.wait_s,
            self.slices - before.slices,
        )

    def plus(self, other: ThreadSample) -> ThreadSample:
        return ThreadSample(
            self.name,
            self.user_s + other.user_s,
            self.sys_s + other.sys_s,
            self.voluntary + other.voluntary,
            self.involuntary + other.involuntary,
            self.run_s + other.run_s,
            self.wait_s + other.wait_s,
            self.slices + other.slices,
        )


def thread_samples(pids: list[int]) -> dict[tuple[int, int], ThreadSample]:
    """Every thread of ``pids``, by (pid, tid)."""
    out = {}
    for pid in pids:
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                stat = (task / "stat").read_text()
                status = (task / "status").read_text()
                sched = (task / "schedstat").read_text().split()
            except OSError:
                continue
            name = stat[stat.index("(") + 1 : stat.rindex(")")]
            fields = stat.rsplit(")", 1)[1].split()
            switches = {
                key: int(value)
                for key, value in (line.split(":") for line in status.splitlines())
                if key.endswith("ctxt_switches")
            }
            out[pid, int(task.name)] = ThreadSample(
                name,
                int(fields[11]) / TICKS,
                int(fields[12]) / TICKS,
                switches["voluntary_ctxt_switches"],
                switches["nonvoluntary_ctxt_switches"],
                int(sched[0]) / 1e9,
                int(sched[1]) / 1e9,
                int(sched[2]),
            )
    return out


def thread_group(pid: int, tid: int, name: str) -> str:
    """What a UAV process's thread is: its main thread (the loop), the zenoh-python thread
    that runs our subscription callbacks, or one of Zenoh's runtimes (rx-0 and rx-1: the rx
    runtime's workers; "Watchdog Confir": the shared-memory watchdog)."""
    if name == "python":
        return "main (the loop)" if pid == tid else "python callbacks"
    return "zenoh " + name.split("-")[0].split()[0]


def by_thread_group(
    a: dict[tuple[int, int], ThreadSample], b: dict[tuple[int, int], ThreadSample]
) -> dict[str, ThreadSample]:
    """The counters between two samples, summed by ``thread_group`` (threads in both)."""
    out: dict[str, ThreadSample] = {}
    for key, after in b.items():
        if key in a:
            group = thread_group(*key, after.name)
            delta = after.minus(a[key])
            out[group] = out[group].plus(delta) if group in out else delta
    return out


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
    import contextlib
    import json
    import shutil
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
        if proc.poll() is None:
            for pid in [proc.pid, *descendants(proc.pid)]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            proc.wait(timeout=10)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=40)
    parser.add_argument("--loops", type=int, default=100, help="measured loops (after 30)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--real", type=int, nargs="*", default=[], metavar="N",
                        help="also run swarm run with N UAVs (part 3): --real 20 40")  # fmt: skip
    parser.add_argument("--duration", type=float, default=20.0, help="part 3 simulated s")
    parser.add_argument("--world", default="nav_3d_5", help="parts 1-2 (forest9_3d: obstacles)")
    parser.add_argument("--real-only", action="store_true", help="part 3 only")
    parser.add_argument("--python-step", action="store_true",
                        help="parts 1-2: Algorithm 1 in Python even where the flock module "
                        "built ahead of time is (what UAV processes ran before)")  # fmt: skip
    parser.add_argument("--cold", type=int, default=16, metavar="MB",
                        help="part 1 again, this many MB written between two UAVs' turns "
                        "(what a real run's other processes do to the caches; 0: not)")  # fmt: skip
    args = parser.parse_args()
    if args.real_only:
        args.repeats = 0
    for n in args.real if args.real_only else ():
        real_report(n, args.duration)
    if args.real_only:
        return
    py = args.python_step
    runs = [in_process(args.uavs, 30, args.loops, args.world, python_step=py)
            for _ in range(args.repeats)]  # fmt: skip
    colds = [in_process(args.uavs, 30, args.loops, args.world, cold_mb=args.cold, python_step=py)
             for _ in range(args.repeats if args.cold else 0)]  # fmt: skip
    profiled = in_process(args.uavs, 30, args.loops, args.world, profile=True, python_step=py)[4]
    zen = [zenoh_loop(args.uavs, 20 * args.loops, runs[0][3]) for _ in range(args.repeats)]
    zen_polled = [zenoh_loop(args.uavs, 20 * args.loops, runs[0][3], polled=True)
                  for _ in range(args.repeats)]  # fmt: skip
    step = "Python" if py or step_fleet() is None else "compiled (built ahead of time)"
    print(f"{args.uavs} UAVs, {args.world}, kinematic; {args.loops} loops after 30 of warm-up; "
          f"Algorithm 1 {step};")  # fmt: skip
    print(f"min–max of {args.repeats} repeats, µs of CPU per UAV-loop (shared machine)\n")
    cold = f" | caches cold ({args.cold} MB written between turns)" if colds else ""
    print(f"| phase | µs per UAV-loop{cold} |")
    print("|---|---:|" + ("---:|" if colds else ""))
    for name in PHASES:
        values = [r[0][name] for r in runs]
        cold_values = [r[0][name] for r in colds]
        print(f"| {name} | {min(values):.0f}–{max(values):.0f} |"
              + (f" {min(cold_values):.0f}–{max(cold_values):.0f} |" if colds else ""))  # fmt: skip
    share = [r[2] for r in runs]
    step = [r[0][PHASES[4]] for r in runs]
    print(f"| … of which obstacle queries (cProfile) | {min(share):.0%}–{max(share):.0%} of step, "
          f"{min(s * f for s, f in zip(step, share, strict=True)):.0f}–"
          f"{max(s * f for s, f in zip(step, share, strict=True)):.0f} |")  # fmt: skip
    sums = [sum(r[0].values()) for r in runs]
    cold_sums = [sum(r[0].values()) for r in colds]
    print(f"| **sum of the loop's own work** | {min(sums):.0f}–{max(sums):.0f} |"
          + (f" {min(cold_sums):.0f}–{max(cold_sums):.0f} |" if colds else ""))  # fmt: skip
    print(f"| Zenoh: 2 puts + 1 batch callback + hand-off (router included) | "
          f"{min(zen):.0f}–{max(zen):.0f} |")  # fmt: skip
    print(f"| Zenoh: 2 puts + 1 batch polled by the main thread (router included) | "
          f"{min(zen_polled):.0f}–{max(zen_polled):.0f} |")  # fmt: skip
    gcs = [r[5] for r in runs]
    print("| garbage collector: collections gen0 / gen1 / gen2 per UAV-loop, µs in it | "
          + " ; ".join(f"{g[0]:.2f} / {g[1]:.3f} / {g[2]:.4f}, {g[3]:.0f} µs" for g in gcs)
          + " |")  # fmt: skip
    radio = [r[1] for r in runs]
    print(f"\nradio (relay.tick x 10 a loop, coalesced, sent ahead: decide + encode + put, "
          f"MemoryBus): {min(radio):,.0f}–{max(radio):,.0f} µs a loop at {args.uavs}")  # fmt: skip
    print(f"payloads: {runs[0][3]}")
    assert profiled is not None
    print(f"\ncProfile of the UAVs' loop work (decode to truth), one more run, "
          f"{args.loops} loops x {args.uavs} UAVs (profiler overhead included):\n")  # fmt: skip
    print("\n".join(profile_table(profiled, args.loops * args.uavs)))
    for n in args.real:
        real_report(n, args.duration)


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


if __name__ == "__main__":
    main()

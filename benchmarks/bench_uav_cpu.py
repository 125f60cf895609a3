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
import os
import pstats
import threading
import time
from collections import defaultdict
from pathlib import Path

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
from swarmnet.runtime.proc import Inbox
from swarmnet.runtime.timing import RX_WINDOW_S, LoopTiming, step_phase_s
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
    n: int, warm: int, loops: int, world: str = "nav_3d_5", profile: bool = False
) -> tuple[dict[str, float], float, float, dict, pstats.Stats | None]:
    """µs per UAV-loop by phase, the radio's µs per tick, obstacle share of step, payloads,
    and (``profile``) a cProfile of every UAV's loop work over the measured loops."""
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
    return per, radio_ns / 1e3 / loops, own / total if total else 0.0, sizes, out_stats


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


def thread_cpu(pids: list[int]) -> dict[tuple[int, int], tuple[str, float, int]]:
    """Per thread of ``pids``: (name, CPU seconds, context switches)."""
    out = {}
    for pid in pids:
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                stat = (task / "stat").read_text()
                status = (task / "status").read_text()
            except OSError:
                continue
            name = stat[stat.index("(") + 1 : stat.rindex(")")]
            fields = stat.rsplit(")", 1)[1].split()
            switches = sum(
                int(line.split()[1]) for line in status.splitlines() if "ctxt_switches" in line
            )
            out[pid, int(task.name)] = (name, (int(fields[11]) + int(fields[12])) / TICKS, switches)
    return out


def by_thread_name(
    a: dict[tuple[int, int], tuple[str, float, int]],
    b: dict[tuple[int, int], tuple[str, float, int]],
) -> dict[str, tuple[float, int]]:
    """CPU seconds and switches per thread name between two samples (threads in both)."""
    out: dict[str, tuple[float, int]] = {}
    for key, (name, cpu, switches) in b.items():
        if key in a:
            if name != "python":
                group = "zenoh " + name.split("-")[0]  # rx-0, rx-1: the rx runtime's workers
            else:  # the main thread, or a zenoh-python thread running our callbacks
                group = "main (the loop)" if key[0] == key[1] else "python callbacks"
            c, sw = out.get(group, (0.0, 0))
            out[group] = (c + cpu - a[key][1], sw + switches - a[key][2])
    return out


def real_run(n: int, duration: float) -> dict[str, float]:
    """µs of CPU per UAV-loop by process class of a realtime ``swarm run`` (radio: per tick)."""
    import contextlib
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
        t0 = thread_cpu(classes["uav"])
        w0 = time.monotonic()
        time.sleep(max(1.0, duration / 2.0))  # well before the end, also on a loaded machine
        c1 = {name: cpu_seconds(group) for name, group in classes.items()}
        t1 = thread_cpu(classes["uav"])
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
    loops = wall * 10.0 * n
    for name, (cpu, switches) in sorted(by_thread_name(t0, t1).items()):
        out_[f"uav thread {name}: µs per UAV-loop"] = cpu / loops * 1e6
        out_[f"uav thread {name}: switches per UAV-loop"] = switches / loops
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
    parser.add_argument("--real-only", action="store_true", help="part 3 only")
    args = parser.parse_args()
    if args.real_only:
        args.repeats = 0
    for n in args.real if args.real_only else ():
        real_report(n, args.duration)
    if args.real_only:
        return
    runs = [in_process(args.uavs, 30, args.loops, args.world) for _ in range(args.repeats)]
    profiled = in_process(args.uavs, 30, args.loops, args.world, profile=True)[4]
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
    """Part 3 for ``n`` UAVs, printed: CPU by process class, then by UAV thread."""
    load = os.getloadavg()[0]
    result = real_run(n, duration)
    print(f"\nswarm run, {n} UAVs, realtime, load average {load:.1f} before: "
          + ", ".join(f"{name} {value:,.2f}" for name, value in sorted(result.items())
                      if " thread " not in name))  # fmt: skip
    print("\n| UAV process thread | µs per UAV-loop | switches per UAV-loop |\n|---|---:|---:|")
    for name in sorted(k for k in result if k.endswith(": µs per UAV-loop")):
        thread = name.removeprefix("uav thread ").removesuffix(": µs per UAV-loop")
        switches = result[f"uav thread {thread}: switches per UAV-loop"]
        print(f"| {thread} | {result[name]:,.0f} | {switches:.1f} |")


if __name__ == "__main__":
    main()

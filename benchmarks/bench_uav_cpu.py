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

Parts 1 and 2 live in ``uav_cpu_loop.py`` and ``uav_cpu_zenoh.py``, part 3 in ``uav_cpu_real.py``
(its /proc thread counters in ``uav_cpu_threads.py``); this script runs them and prints the tables.
"""

from __future__ import annotations

import argparse

from uav_cpu_loop import PHASES, in_process, profile_table
from uav_cpu_real import real_report
from uav_cpu_zenoh import zenoh_loop

from swarmnet.runtime.uav_kernel import step_fleet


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
    step_us = [r[0][PHASES[4]] for r in runs]
    print(f"| … of which obstacle queries (cProfile) | {min(share):.0%}–{max(share):.0%} of step, "
          f"{min(s * f for s, f in zip(step_us, share, strict=True)):.0f}–"
          f"{max(s * f for s, f in zip(step_us, share, strict=True)):.0f} |")  # fmt: skip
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


if __name__ == "__main__":
    main()

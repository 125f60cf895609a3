"""What recording ``run.mcap`` costs ``swarm sim``, at 9, 100 and 1000 UAVs (one core).

    flock /work/bench.lock .venv/bin/python benchmarks/bench_record.py [--repeat 3]
        [--sizes 9 100 1000] [--gathered 30]

Per size: ``simulate()`` without a recorder and with a ``RunRecorder`` writing a temporary
``run.mcap`` (median of ``--repeat`` runs, 1000 UAVs once), the difference per loop and as a
share of the loop, and the file's size. Then the recorder alone: the run's recorder calls are
captured once and replayed into a fresh ``RunRecorder`` (so the simulation's own time is out),
for each chunk compression, followed by a cProfile table of the replay at each size.

Worlds: ``forest9_3d`` (9 UAVs, 60 s), the same forest grown to 100 UAVs (spread with
sqrt(N), 10 s) and the free-space 1000-UAV swarm of ``bench_sim.py`` (20 m radio, 3 s from
take-off, when every UAV joins its neighbours: the most events a loop). ``--gathered T``
(0: not run) adds the same 1000-UAV swarm flown T + 3 s, its recorder calls captured from
t = T s on, once gathered (~270 neighbours a UAV at 30 s, the most ids a loop), to the
recorder-alone tables and profiles. Prints markdown.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import pstats
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder
from swarmnet.scenario import Scenario
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def scenario_of(n: int) -> Scenario:
    """The benchmarked world for ``n`` UAVs (see the module docstring)."""
    if n <= 9:
        return load_scenario(WORLDS / "forest9_3d.toml", uavs=n, duration_s=60.0)
    if n < 1000:
        spread = 5.0 * math.sqrt(n / 9.0)
        grow = [f"groups.0.spread_m={spread:.2f}", f"forest.clear_m={spread * 1.6:.2f}"]
        return load_scenario(WORLDS / "forest9_3d.toml", uavs=n, duration_s=10.0, overrides=grow)
    grow_by = math.sqrt(n / 5.0)
    free = [
        f"groups.0.spread_m={5.0 * grow_by:.2f}",
        f"goal.tolerance_m={5.0 * grow_by:.2f}",
        "radio.range_m=20",
    ]
    return load_scenario(WORLDS / "nav_3d_5.toml", uavs=n, duration_s=3.0, overrides=free)


class Capture:
    """Stands in for a ``RunRecorder`` and keeps every call, to replay into a real one;
    with ``start_t``, only the calls from simulated time ``start_t`` on."""

    def __init__(self, start_t: float = 0.0) -> None:
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        self._seen = 0
        self._start_t = start_t - 1e-9

    def loop(self, *args: Any) -> None:
        if args[1] >= self._start_t:
            self.calls.append(("loop", args))

    def loop_arrays(self, *args: Any) -> None:
        if args[1] >= self._start_t:
            copies = tuple(a.copy() if hasattr(a, "copy") else a for a in args)
            self.calls.append(("loop_arrays", copies))

    def event(self, *args: Any) -> None:
        if args[0] >= self._start_t:
            self.calls.append(("event", args))

    def record_events(self, events: list[dict[str, Any]]) -> None:
        new = [dict(e) for e in events[self._seen :] if not e.get("recorded")]
        for e in events[self._seen :]:
            e["recorded"] = True
        self._seen = len(events)
        new = [e for e in new if e["t"] >= self._start_t]
        self.calls.append(("record_events", (new,)))

    def radio_stats(self, *args: Any) -> None:
        if args[0] >= self._start_t:
            self.calls.append(("radio_stats", args))

    @property
    def loops(self) -> int:
        return sum(name.startswith("loop") for name, _ in self.calls)

    def replay(self, recorder: RunRecorder) -> None:
        events: list[dict[str, Any]] = []  # the run's list, grown as it grew
        for name, args in self.calls:
            if name == "record_events":
                events += [dict(e) for e in args[0]]
                recorder.record_events(events)
            else:
                getattr(recorder, name)(*args)


def median_times(run: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median (wall, CPU) seconds of ``run()``: CPU time (this process) moves far less than
    wall time with the load of a shared machine."""
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        run()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus)


def recorded(scenario: Scenario, sizes: list[int]) -> Callable[[], object]:
    """``simulate`` recording to a temporary run.mcap; its size goes into ``sizes``."""

    def run() -> object:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "run.mcap"
            with RunRecorder(path, scenario.meta()) as rec:
                result = simulate(scenario, recorder=rec)
            sizes.append(path.stat().st_size)
        return result

    return run


def replayed(capture: Capture, scenario: Scenario, compression: str) -> tuple[float, float, int]:
    """(wall s, CPU s, bytes) of the captured calls replayed into a RunRecorder."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        wall, cpu = time.perf_counter(), time.process_time()
        with RunRecorder(path, scenario.meta(), compression=compression) as rec:
            capture.replay(rec)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        return wall, cpu, path.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 100, 1000])
    parser.add_argument("--gathered", type=float, default=30.0)
    parser.add_argument("--profile-lines", type=int, default=14)
    args = parser.parse_args()
    when = time.strftime("%H:%M", time.gmtime())
    print(f"load average {os.getloadavg()[0]:.1f} (2 shared cores), {when} UTC\n")
    print("| UAVs | world | loops | simulate() CPU s | with RunRecorder CPU s | recording ms a "
          "loop, CPU (wall) | share of the loop, CPU | run.mcap MB |")  # fmt: skip
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    captures: dict[str, tuple[Scenario, Capture]] = {}
    for n in args.sizes:
        sc = scenario_of(n)
        repeat = args.repeat if n < 1000 else 1
        # The capture first: it also warms what a first run loads (numba's cache above 10,000
        # UAV-loops), which made the 1000-UAV row's one bare run the slower one.
        capture = Capture()
        simulate(sc, recorder=capture)  # type: ignore[arg-type]
        captures[str(n)] = (sc, capture)
        bare, bare_cpu = median_times(lambda sc=sc: simulate(sc), repeat)  # type: ignore[misc]
        sizes: list[int] = []
        rec, rec_cpu = median_times(recorded(sc, sizes), repeat)
        cpu_ms, wall_ms = (rec_cpu - bare_cpu) / sc.loops * 1e3, (rec - bare) / sc.loops * 1e3
        print(f"| {n} | {sc.meta()['name']} | {sc.loops} | {bare_cpu:.2f} | {rec_cpu:.2f} | "
              f"{cpu_ms:.2f} ({wall_ms:.2f}) | {(rec_cpu - bare_cpu) / bare_cpu:.0%} | "
              f"{sizes[-1] / 1e6:.1f} |", flush=True)  # fmt: skip
    if args.gathered > 0:
        sc = replace(scenario_of(1000), duration_s=args.gathered + 3.0)
        capture = Capture(start_t=args.gathered)
        simulate(sc, recorder=capture)  # type: ignore[arg-type]
        captures[f"1000, gathered ({args.gathered:g}-{args.gathered + 3:g} s)"] = (sc, capture)

    print("\nThe recorder alone (the captured calls replayed), by chunk compression:\n")
    print("| UAVs | compression | ms a loop, CPU (wall) | run.mcap MB |")
    print("|---:|---|---:|---:|")
    for n, (sc, capture) in captures.items():
        for compression in ("zstd", "lz4", "none"):
            wall, cpu, size = replayed(capture, sc, compression)
            loops = capture.loops
            print(f"| {n} | {compression} | {cpu / loops * 1e3:.2f} "
                  f"({wall / loops * 1e3:.2f}) | {size / 1e6:.1f} |", flush=True)  # fmt: skip

    for n, (sc, capture) in captures.items():
        profile = cProfile.Profile()
        with (
            tempfile.TemporaryDirectory() as tmp,
            RunRecorder(Path(tmp) / "r.mcap", sc.meta()) as rec,
        ):
            profile.enable()
            capture.replay(rec)
            profile.disable()
        text = io.StringIO()
        stats = pstats.Stats(profile, stream=text).sort_stats("tottime")
        stats.print_stats(args.profile_lines)
        print(f"\nProfile of the replay, {n} UAVs, {capture.loops} loops:\n")
        print("```\n" + text.getvalue().strip() + "\n```")


if __name__ == "__main__":
    main()

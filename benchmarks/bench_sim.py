"""How fast ``swarm sim`` runs: simulated seconds per wall second, by swarm size and engine.

    flock /work/bench.lock .venv/bin/python benchmarks/bench_sim.py [--repeat 3] [--rows ...]

One process, so one core. Per row the median of ``--repeat`` runs of ``simulate()`` with the
batch engine (the default) and, for the small rows, the reference engine; then ``swarm sim``
as a user runs it (a subprocess: start-up, recording ``run.mcap`` and ``metrics.json``
included), with its peak memory. Ends with a cProfile table of the batch engine on
``forest9_3d``. Prints markdown (the README's "Speed" table comes from here).

Rows: ``forest9_3d`` with 9 UAVs (the thesis's world, 120 s), 25 and 100 UAVs (30 s) with the
take-off density kept (spread grows with sqrt(N)), multirotor 9 and 30 UAVs (10 s; 30 flies
as one array batch), and the large free-space swarm (``swarm_nav_3d``: N UAVs to a goal,
spread and goal tolerance grown with sqrt(N), a 20 m radio). ``--rows 1000goal`` (not run by
default: minutes) flies 1000 UAVs 180 s to the goal through a 2-40 m band, a 10 m radio.

``--scaling 1000 2000 5000`` adds the scaling table: the free-space swarm at each size for
``--scaling-duration`` simulated seconds, each in its own process (``simulate()``, no
recording) so that its peak memory (``ru_maxrss``) is its own.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from host_speed import HOST_NOTE, HostSpeed

from swarmnet.config import load_scenario
from swarmnet.scenario import Scenario
from swarmnet.sim import flock_compiled, simulate

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "worlds"


@dataclass(frozen=True)
class Row:
    """One benchmarked scenario: a world file with ``swarm sim`` options."""

    label: str
    world: str
    uavs: int | None
    duration_s: float | None
    fidelity: str = "kinematic"
    overrides: tuple[str, ...] = ()
    reference: bool = True
    """Also time the reference engine (too slow for the big rows)."""

    def scenario(self) -> Scenario:
        """The scenario this row flies."""
        return load_scenario(
            WORLDS / f"{self.world}.toml",
            uavs=self.uavs,
            duration_s=self.duration_s,
            fidelity=self.fidelity,
            overrides=list(self.overrides),
        )

    def cli(self, out: Path) -> list[str]:
        """The ``swarm sim`` command line of this row, writing into ``out``."""
        args = [sys.executable, "-m", "cli", "sim", self.world, "--quiet", "--out", str(out)]
        if self.uavs is not None:
            args += ["--uavs", str(self.uavs)]
        if self.duration_s is not None:
            args += ["--duration", str(self.duration_s)]
        args += ["--fidelity", self.fidelity]
        for o in self.overrides:
            args += ["--set", o]
        return args


def forest(n: int) -> tuple[str, ...]:
    """forest9_3d's take-off density for ``n`` UAVs: spread grows with sqrt(N)."""
    spread = 5.0 * math.sqrt(n / 9.0)
    return (f"groups.0.spread_m={spread:.2f}", f"forest.clear_m={spread * 1.6:.2f}")


def free_space(n: int) -> tuple[str, ...]:
    """nav_3d_5 grown to ``n`` UAVs: spread and goal tolerance with sqrt(N), a 20 m radio."""
    grow = math.sqrt(n / 5.0)
    return (
        f"groups.0.spread_m={5.0 * grow:.2f}",
        f"goal.tolerance_m={5.0 * grow:.2f}",
        "radio.range_m=20",
    )


ROWS = {
    "9": Row("forest9_3d, 9 UAVs", "forest9_3d", None, None),
    "25": Row("forest9_3d, 25 UAVs", "forest9_3d", 25, 30.0, overrides=forest(25)),
    "100": Row("forest9_3d, 100 UAVs", "forest9_3d", 100, 30.0, overrides=forest(100)),
    "mr9": Row("forest9_3d, 9 UAVs, multirotor", "forest9_3d", None, 10.0, "multirotor"),
    # The multirotor row as a user runs it: the world's own 120 s, so that start-up (imports,
    # numba loading the compiled flight stack: ~1.2 s in all) weighs what it does in use.
    "mr9full": Row("forest9_3d, 9 UAVs, multirotor, 120 s", "forest9_3d", None, None, "multirotor"),
    "mr30": Row(
        "forest9_3d, 30 UAVs, multirotor",
        "forest9_3d",
        30,
        10.0,
        "multirotor",
        overrides=forest(30),
    ),  # fmt: skip
    "1000": Row(
        "free space, 1000 UAVs", "nav_3d_5", 1000, 20.0, overrides=free_space(1000), reference=False
    ),  # fmt: skip
    # Issue 14's 1000-UAV run to the goal: a 2-40 m altitude band (spawned through it) and a
    # 10 m radio; with the 2-10 m band and a 20 m radio (the row above, 120 s) all 1000
    # reached the goal but one pair collided in the 3-layer crowd at the goal. 180 s: in 120 s
    # UAV 146, spawned alone 122 m from the goal (its nearest 12 m off, out of radio range),
    # was still on its way (999 of 1000).
    "1000goal": Row(
        "free space to the goal, 1000 UAVs, 10 m radio, 2-40 m altitude",
        "nav_3d_5",
        1000,
        180.0,
        overrides=(*free_space(1000), "radio.range_m=10", "altitude.max_m=40"),
        reference=False,
    ),
}
LONG = ("1000goal",)
"""Rows run only when named (``--rows 1000goal``): minutes each."""


def timed(row: Row, engine: str, repeat: int, host: HostSpeed) -> tuple[float, str]:
    """Median wall seconds of ``simulate()`` (scenario loading excluded) and the last run's
    "collisions / penetrations / at goal"; the host's speed taken into ``host`` before each."""
    walls = []
    outcome = "-"
    for _ in range(repeat):
        scenario = row.scenario()
        host.before_run()
        start = time.perf_counter()
        result = simulate(scenario, engine=engine)
        walls.append(time.perf_counter() - start)
        m = result.metrics
        reached = (m["goal"] or {}).get("reached", "-")
        outcome = f"{m['collisions']} / {m['obstacle_penetrations']} / {reached} of {m['uavs']}"
    return statistics.median(walls), outcome


def timed_cli(row: Row, host: HostSpeed) -> tuple[float, float, str]:
    """(wall seconds, peak MB, "collisions / at goal") of ``swarm sim`` in a subprocess,
    recording included; the host's speed taken into ``host`` just before it."""
    with tempfile.TemporaryDirectory() as tmp:
        host.before_run()
        start = time.perf_counter()
        proc = subprocess.Popen(row.cli(Path(tmp)), cwd=ROOT, start_new_session=True)
        try:
            _pid, status, usage = os.wait4(proc.pid, 0)  # this child's own peak memory
        finally:
            if proc.returncode is None and proc.poll() is None:
                proc.kill()
        wall = time.perf_counter() - start
        metrics = json.loads((Path(tmp) / "metrics.json").read_text(encoding="utf-8"))
    if os.waitstatus_to_exitcode(status) not in (0, 1):  # 1: a collision, still a run
        raise SystemExit(f"swarm sim failed: {' '.join(row.cli(Path('OUT')))}")
    goal = metrics["goal"] or {}
    outcome = f"{metrics['collisions']} / {goal.get('reached', '-')} of {metrics['uavs']}"
    return wall, usage.ru_maxrss / 1024.0, outcome


def scaled(n: int, duration_s: float) -> Row:
    """The free-space swarm of ``n`` UAVs (the "1000" row's world and growth)."""
    return Row(f"free space, {n} UAVs", "nav_3d_5", n, duration_s, overrides=free_space(n))


def timed_child(n: int, duration_s: float) -> dict[str, float]:
    """One ``simulate()`` of ``scaled(n, duration_s)`` in a child process: its wall seconds,
    peak MB, collisions, penetrations and UAVs at the goal."""
    code = (
        "import json, sys, time; sys.path.insert(0, sys.argv[1]); import bench_sim as b; "
        "row = b.scaled(int(sys.argv[2]), float(sys.argv[3])); sc = row.scenario(); "
        "t = time.perf_counter(); r = b.simulate(sc); wall = time.perf_counter() - t; "
        "m = r.metrics; print(json.dumps({'wall': wall, 'loops': sc.loops, "
        "'collisions': m['collisions'], 'penetrations': m['obstacle_penetrations'], "
        "'reached': (m['goal'] or {}).get('reached')}))"
    )
    args = [sys.executable, "-c", code, str(Path(__file__).parent), str(n), str(duration_s)]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, start_new_session=True)
    try:
        assert proc.stdout is not None
        out = proc.stdout.read()
        _pid, status, usage = os.wait4(proc.pid, 0)  # this child's own peak memory
    finally:
        if proc.returncode is None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"simulate() of {n} UAVs failed (status {status})")
    result = json.loads(out.decode().strip().splitlines()[-1])
    result["peak_mb"] = usage.ru_maxrss / 1024.0
    return result


def scaling_table(sizes: list[int], duration_s: float) -> None:
    """Print the scaling table, smallest swarm first."""
    print(f"\nScaling, free space ({duration_s:.0f} s simulated, `simulate()` without recording,"
          " one process each):\n")  # fmt: skip
    print("| UAVs | wall s | sim s / wall s | host µs | µs per UAV-loop | UAV-steps per s | "
          "peak MB | collisions / penetrations / at goal |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|---|")
    for n in sorted(sizes):
        host = HostSpeed()
        host.before_run()
        r = timed_child(n, duration_s)
        steps = n * r["loops"]
        print(f"| {n} | {r['wall']:.1f} | {duration_s / r['wall']:.2f}x | {host.cell()} | "
              f"{r['wall'] / steps * 1e6:.0f} | {steps / r['wall']:,.0f} | {r['peak_mb']:.0f} | "
              f"{r['collisions']} / {r['penetrations']} / {r['reached']} of {n} |",
              flush=True)  # fmt: skip


def profile_table(row: Row, lines: int = 18) -> str:
    """The batch engine's cProfile of ``row``, by own time."""
    scenario = row.scenario()
    profiler = cProfile.Profile()
    profiler.enable()
    simulate(scenario)
    profiler.disable()
    buf = io.StringIO()
    stats = pstats.Stats(profiler, stream=buf)
    buf.write(phase_shares(stats) + "\n")
    stats.sort_stats("tottime").print_stats(lines)
    return buf.getvalue()


PHASES = (
    ("odometry (BatchOdometry.measure)", "sim/odometry.py", "measure"),
    ("radio tick (BatchRadio.tick)", "sim/radio.py", "tick"),
    ("tables: hear", "sim/tables.py", "hear"),
    ("tables: prune", "sim/tables.py", "prune"),
    ("tables: neighbours", "sim/tables.py", "neighbours"),
    ("Algorithm 1 (swarm_step_batch)", "core/batch_step.py", "swarm_step_batch"),
    ("Algorithm 1 compiled (CompiledFlock.step)", "sim/flock_compiled.py", "step"),
    ("  of which obstacle hits (steering_hits)", "core/batch_obstacle.py", "steering_hits"),
    ("  of which obstacle hits (hit_kernel, FCL)", "sim/flock_compiled.py", "_fcl_hits"),
    ("  of which the compiled call (step_fleet)", "sim/flock_compiled.py", "step_fleet"),
    ("vehicles (Fleet.fly)", "sim/fleet.py", "fly"),
    ("evaluator (Evaluator.loop)", "swarmnet/evaluator.py", "loop"),
    ("recorder (RunRecorder.loop)", "record", "loop"),
)
"""(label, path suffix, function) of the loop's phases, for the share table."""


def phase_shares(stats: pstats.Stats) -> str:
    """Cumulative time of each phase of the loop and its share of the whole run."""
    table = stats.stats  # type: ignore[attr-defined]
    total = max((ct for (_cc, _nc, _tt, ct, _callers) in table.values()), default=0.0)
    out = ["phase | cumulative s | share", "---|---:|---:"]
    for label, path, func in PHASES:
        ct = sum(v[3] for (f, _line, name), v in table.items() if name == func and path in f)
        if ct:
            out.append(f"{label} | {ct:.3f} | {100.0 * ct / total:.0f} %")
    out.append(f"whole simulate() | {total:.3f} | 100 %")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--rows", nargs="*", default=[k for k in ROWS if k not in LONG], choices=list(ROWS)
    )
    parser.add_argument("--no-cli", action="store_true", help="skip the swarm sim column")
    parser.add_argument("--scaling", type=int, nargs="*", default=[], metavar="N",
                        help="also the scaling table at these sizes (free space)")  # fmt: skip
    parser.add_argument("--scaling-duration", type=float, default=10.0, metavar="S")
    parser.add_argument("--no-profile", action="store_true", help="skip the cProfile tables")
    parser.add_argument("--profile", nargs="+", default=["9"], choices=list(ROWS), metavar="ROW",
                        help="rows to profile (default: 9)")  # fmt: skip
    args = parser.parse_args()

    when = time.strftime("%H:%M", time.gmtime())
    print(f"load average {os.getloadavg()[0]:.1f} (2 shared cores), {when} UTC; simulate() median "
          f"of {args.repeat} runs (rows above 20,000 UAV-loops: one run); swarm sim once; one "
          "process each\n")  # fmt: skip
    print(HOST_NOTE.format(what="run (the reference's, the batch engine's, swarm sim's)") + "\n")
    print("| scenario | sim s | host µs | reference: sim s / wall s | batch: sim s / wall s | "
          "batch µs per UAV-loop | `swarm sim --out` (recording): sim s / wall s | peak MB | "
          "collisions / at goal |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for key in args.rows:
        row = ROWS[key]
        host = HostSpeed()
        scenario = row.scenario()
        sim_s, n = scenario.duration_s, len(scenario.uav_ids)
        repeat = args.repeat if n * scenario.loops <= 20_000 else 1  # the big rows once
        ref = f"{sim_s / timed(row, 'reference', repeat, host)[0]:.1f}x" if row.reference else "-"
        wall, sim_outcome = timed(row, "batch", repeat, host)
        per = wall / (scenario.loops * n) * 1e6
        # Which Algorithm 1 the batch engine ran (sim/flock_compiled.worth_compiling).
        ran = "compiled" if flock_compiled.worth_compiling(scenario) else "interpreted"
        cli, peak, outcome = ("-", "-", f"simulate(): {sim_outcome}")
        if not args.no_cli:
            cli_wall, peak_mb, outcome = timed_cli(row, host)
            cli, peak = f"{sim_s / cli_wall:.1f}x", f"{peak_mb:.0f}"
        print(f"| {row.label} | {sim_s:.0f} | {host.cell()} | {ref} | {sim_s / wall:.1f}x "
              f"({ran}) | {per:.0f} | {cli} | {peak} | {outcome} |", flush=True)  # fmt: skip
    if args.scaling:
        scaling_table(args.scaling, args.scaling_duration)
    if args.no_profile:
        return
    for key in args.profile:
        row = ROWS[key]
        seconds = row.scenario().duration_s
        print(f"\ncProfile of the batch engine, {row.label}, {seconds:.0f} s (by own time):\n")
        print("```")
        print(profile_table(row).strip())
        print("```")


if __name__ == "__main__":
    main()

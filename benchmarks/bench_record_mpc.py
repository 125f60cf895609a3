"""What recording and the MPC cost ``swarm sim``: A/B runs of the same scenario, one core.

    flock /work/bench.lock .venv/bin/python benchmarks/bench_record_mpc.py [--repeat 3]

- recording: ``forest9_3d`` (9 UAVs, 120 s) without a recorder, with ``RunRecorder`` writing
  ``run.mcap`` through ``MessageAdder`` (the default) and through mcap's ``add_message``;
- multirotor: ``forest9_3d`` multirotor (9 UAVs, 10 s) with the MPC's exact plan when no
  constraint binds (the default) and with OSQP on every solve (``exact_when_free=False``),
  followed by a cProfile table of the default.

Medians of ``--repeat`` runs; prints markdown.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, fast_add
from swarmnet.scenario import Scenario
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def median_wall(run: Callable[[], object], repeat: int) -> float:
    """Median wall seconds of ``run()``."""
    walls = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls)


def recorded(scenario: Scenario, fast: bool) -> Callable[[], object]:
    """A run recording to a temporary ``run.mcap`` (through MessageAdder or add_message)."""

    def run() -> object:
        real = fast_add.Writer
        if not fast:
            fast_add.Writer = type(None)  # type: ignore[misc,assignment]  # not recognised
        try:
            with (
                tempfile.TemporaryDirectory() as tmp,
                RunRecorder(Path(tmp) / "run.mcap", scenario.meta()) as rec,
            ):
                return simulate(scenario, recorder=rec)
        finally:
            fast_add.Writer = real  # type: ignore[misc]

    return run


def exact(scenario: Scenario, on: bool) -> Scenario:
    """``scenario`` with the MPC's exact-when-free path on or off."""
    mpc = replace(scenario.flight.mpc, exact_when_free=on)
    return replace(scenario, flight=replace(scenario.flight, mpc=mpc))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    n = args.repeat

    kin = load_scenario(WORLDS / "forest9_3d.toml")
    print(f"forest9_3d, 9 UAVs, {kin.duration_s:.0f} s, median of {n} runs, one process\n")
    print("| run | wall s | sim s / wall s |")
    print("|---|---:|---:|")
    for label, run in (
        ("no recorder", lambda: simulate(kin)),
        ("recording run.mcap (MessageAdder)", recorded(kin, True)),
        ("recording run.mcap (mcap add_message)", recorded(kin, False)),
    ):
        wall = median_wall(run, n)
        print(f"| {label} | {wall:.2f} | {kin.duration_s / wall:.0f}x |", flush=True)

    mr = load_scenario(WORLDS / "forest9_3d.toml", fidelity="multirotor", duration_s=10.0)
    loops = mr.loops * len(mr.uav_ids)
    print(f"\nforest9_3d multirotor, 9 UAVs, {mr.duration_s:.0f} s, median of {n} runs\n")
    print("| MPC | wall s | sim s / wall s | µs per UAV-loop |")
    print("|---|---:|---:|---:|")
    for label, on in (("exact when free (default)", True), ("OSQP every solve", False)):
        sc = exact(mr, on)
        wall = median_wall(lambda sc=sc: simulate(sc), n)  # type: ignore[misc]
        print(
            f"| {label} | {wall:.2f} | {mr.duration_s / wall:.1f}x | {wall / loops * 1e6:.0f} |",
            flush=True,
        )
    profile = cProfile.Profile()
    profile.enable()
    simulate(mr)
    profile.disable()
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(15)
    print("\n```\n" + text.getvalue().strip() + "\n```")


if __name__ == "__main__":
    main()

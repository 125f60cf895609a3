"""Where the wall time of ``swarm sim WORLD --out DIR`` goes, as a user runs it (one core).

    flock /work/bench.lock .venv/bin/python benchmarks/bench_cli_sim.py [--rows 9 100 1000 mr9]
        [--repeat 3] [--profile]

Per row, ``--repeat`` fresh processes each run the ``swarm sim --quiet --out`` command line of
``bench_sim.py``'s row with phase timers around the command's parts; every second of the
process goes to exactly one phase (the innermost running):

- *interpreter*: the process's wall time not seen by the timers (Python's own start-up and
  exit; measured from the parent);
- *imports*: every module import, wherever it happens (``importlib``'s ``_find_and_load``),
  also split by top-level package;
- *world load*: parsing and checking the scenario; *recorder open*: ``RunRecorder()``;
- *compile / cache load*: numba making the compiled twins (``swarmnet.sim.compiled``), or
  loading the modules built ahead of time (``swarmnet.sim.aot``);
- *the loop*: ``simulate()`` less everything below; *recording*: the recorder's calls in
  the loop; *final metrics*: ``Evaluator.finish``; *close*: ``RunRecorder.close``;
- *the end*: the rest of the command (``metrics.json``, the summary, the safety check).

``--profile`` adds a cProfile table of one run of each row (the whole command, imports
included). Prints markdown: the table of docs/benchmarks.md.

The project's bytecode is brought up to date first (``compileall``, as ``scripts/_venv.sh``
does and as any run without ``PYTHONDONTWRITEBYTECODE`` leaves it); ``--source`` measures
without it (the modules of swarmnet and cli compiled from source at every start, as an
editable checkout with ``PYTHONDONTWRITEBYTECODE=1`` and no bytecode runs; the other
packages keep their bytecode).
The child ends with ``cli.main.end_process``, as the installed ``swarm`` script does.
"""

from __future__ import annotations

import argparse
import compileall
import cProfile
import functools
import importlib
import io
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

PHASES = (
    "interpreter",
    "imports",
    "world load",
    "recorder open",
    "compile / cache load",
    "the loop",
    "recording",
    "final metrics",
    "close",
    "the end",
)


class PhaseClock:
    """Wall time by phase: each moment goes to the phase on top of the stack."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = defaultdict(float)
        self._stack = ["the end"]
        self._last = time.perf_counter()

    def push(self, name: str) -> None:
        now = time.perf_counter()
        self.totals[self._stack[-1]] += now - self._last
        self._stack.append(name)
        self._last = now

    def pop(self) -> None:
        now = time.perf_counter()
        self.totals[self._stack.pop()] += now - self._last
        self._last = now

    def timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` with its time (less what nests inside) under ``name``."""

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            self.push(name)
            try:
                return fn(*args, **kwargs)
            finally:
                self.pop()

        return wrapper


def _patch(clock: PhaseClock, module: str, owner: str | None, name: str, phase: str) -> None:
    """Wrap ``module.owner.name`` (``owner`` a class, or None for a module function)."""
    target: Any = importlib.import_module(module)
    if owner is not None:
        target = getattr(target, owner)
    setattr(target, name, clock.timed(phase, getattr(target, name)))


def _compile_from_source(root: Path) -> None:
    """swarmnet's and cli's modules (under ``root``) compiled from their source at import,
    their bytecode unread (the virtualenv's packages, which may sit under ``root`` too, keep
    theirs)."""
    from importlib.machinery import SourceFileLoader

    cached = SourceFileLoader.get_code
    ours = tuple(str(root / package) + os.sep for package in ("swarmnet", "cli"))

    def get_code(self: Any, fullname: str) -> Any:
        path = self.get_filename(fullname)
        if path.startswith(ours):
            return self.source_to_code(self.get_data(path), path)
        return cached(self, fullname)

    SourceFileLoader.get_code = get_code  # type: ignore[method-assign]


def child(argv: list[str], report: Path, profile: Path | None) -> None:
    """Run ``swarm`` with ``argv`` under the phase timers; write the phases to ``report``
    (and with ``profile``, a cProfile of it all there)."""
    start = time.perf_counter()
    profiler = cProfile.Profile() if profile is not None else None
    if profiler is not None:
        profiler.enable()
    clock = PhaseClock()
    bootstrap: Any = sys.modules["importlib._bootstrap"]
    find_and_load = bootstrap._find_and_load

    def timed_import(name: str, import_: Any) -> Any:
        clock.push("import " + name.partition(".")[0])
        try:
            return find_and_load(name, import_)
        finally:
            clock.pop()

    bootstrap._find_and_load = timed_import  # what the import statement calls, each time
    if os.environ.get("BENCH_CLI_SOURCE"):
        _compile_from_source(ROOT)
    import cli.main

    try:  # numpy as cmd_sim loads it (one OpenBLAS thread), before the patches import it
        from cli.blas_threads import import_numpy_on_one_thread
    except ImportError:  # a tree from before it
        pass
    else:
        import_numpy_on_one_thread()

    # Patched where the command looks them up (cli.main imports inside cmd_sim).
    cli.main.load_scenario_args = clock.timed("world load", cli.main.load_scenario_args)  # type: ignore[attr-defined]
    for owner, name, phase in (
        (None, "simulate", "the loop"),
        ("RunRecorder", "__init__", "recorder open"),
        ("RunRecorder", "loop", "recording"),
        ("RunRecorder", "loop_arrays", "recording"),
        ("RunRecorder", "event", "recording"),
        ("RunRecorder", "record_events", "recording"),
        ("RunRecorder", "radio_stats", "recording"),
        ("RunRecorder", "close", "close"),
    ):
        # swarmnet.record's RunRecorder is the writer's class: patched once for both.
        module = "swarmnet.sim" if owner is None else "swarmnet.record.writer"
        _patch(clock, module, owner, name, phase)
    _patch(clock, "swarmnet.sim.batch", None, "simulate", "the loop")
    _patch(clock, "swarmnet.evaluator", "Evaluator", "finish", "final metrics")
    _patch(clock, "swarmnet.sim.compiled", None, "twins", "compile / cache load")
    _patch(clock, "swarmnet.sim.compiled", None, "warm", "compile / cache load")
    _patch(clock, "swarmnet.sim.aot", None, "load", "compile / cache load")
    code = cli.main.main(argv)
    clock.pop()  # "the end"
    if profiler is not None and profile is not None:
        profiler.disable()
        profiler.dump_stats(str(profile))
    totals = dict(clock.totals)
    totals["_child_s"] = time.perf_counter() - start
    totals["_code"] = code
    report.write_text(json.dumps(totals))


def run_once(
    args: list[str], profile: Path | None = None, source: bool = False
) -> dict[str, float]:
    """One ``swarm`` process under the timers: its phases in seconds (with ``interpreter``)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        if source:
            env["BENCH_CLI_SOURCE"] = "1"
        report = Path(tmp) / "phases.json"
        command = [sys.executable, str(Path(__file__).resolve()), "--child", str(report)]
        command.append("-" if profile is None else str(profile))
        started = time.perf_counter()
        proc = subprocess.Popen([*command, "--", *args], cwd=ROOT, env=env, start_new_session=True)
        # A blocking wait, bounded by a timer: Popen.wait(timeout=...) polls every 50 ms and
        # so rounded every wall figure of this table up to its grid (+0-50 ms).
        timer = threading.Timer(1800, proc.kill)
        timer.start()
        try:
            _pid, status, _usage = os.wait4(proc.pid, 0)
            wall = time.perf_counter() - started
            code = proc.returncode = os.waitstatus_to_exitcode(status)
        finally:
            timer.cancel()
            if proc.returncode is None:
                proc.kill()
                proc.wait(timeout=10)
        if code not in (0, 1):
            raise SystemExit(f"swarm {' '.join(args)} failed with {code}")
        totals: dict[str, float] = json.loads(report.read_text(encoding="utf-8"))
    totals["interpreter"] = wall - totals.pop("_child_s")
    totals["_wall"] = wall
    return totals


def phase_of(totals: dict[str, float], phase: str) -> float:
    if phase == "imports":
        return sum(v for k, v in totals.items() if k.startswith("import "))
    return totals.get(phase, 0.0)


def main() -> None:
    if len(sys.argv) > 3 and sys.argv[1] == "--child":
        profile = None if sys.argv[3] == "-" else Path(sys.argv[3])
        child(sys.argv[sys.argv.index("--") + 1 :], Path(sys.argv[2]), profile)
        os._exit(0)  # as ``python -m cli`` ends
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_sim import ROWS
    from host_speed import HOST_NOTE, HostSpeed

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", default=["9", "100", "1000", "mr9"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--profile", action="store_true", help="add a cProfile table per row")
    parser.add_argument("--profile-lines", type=int, default=25)
    parser.add_argument(
        "--source", action="store_true", help="swarmnet and cli compiled from source each start"
    )
    args = parser.parse_args()
    for package in ("swarmnet", "cli"):
        compileall.compile_dir(str(ROOT / package), quiet=1)
    bytecode = "from source at every start" if args.source else "bytecode cached"
    when = time.strftime("%H:%M", time.gmtime())
    print(f"load average {os.getloadavg()[0]:.1f} (2 shared cores), {when} UTC, "
          f"median of {args.repeat} processes a row, wall seconds; swarmnet and cli: "
          f"{bytecode}\n")  # fmt: skip
    print(HOST_NOTE.format(what="process") + "\n")
    print("| row | sim s | wall s | sim s / wall s | host µs | " + " | ".join(PHASES) + " |")
    print("|---|---:|---:|---:|---:|" + "---:|" * len(PHASES))
    packages: dict[str, dict[str, float]] = {}
    for key in args.rows:
        row = ROWS[key]
        sim_s = row.scenario().duration_s
        runs = []
        host = HostSpeed()
        for _ in range(args.repeat):
            host.before_run()
            with tempfile.TemporaryDirectory() as out:
                runs.append(run_once(row.cli(Path(out))[3:], source=args.source))
        wall = statistics.median(r["_wall"] for r in runs)
        cells = [f"{statistics.median(phase_of(r, p) for r in runs):.3f}" for p in PHASES]
        print(f"| {row.label} | {sim_s:g} | {wall:.2f} | {sim_s / wall:.1f}x | "
              f"{host.cell()} | " + " | ".join(cells) + " |",
              flush=True)  # fmt: skip
        names = {k for r in runs for k in r if k.startswith("import ")}
        packages[row.label] = {k[7:]: statistics.median(r.get(k, 0.0) for r in runs) for k in names}
    print("\nImports by top-level package (seconds, median; packages under 10 ms left out):\n")
    for label, by in packages.items():
        top = sorted(by.items(), key=lambda kv: -kv[1])
        text = ", ".join(f"{k} {v:.3f}" for k, v in top if v >= 0.010)
        print(f"- {label}: {text}")
    if args.profile:
        for key in args.rows:
            row = ROWS[key]
            with tempfile.TemporaryDirectory() as tmp:
                prof = Path(tmp) / "cli.prof"
                run_once(row.cli(Path(tmp) / "out")[3:], profile=prof)
                text = io.StringIO()
                stats = pstats.Stats(str(prof), stream=text).sort_stats("cumulative")
                stats.print_stats(args.profile_lines)
            print(f"\ncProfile of `swarm sim` ({row.label}), the whole command, by cumulative:\n")
            print("```\n" + text.getvalue().strip() + "\n```")


if __name__ == "__main__":
    main()

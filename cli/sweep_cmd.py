"""``swarm sweep``: fly every combination of sizes, layouts, seeds in worker processes.

The cells run in local worker processes (``--jobs``, default the number of cores), or on an
existing Dask distributed scheduler (``--cluster tcp://HOST:PORT``, the ``cluster`` extra).
Every finished cell is appended to ``DIR/results.csv`` at once, so an interrupted sweep
(Ctrl-C, SIGTERM: exit 130) keeps its finished cells and the same command resumes it,
skipping them. ``DIR/sweep.json`` holds what the results depend on (the scenario text, the
overrides, the duration): resuming into a folder of other settings is refused.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from swarmnet.errors import ConfigError, TransportError
from swarmnet.exit_codes import EXIT_INTERRUPTED, EXIT_OK
from swarmnet.sweep import Cell, SweepSpec, check, parse_int_list, run_cell
from swarmnet.sweep_results import ResultsFile, summarize

Handler = Callable[[argparse.Namespace], int]
FIDELITIES = ("kinematic", "multirotor")


def register(sub: Any) -> dict[str, Handler]:
    """Add the ``sweep`` sub-parser to ``sub``; return its handler."""
    from cli.common import add_set_option

    p = sub.add_parser(
        "sweep",
        help="fly a scenario over sizes, forest layouts and seeds (parameter study)",
        description="Fly SCENARIO for every combination of --uavs, --layouts, --seeds and "
        "--fidelity in worker processes; write DIR/results.csv (one row per run), "
        "DIR/summary.json and DIR/sweep.png. Interrupted (Ctrl-C), the same command resumes, "
        "skipping finished cells.",
        epilog="Lists: 9,15,30 or ranges 1-40 or both (1-3,7). Exit codes: 0 done (whatever "
        "the runs gave: see summary.json), 2 bad input, 3 cluster unreachable, 130 interrupted.",
    )
    p.add_argument("scenario", help="scenario file, e.g. worlds/forest9_3d.toml (or its name)")
    p.add_argument("--uavs", metavar="LIST", help="swarm sizes (a single-group scenario)")
    p.add_argument("--layouts", metavar="LIST", help="forest layout seeds (a [forest] scenario)")
    p.add_argument("--seeds", metavar="LIST", help="scenario seeds (default: the scenario's)")
    p.add_argument(
        "--fidelity",
        metavar="F",
        help="kinematic or multirotor, or both as kinematic,multirotor (default: the scenario's)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds of every run")
    add_set_option(p, " in every run (repeatable), as for swarm sim")
    p.add_argument(
        "--keep-density",
        action="store_true",
        help="for sizes other than the scenario's own, grow the spawn spread as sqrt(N/N0) and "
        "keep the forest clear round it (forest.clear_m = 1.6 x spread), as "
        "benchmarks/bench_sim.py does",
    )
    p.add_argument(
        "--jobs", type=int, metavar="N", help="local worker processes (default: the cores)"
    )
    p.add_argument(
        "--cluster",
        metavar="tcp://HOST:PORT",
        help="run the cells on this Dask distributed scheduler instead of local workers "
        "(needs the cluster extra: pip install 'swarmnet[cluster]')",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="results folder")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary table")
    return {"sweep": cmd_sweep}


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """The sweep the arguments describe; bad input is a ConfigError naming the argument."""
    from cli.common import resolve_scenario_path

    path = resolve_scenario_path(args.scenario)
    if not path.is_file():
        raise ConfigError(f"{args.scenario}: no such scenario file")
    fidelities: tuple[str, ...] = ()
    if args.fidelity:
        fidelities = tuple(dict.fromkeys(f.strip() for f in args.fidelity.split(",")))
        if bad := [f for f in fidelities if f not in FIDELITIES]:
            raise ConfigError(f"--fidelity: expected kinematic or multirotor, got {bad[0]!r}")
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration: must be > 0, got {args.duration}")
    return SweepSpec(
        name=path.stem,
        text=path.read_text(encoding="utf-8"),
        overrides=tuple(args.overrides),
        uavs=parse_int_list("--uavs", args.uavs, lo=1) if args.uavs else (),
        layouts=parse_int_list("--layouts", args.layouts) if args.layouts else (),
        seeds=parse_int_list("--seeds", args.seeds) if args.seeds else (),
        fidelities=fidelities,
        duration_s=args.duration,
        keep_density=args.keep_density,
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    """``swarm sweep``: fly every cell not yet in ``results.csv``, then write and print the summary;
    the exit code."""
    from cli.common import err, out, output_dir

    spec = spec_from_args(args)
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs: must be at least 1, got {args.jobs}")
    if args.cluster is not None and not args.cluster.startswith("tcp://"):
        raise ConfigError(f"--cluster: expected tcp://HOST:PORT, got {args.cluster!r}")
    grid = check(spec)
    output_dir(args.out)
    _claim_folder(args.out, spec)
    results = ResultsFile(args.out / "results.csv")
    todo = [c for c in grid if not results.done(c)]
    jobs = args.jobs or os.cpu_count() or 1
    where = args.cluster or f"{min(jobs, max(len(todo), 1))} local worker(s)"
    if not args.quiet:
        err.print(
            f"sweep {spec.name}: {len(grid)} cell(s), {len(grid) - len(todo)} already done, "
            f"{len(todo)} to fly on {where}"
        )
    runner: Runner = DaskRunner(args.cluster) if args.cluster else LocalRunner(jobs)
    interrupted = False
    # SIGINT as KeyboardInterrupt even where it was ignored (a background job of a shell),
    # SIGTERM the same way: both stop the workers and keep what is done.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with _progress(len(grid), len(grid) - len(todo), args.quiet or not err.is_terminal) as tick:
            for cell, row in runner.run(spec, todo):
                results.append(cell, row)
                tick(cell, row)
    except KeyboardInterrupt:
        interrupted = True
        results.settle()
    finally:
        runner.close()
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
    summary = summarize(spec, grid, results.rows.values())
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    figure = _figure(args.out, spec, grid, results)
    if not args.quiet:
        out.print(summary_table(summary))
        wrote = ", ".join(
            str(p) for p in (args.out / "results.csv", args.out / "summary.json", figure) if p
        )
        err.print(f"wrote {wrote}")
    if interrupted:
        err.print(
            f"interrupted: {summary['runs']}/{len(grid)} cells done; run the same command "
            "again to resume"
        )
        return EXIT_INTERRUPTED
    return EXIT_OK


class Runner:
    """Flies cells somewhere and yields ``(cell, row)`` as they finish, in any order."""

    def run(self, spec: SweepSpec, todo: Sequence[Cell]) -> Iterator[tuple[Cell, dict[str, str]]]:
        """Fly the cells of ``todo`` and yield each with its results row as it finishes."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop whatever is still running (an interrupt) and release the workers."""


def _fly(job: tuple[SweepSpec, Cell]) -> tuple[Cell, dict[str, str]]:
    spec, cell = job
    return cell, run_cell(spec, cell)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent decides, the workers carry on until
    # it terminates them, so no worker dies half-way through writing nothing in particular.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalRunner(Runner):
    """A pool of ``jobs`` spawned worker processes (spawn: the parent may hold threads)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self._pool: Any = None

    def run(self, spec: SweepSpec, todo: Sequence[Cell]) -> Iterator[tuple[Cell, dict[str, str]]]:
        """Fly ``todo`` on a pool of spawned processes, yielding cells as they finish."""
        if not todo:
            return
        ctx = multiprocessing.get_context("spawn")
        self._pool = ctx.Pool(min(self.jobs, len(todo)), initializer=_ignore_sigint)
        yield from self._pool.imap_unordered(_fly, [(spec, c) for c in todo], chunksize=1)

    def close(self) -> None:
        """Terminate the pool's workers (what they were flying is lost) and wait for them."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None


class DaskRunner(Runner):
    """The cells as tasks on a Dask distributed scheduler the user already runs.

    Its workers need swarmnet installed; the scenario travels as text in each task.
    """

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError(
                "--cluster: needs Dask distributed (pip install 'swarmnet[cluster]')"
            ) from None
        try:
            self._client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise TransportError(f"--cluster {address}: cannot reach the scheduler: {exc}") from exc
        self._futures: list[Any] = []

    def run(self, spec: SweepSpec, todo: Sequence[Cell]) -> Iterator[tuple[Cell, dict[str, str]]]:
        """Submit ``todo`` as tasks to the scheduler and yield cells as they finish."""
        from distributed import as_completed

        if not todo:
            return
        tag = uuid.uuid4().hex[:8]
        self._futures = [
            self._client.submit(_fly, (spec, c), key=f"swarm-sweep-{tag}-{i}", pure=False)
            for i, c in enumerate(todo)
        ]
        for future in as_completed(self._futures):
            yield future.result()

    def close(self) -> None:
        """Cancel the tasks still pending and disconnect from the scheduler."""
        if self._futures:
            self._client.cancel(self._futures)
        self._client.close()


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def _claim_folder(folder: Path, spec: SweepSpec) -> None:
    """Write ``sweep.json``, or refuse a folder that holds a sweep of other settings."""
    path = folder / "sweep.json"
    mine = spec.identity()
    if path.exists():
        try:
            theirs = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            theirs = None
        if theirs != mine:
            what = "unreadable" if theirs is None else _difference(theirs, mine)
            raise ConfigError(
                f"--out: {folder} holds a sweep of other settings ({what}); use another folder"
            )
        return
    path.write_text(json.dumps(mine, indent=2) + "\n", encoding="utf-8")


def _difference(theirs: dict[str, Any], mine: dict[str, Any]) -> str:
    keys = [k for k in mine if theirs.get(k) != mine[k]]
    return "different " + ", ".join("scenario file" if k == "text" else k for k in keys)


class _Ticker:
    """Progress: a rich bar on a terminal, else one line per finished cell on stderr."""

    def __init__(self, total: int, done: int, plain: bool) -> None:
        self.total, self.done, self.plain = total, done, plain
        self.failed = 0
        self.start = time.monotonic()
        self._bar: Any = None
        self._task: Any = None

    def __enter__(self) -> Callable[[Cell, dict[str, str]], None]:
        if not self.plain:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            from cli.common import err

            self._bar = Progress(
                TextColumn("[bold]sweep[/]"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[failed]} failed"),
                TimeRemainingColumn(),
                console=err.console(),
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task(
                "sweep", total=self.total, completed=self.done, failed=0
            )
        return self.tick

    def tick(self, cell: Cell, row: dict[str, str]) -> None:
        from cli.common import err

        self.done += 1
        ok = row["success"] == "true"
        self.failed += not ok
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, failed=self.failed)
            return
        what = "ok" if ok else "FAILED"
        arrived = (
            f", all at the goal at {row['all_reached_at_s']} s" if row["all_reached_at_s"] else ""
        )
        err.print(
            f"[{self.done}/{self.total}] {cell.describe()}: {what}{arrived} ({row['wall_s']} s)",
            markup=False,
        )

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()


def _progress(total: int, done: int, plain: bool) -> _Ticker:
    return _Ticker(total, done, plain)


def _figure(
    folder: Path, spec: SweepSpec, grid: Sequence[Cell], results: ResultsFile
) -> Path | None:
    wanted = {c.key() for c in grid}
    rows = [r for k, r in results.rows.items() if k in wanted]
    if not rows:
        return None
    try:
        from swarmnet.sweep_figure import plot_sweep
    except ImportError:  # pragma: no cover - matplotlib is in the plot and dev extras
        return None
    try:
        return plot_sweep(rows, folder / "sweep.png", f"swarm sweep {spec.name}")
    except ImportError:
        return None


def summary_table(summary: dict[str, Any]) -> Any:
    """The sweep's summary as a rich table: runs, success and time to all-at-goal by swarm size."""
    from rich.table import Table

    rate = summary["success_rate"]
    table = Table(
        title=f"sweep {summary['scenario']} · {summary['runs']}/{summary['cells']} runs · "
        f"success {'–' if rate is None else f'{100 * rate:.1f} %'}"
    )
    for name in ("UAVs", "runs", "success", "all at goal, median (s)", "max (s)"):
        table.add_column(name, justify="right")
    for n, s in summary["by_size"].items():
        times = s["all_reached_at_s"] or {}
        table.add_row(
            str(n),
            str(s["runs"]),
            f"{100 * s['success_rate']:.1f} %",
            f"{times['median']:.1f}" if times else "–",
            f"{times['max']:.1f}" if times else "–",
        )
    ratio = summary["time_to_goal_vs_smallest"]
    if ratio and ratio["max_ratio"] is not None:
        table.caption = (
            f"slowest vs {ratio['reference_uavs']} UAVs in the same layout: "
            f"{ratio['max_ratio']:.2f}x; {len(summary['failing'])} failing cell(s)"
        )
    return table

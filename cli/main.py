"""The ``swarm`` command: one entry point, one sub-command per job.

Exit codes (``swarmnet.exit_codes``): 0 success, 1 the run failed its own safety checks (a
collision or an obstacle penetration), 2 bad input (the message names the key and the value; no
traceback), 3 an infrastructure failure (the bus, a service: the run aborted or lost data it
should have had), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from cli.blas_threads import import_numpy_on_one_thread
from cli.common import (
    err,
    escape,
    load_scenario_args,
    out,
    output_dir,
    resolve_scenario_path,
    scenario_options,
    summary_table,
)
from cli.help_text import finish_help
from cli.start_up_heap import StartUpHeap
from swarmnet.errors import ConfigError, SafetyError, SwarmError
from swarmnet.exit_codes import (
    EXIT_BAD_INPUT,
    EXIT_INFRASTRUCTURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_SAFETY,
)


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one clear line (its default is 2 as well)."""

    def error(self, message: str, prog: str | None = None) -> None:  # type: ignore[override]
        err.print(f"[bold red]error:[/] {message}  (see: {prog or self.prog} --help)")
        raise SystemExit(EXIT_BAD_INPUT)

    def parse_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        # argparse reports a sub-command's unknown options from the top parser, whose help
        # does not list them; point at the sub-command's own.
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            command = getattr(parsed, "command", None)
            prog = f"{self.prog} {command}" if command else self.prog
            self.error(f"unrecognized arguments: {' '.join(extras)}", prog)
        return parsed


OWN_COMMANDS = ("sim", "check", "plot")
"""The sub-commands this module defines (the others come from the modules ``build_parser``
registers)."""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``swarm`` argument parser with every sub-command; ``only`` one of ``OWN_COMMANDS``:
    that one's parser alone, without importing the other commands' modules (~50 ms of
    ``swarm sim``'s start-up)."""
    parser = _Parser(
        prog="swarm",
        description=(
            "swarmnet: a decentralized UAV swarm (Boids + navigation + obstacle avoidance, "
            "Algorithm 1 of the source thesis), run in one process or one process per UAV."
        ),
        epilog=(
            "Exit codes: 0 ok, 1 collision or penetration, 2 bad input, "
            "3 infrastructure failure, 130 interrupted.\n\n"
            "Examples:\n  swarm sim forest9_3d --out out/f9\n  swarm run nav_3d_5 --out out/run\n"
            "  swarm COMMAND --help"
        ),
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )

    sim = sub.add_parser(
        "sim",
        help="simulate a scenario in this process",
        description="Run every UAV of SCENARIO in this process over an in-memory bus.",
    )
    scenario_options(sim)
    sim.add_argument("--plot", action="store_true", help="also draw the figures into --out DIR")
    sim.add_argument("--quiet", action="store_true", help="no progress bar, no summary table")
    sim.add_argument(
        "--engine",
        choices=("batch", "reference"),
        default="batch",
        help="batch: the swarm as arrays (default); reference: one object per UAV over an "
        "in-memory bus (the same run, bit for bit, slower)",
    )
    from cli.live_opts import add_foxglove_option

    add_foxglove_option(sim, sim=True)

    check = sub.add_parser(
        "check",
        help="validate a scenario file",
        description="Load and validate SCENARIO; print a summary or the problem (exit 2).",
    )
    check.add_argument("scenario", nargs="+", help="scenario file(s)")

    plot = sub.add_parser(
        "plot",
        help="draw the figures of a run folder",
        description="Draw thesis-style PNG figures from DIR/run.mcap (needs the plot extra).",
    )
    plot.add_argument("dir", type=Path, help="a run folder written by --out")
    plot.add_argument(
        "--loops",
        type=int,
        nargs="+",
        metavar="T",
        help="loops t at which to show positions and velocity arrows",
    )
    if only in OWN_COMMANDS:
        finish_help(parser)
        return parser
    # Sub-commands of the distributed runtime and of the tools live in their own modules,
    # each adding its sub-parsers and handlers.
    from cli import fault_cmd, runtime_cmds, tool_cmds

    COMMANDS.update(runtime_cmds.register(sub, scenario_options))
    COMMANDS.update(fault_cmd.register(sub))
    COMMANDS.update(tool_cmds.register(sub, scenario_options))
    from cli import sweep_cmd

    COMMANDS.update(sweep_cmd.register(sub))
    finish_help(parser)
    return parser


def cmd_sim(args: argparse.Namespace) -> int:
    """``swarm sim``: simulate in this process; metrics.json and run.mcap with --out."""
    # No garbage collection while the imports and the set-up only add to the heap (~20 ms).
    with StartUpHeap() as heap:
        import_numpy_on_one_thread()  # OpenBLAS's thread pool: ~50 ms of start-up
        return _sim(args, heap)


def _sim(args: argparse.Namespace, heap: StartUpHeap) -> int:
    from cli.live_opts import Pacer, open_foxglove
    from swarmnet.evaluation import check_safety
    from swarmnet.record import RunRecorder
    from swarmnet.sim import simulate

    scenario = load_scenario_args(args)
    live = open_foxglove(args, lambda text: err.print(text))  # rich only if it speaks
    recorder = None
    if args.out is not None:
        output_dir(args.out)
    if args.out is not None or live is not None:
        path = None if args.out is None else args.out / "run.mcap"
        recorder = RunRecorder(path, scenario.meta(), live=live)
    if args.engine == "batch" and not args.quiet:
        from swarmnet.sim import flight_compiled, flock_compiled

        # Algorithm 1's kernel brings the radio's and the tables' with it (sim/batch.py).
        if flock_compiled.compile_pending(scenario) or (
            scenario.fidelity == "multirotor" and flight_compiled.compile_pending()
        ):
            err.print("compiling the simulator's kernels (first run after an install or an")
            err.print("update; 10-30 s, then cached)")
    # The live view is paced at --speed x real time; a plain simulation runs flat out.
    pace = None if live is None else Pacer(scenario.swarm.loop_period_s, args.speed or 1.0)
    heap.loop_starts()
    try:
        if args.quiet or not err.is_terminal:
            paced = None if pace is None else _paced(pace)
            result = simulate(scenario, recorder=recorder, progress=paced, engine=args.engine)
        else:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            with Progress(
                TextColumn(f"[bold]{scenario.name}[/] seed {scenario.seed}"),
                BarColumn(),
                TextColumn("loop {task.completed}/{task.total}"),
                TimeRemainingColumn(),
                console=err.console(),
                transient=True,
            ) as bar:
                task = bar.add_task("sim", total=scenario.loops)

                def progress(k: int, _n: int) -> None:
                    bar.update(task, completed=k)
                    if pace is not None:
                        pace.wait(k)

                result = simulate(
                    scenario, recorder=recorder, progress=progress, engine=args.engine
                )
    finally:
        if recorder is not None:
            recorder.close()
        if live is not None:
            live.close()
    if args.out is not None:
        (args.out / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
        if args.plot:
            from swarmnet.plot import plot_run

            for png in plot_run(args.out):
                err.print(f"wrote {png}")
    if not args.quiet:
        out.print(summary_table(result.metrics))
        if args.out is not None:
            err.print(f"wrote {args.out / 'metrics.json'} and {args.out / 'run.mcap'}")
    check_safety(result.metrics)  # SafetyError: exit code 1, after everything is written
    return EXIT_OK


def _paced(pace: Any) -> Callable[[int, int], None]:
    """``simulate``'s progress callback that holds each loop back to the live view's pace."""
    return lambda k, _n: pace.wait(k)


def cmd_check(args: argparse.Namespace) -> int:
    """``swarm check``: validate scenario files."""
    from swarmnet.config import load_scenario

    for name in args.scenario:
        s = load_scenario(resolve_scenario_path(name))
        goal = f", goal {list(s.goal.position)}" if s.goal else ""
        faults = f", {len(s.faults)} fault(s)" if s.faults else ""
        out.print(
            f"[green]ok[/] {name}: {s.name}, {len(s.uav_ids)} UAVs in {len(s.groups)} group(s), "
            f"{s.mode}, {len(s.obstacles)} obstacle(s){goal}, {s.duration_s:g} s{faults}, "
            f"clearance {s.swarm.separation.clearance_m:.3g} m"
        )
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    """``swarm plot``: draw the figures of a run folder."""
    from swarmnet.plot import plot_run

    for png in plot_run(args.dir, at_loops=args.loops):
        out.print(f"wrote {png}")
    return EXIT_OK


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "sim": cmd_sim,
    "check": cmd_check,
    "plot": cmd_plot,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``swarm`` command; the exit code (``swarmnet.exit_codes``) by kind of failure.

    Called by the installed ``swarm`` script (no ``argv``), the process then ends as
    ``python -m cli`` ends (:func:`end_process`), without the interpreter's finalization."""
    console = argv is None and is_console_script()
    code = _run(sys.argv[1:] if argv is None else list(argv))
    if console:
        end_process(code)
    return code


def is_console_script() -> bool:
    """Whether this process is the installed ``swarm`` script (its ``__main__``)."""
    script = getattr(sys.modules.get("__main__"), "__file__", None) or ""
    return Path(script).name.removesuffix(".exe") == "swarm"


def end_process(code: int) -> NoReturn:
    """End the process with ``code`` once the output is flushed, skipping the interpreter's
    finalization: every file, session and child is closed explicitly by then, and the
    finalization only costs time. Measured after ``swarm sim forest9_3d --quiet --out``
    returned (6 runs, load 4): 0.23-0.35 s with numba loaded (its and LLVM's teardown),
    0.28-0.66 s multirotor, 0.05-0.09 s interpreted; under ``swarm run`` after a router
    restart, Zenoh's runtime threads could hold it over 2 s (the launcher's end grace)."""
    logging = sys.modules.get("logging")  # shut down only where used: ~10 ms to import
    if logging is not None:
        logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


RUNTIME_PROCESS_COMMANDS = ("uav", "radio", "record", "clock", "run")
"""The sub-commands ``swarm run`` starts as processes (and ``run`` itself): numpy loaded with
one OpenBLAS thread before their parsers, which load it (``replay``'s and ``sweep``'s
modules), as ``swarm sim`` loads it (``cli.blas_threads``)."""


def _run(argv: list[str]) -> int:
    if argv and argv[0] in RUNTIME_PROCESS_COMMANDS:
        import_numpy_on_one_thread()  # N pools starting on 2 cores while a run launches
    only = argv[0] if argv and argv[0] in OWN_COMMANDS else None
    args = build_parser(only).parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}")
        return EXIT_BAD_INPUT
    except SafetyError as exc:
        err.print(f"[bold red]safety:[/] {exc}")
        return EXIT_SAFETY
    except SwarmError as exc:
        # TransportError, CodecError, NumericalError: the run could not be carried out, which
        # says nothing about the swarm's safety.
        err.print(f"[bold red]error:[/] {type(exc).__name__}: {escape(str(exc))}")
        return EXIT_INFRASTRUCTURE
    except KeyboardInterrupt:
        err.print("interrupted")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

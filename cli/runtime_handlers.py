"""The handlers of the runtime's ``swarm`` sub-commands: run, router, radio, uav, clock, record.

Each takes the parsed arguments (``cli.runtime_cmds`` builds the parsers) and returns the exit
code; each imports what it runs only when it runs, so ``swarm --help`` stays light. The single
process commands are also what docker compose runs, one container each; ``swarm run`` starts
them as processes of their own (``swarmnet.runtime.launcher``, ``docs/runtime.md``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from cli.common import client_bus, load_scenario_args, output_dir, setup_logging

if TYPE_CHECKING:  # the commands import what they run only when they run
    from swarmnet.runtime.proc import Inbox
    from swarmnet.scenario import Scenario


def _start_process(args: argparse.Namespace, name: str) -> tuple[Inbox, Scenario]:
    """What every process command does first: log as ``name``, turn SIGTERM/SIGINT into a
    ``Stop`` in a fresh inbox, load the scenario."""
    from swarmnet.runtime.proc import Inbox, install_stop_signals

    setup_logging(name)
    inbox = Inbox()
    install_stop_signals(inbox)
    return inbox, load_scenario_args(args)


class _Runs(Protocol):
    def run(self) -> int: ...


def _serve(bus: Any, make: Callable[[Any], _Runs]) -> int:
    """Runs the process ``make(bus)`` builds on ``bus`` to its exit code; closes the bus
    whatever happens (the process commands' common tail)."""
    try:
        return make(bus).run()
    finally:
        bus.close()


def cmd_router(args: argparse.Namespace) -> int:
    """``swarm router``: a Zenoh router until SIGTERM/SIGINT."""
    from cli.security_opts import router_config
    from swarmnet.errors import ConfigError
    from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, install_stop_signals
    from swarmnet.transport.security import is_router_user
    from swarmnet.transport.zenoh import ZenohBus

    setup_logging("router")
    # --listen and --connect are checked by their argparse type (cli.common.endpoint).
    if args.name is not None and not is_router_user(args.name):
        raise ConfigError(f"--name: expected router<r> (router0, router1, ...), got {args.name!r}")
    security = router_config(args)
    inbox = Inbox()
    install_stop_signals(inbox)
    watch = ParentWatch(args.watch_pid)
    with ZenohBus(mode="router", listen=[args.listen], connect=args.connect, extra=security):
        while not isinstance(inbox.get(0.5), Stop):
            if watch.gone():
                break
    return 0


def cmd_radio(args: argparse.Namespace) -> int:
    """``swarm radio``: the radio emulator process (or ``radio ctl``)."""
    if getattr(args, "radio_ctl", False):
        setup_logging("radio-ctl")
        from cli.radio_ctl import cmd_radio_ctl

        return cmd_radio_ctl(args)
    from swarmnet.runtime.radio import RadioProcess
    from swarmnet.runtime.radio_config import RadioConfig

    inbox, scenario = _start_process(args, "radio")
    lockstep = args.clock == "lockstep"
    from swarmnet.errors import ConfigError

    n = len(scenario.uav_ids)
    if not 1 <= args.shards <= n:
        raise ConfigError(f"--shards: must be in 1..{n} (the scenario's UAVs), got {args.shards}")
    if not 0 <= args.shard < args.shards:
        raise ConfigError(f"--shard: must be in 0..{args.shards - 1}, got {args.shard}")
    config = RadioConfig(
        run=args.run,
        lockstep=lockstep,
        rate_hz=args.rate,
        start_timeout_s=args.start_timeout,
        await_services=tuple(args.await_service),
        watch_pid=args.watch_pid,
        decision_log=args.decision_log,
        release_at=args.release_at,
        epoch=args.epoch,
        shard=args.shard,
        shards=args.shards,
    )
    # Lockstep batches must not be dropped (a lost one stalls a UAV until the timeout);
    # realtime ones may, rather than hold up the whole swarm behind one slow receiver.
    # Not express: measured, sending every batch on its own (no Zenoh batching) cost more
    # CPU on 2 loaded cores than it saved in latency (tests/integration/test_radio_runtime).
    # A tick puts one batch per receiver at once: 50 UAVs make a burst of ~200 KB, more than
    # Zenoh's default 2-batch data queue holds while its sending thread waits for a core
    # (68 of 420,000 deliveries were dropped so at 50 UAVs); 16 batches (1 MiB) absorb it.
    return _serve(
        client_bus(
            args,
            user="radio",
            congestion="block" if lockstep else "drop",
            extra={"transport/link/tx/queue/size/data": "16"},
        ),
        lambda bus: RadioProcess(scenario, bus, config, inbox=inbox),
    )


def cmd_uav(args: argparse.Namespace) -> int:
    """``swarm uav``: one UAV process."""
    from swarmnet.runtime.uav import UavConfig, UavProcess, check_uav_id
    from swarmnet.transport.zenoh import NO_SHARED_MEMORY

    inbox, scenario = _start_process(args, f"uav{args.id}")
    check_uav_id(scenario, args.id)  # bad input before connecting
    config = UavConfig(
        run=args.run,
        lockstep=args.clock == "lockstep",
        watch_pid=args.watch_pid,
        rx_window_s=args.rx_window,
        probe_log=args.probe_log,
    )
    # "block": a truth or ack message lost to congestion would leave a hole in the record
    # (or stall lockstep); on loopback a put only waits if the router falls behind. No shared
    # memory: its threads cost a realtime UAV ~8 % of its CPU (zenoh.NO_SHARED_MEMORY).
    return _serve(
        client_bus(args, user=f"uav{args.id}", congestion="block", extra=NO_SHARED_MEMORY),
        lambda bus: UavProcess(scenario, args.id, bus, config, inbox=inbox),
    )


def cmd_clock(args: argparse.Namespace) -> int:
    """``swarm clock``: the lockstep clock authority as a process."""
    from swarmnet.runtime.clock_service import ClockService, ClockServiceConfig

    inbox, scenario = _start_process(args, "clock")
    config = ClockServiceConfig(
        run=args.run,
        lockstep_timeout_s=args.lockstep_timeout,
        start_timeout_s=args.start_timeout,
        await_services=tuple(args.await_service or ("radio",)),
        watch_pid=args.watch_pid,
    )
    # "block": a lost tick would stall the swarm until the UAVs time out.
    return _serve(
        client_bus(args, user="clock", congestion="block"),
        lambda bus: ClockService(scenario, bus, config, inbox=inbox),
    )


def cmd_record(args: argparse.Namespace) -> int:
    """``swarm record``: the recorder process."""
    from swarmnet.runtime.recorder import RecordConfig, RecorderProcess

    inbox, scenario = _start_process(args, "record")
    if args.out is None and args.foxglove is None:
        from swarmnet.errors import ConfigError

        raise ConfigError("--out: required (or --foxglove for a live view without a file)")
    if args.out is not None:
        output_dir(Path(args.out))  # bad input before connecting
    config = RecordConfig(
        run=args.run,
        out=None if args.out is None else Path(args.out),
        watch_pid=args.watch_pid,
        clock=args.clock,
        foxglove=args.foxglove,
    )
    return _serve(
        client_bus(args, user="recorder", congestion="block"),
        lambda bus: RecorderProcess(scenario, bus, config, inbox=inbox),
    )


def cmd_run(args: argparse.Namespace) -> int:
    """``swarm run``: every process of a run, supervised to its end."""
    from cli.common import err, out, resolve_scenario_path, summary_table
    from swarmnet.evaluation import check_safety
    from swarmnet.exit_codes import EXIT_BAD_INPUT, EXIT_SAFETY
    from swarmnet.runtime.launcher import Launcher, LaunchOptions

    setup_logging("run")
    scenario = load_scenario_args(args)
    from swarmnet.config import MAX_PROCESS_UAVS
    from swarmnet.errors import ConfigError

    if len(scenario.uav_ids) > MAX_PROCESS_UAVS:
        raise ConfigError(
            f"uavs: swarm run starts one process per UAV, at most {MAX_PROCESS_UAVS}, "
            f"got {len(scenario.uav_ids)} (swarm sim flies up to the loader's limit)"
        )
    if args.out is not None:
        output_dir(args.out)  # bad input before any process starts
    path = resolve_scenario_path(args.scenario).resolve()
    # Every child loads the same scenario: same file, the launcher's resolved seed and
    # fidelity, and the same overrides.
    child_args = [str(path), "--seed", str(scenario.seed), "--fidelity", scenario.fidelity]
    if args.uavs is not None:
        child_args += ["--uavs", str(args.uavs)]
    if args.duration is not None:
        child_args += ["--duration", repr(float(args.duration))]
    for item in args.overrides:
        child_args += ["--set", item]
    if args.run_id is not None:
        from swarmnet.transport.keys import check_run

        try:
            check_run(args.run_id)
        except ValueError as e:
            err.print(f"[bold red]error:[/] --run-id: {e}")
            return EXIT_BAD_INPUT
    from swarmnet.runtime.layout import check_layout

    try:
        check_layout(args.routers, args.radio_shards, len(scenario.uav_ids))
    except ValueError as e:
        err.print(f"[bold red]error:[/] {e}")
        return EXIT_BAD_INPUT
    from cli.live_opts import foxglove_for_children

    foxglove = foxglove_for_children(args, err.print)
    options = LaunchOptions(
        scenario_args=tuple(child_args),
        foxglove=foxglove,
        clock=args.clock,
        out=args.out,
        headless=args.headless,
        run_id=args.run_id,
        lockstep_timeout_s=args.lockstep_timeout,
        radio_rate_hz=args.radio_rate,
        secure=not args.insecure,
        routers=args.routers,
        radio_shards=args.radio_shards,
    )
    if args.insecure:
        from cli.security_opts import warn_insecure

        warn_insecure()
    result = Launcher(scenario, options).run()
    if result.interrupted:
        err.print("interrupted: every process of the run stopped")
        if result.metrics is not None and args.out is not None:
            err.print(
                f"wrote {args.out / 'metrics.json'} (the {result.metrics['loops']} loops flown) "
                f"and {args.out / 'run.mcap'}"
            )
        return result.code
    _print_faults(result.metrics, result.runtime)
    if result.metrics is None:
        return result.code
    if not args.headless:
        out.print(summary_table(result.metrics))
    timing = result.metrics["timing"]
    ratio = timing["loop_overrun_ratio"]
    p99 = timing["odom_age_p99_ms"]
    err.print(
        f"{len(result.runtime['uav_pids'])} UAV processes, lost {result.runtime['lost'] or 'none'}"
        f"; loop overrun ratio {ratio if ratio is None else f'{ratio:.4f}'}, odometry age p99 "
        f"{p99 if p99 is None else f'{p99:.1f}'} ms"
    )
    if args.out is not None:
        err.print(f"wrote {args.out / 'metrics.json'} and {args.out / 'run.mcap'}")
    if result.code == EXIT_SAFETY:
        check_safety(result.metrics)  # SafetyError: cli.main reports it, exit code 1
    return result.code


def _print_faults(metrics: dict[str, Any] | None, runtime: dict[str, Any]) -> None:
    """The fault summary at the end of ``swarm run``: each fault's outcome, each failure."""
    from cli.common import err

    for f in (metrics or {}).get("faults", []):
        extra = f" ({f['detail']})" if f.get("detail") else ""
        err.print(f"fault t={f['t_s']:.1f} s {f['action']} {f['target']}: {f['outcome']}{extra}")
    for reason in runtime.get("infrastructure", []):
        err.print(f"[bold red]infrastructure:[/] {reason}")

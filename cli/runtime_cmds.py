"""``swarm`` sub-commands of the distributed runtime: run, router, radio, uav, record.

``swarm radio ctl ...`` (live radio control, ``cli.radio_ctl``) shares the ``radio`` command
word: the radio parser hands an argument list starting with ``ctl`` to its own parser.

``swarm run`` is what users type; it starts the other four as processes of their own (see
``swarmnet.runtime.launcher`` and ``docs/runtime.md``). The single-process commands are also
what docker compose runs, one container each.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cli.common import (
    client_bus,
    link_options,
    load_scenario_args,
    parse_tcp,
    positive,
    setup_logging,
    watch_option,
)
from cli.radio_ctl import ctl_parser, route_ctl

if TYPE_CHECKING:  # the commands import what they run only when they run
    from swarmnet.runtime.proc import Inbox
    from swarmnet.scenario import Scenario

Handler = Callable[[argparse.Namespace], int]

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
_CLOCKS = ("realtime", "lockstep")


def register(
    sub: Any, scenario_options: Callable[[argparse.ArgumentParser], None]
) -> dict[str, Handler]:
    """Add this module's sub-parsers to ``sub``; return their handlers by command name."""
    from cli import security_opts

    run = sub.add_parser(
        "run",
        help="run a scenario with one OS process per UAV (over Zenoh)",
        description=(
            "Start a Zenoh router, the radio emulator, a recorder (with --out) and one "
            "process per UAV on a free loopback port; supervise them and stop them all at the "
            "end or on Ctrl-C. Writes DIR/metrics.json (the keys of `swarm sim` plus timing), "
            "DIR/run.mcap, DIR/runtime.json (pids, events) and DIR/logs/."
        ),
        epilog=(
            "Exit codes: 0 ok, 1 collision or penetration, 2 bad input, 3 infrastructure "
            "failure (the run aborted, a service stayed dead, or data was lost), 130 interrupted."
        ),
    )
    scenario_options(run)
    _clock_option(run)
    run.add_argument(
        "--headless", action="store_true", help="no dashboard or status line (events only)"
    )
    _foxglove_option(run)
    run.add_argument("--run-id", metavar="RUN", help="key-space id of the run (default: unique)")
    run.add_argument(
        "--insecure",
        action="store_true",
        help="no credentials, no router access control (debugging only; printed as a warning)",
    )
    run.add_argument(
        "--lockstep-timeout",
        type=positive,
        default=2.0,
        metavar="S",
        help="lockstep: a UAV silent this long on one tick is declared dead (default 2)",
    )
    run.add_argument(
        "--radio-rate",
        type=positive,
        default=100.0,
        metavar="HZ",
        help="realtime radio emulator tick rate (default 100)",
    )
    run.add_argument(
        "--routers",
        type=int,
        default=1,
        metavar="R",
        help="R Zenoh routers as a mesh on loopback ports, the UAVs spread over them "
        "round-robin (default 1; docs/scale-out.md)",
    )
    run.add_argument(
        "--radio-shards",
        type=int,
        default=1,
        metavar="K",
        help="K radio processes, each deciding for every K-th receiver; the same decisions "
        "as one (default 1; docs/scale-out.md)",
    )

    router = sub.add_parser(
        "router",
        help="a Zenoh router (the hub every swarm process connects to)",
        description="Run a Zenoh session in router mode until SIGTERM/SIGINT.",
    )
    router.add_argument(
        "--listen",
        default=DEFAULT_LISTEN,
        metavar="ENDPOINT",
        help=f"endpoint to listen on, tcp/HOST:PORT (default {DEFAULT_LISTEN})",
    )
    router.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another router of the mesh to connect to (repeat; docs/scale-out.md)",
    )
    router.add_argument(
        "--name",
        metavar="ROUTER",
        help="in a mesh: this router's user (router<r>); its identity <ROUTER>.json in the "
        "credentials directory is what it presents to the other routers",
    )
    watch_option(router)
    security_opts.add_options(router, router=True)

    radio = sub.add_parser(
        "radio",
        help="the radio emulator process (range, loss, delay between UAVs)",
        description=(
            "Relay every UAV broadcast through the scenario's radio channel model: one batch "
            "per receiver per emulator tick. Realtime: it also starts the run (the epoch) "
            "once all UAVs are up. Publishes counters on swarm/<run>/radio/stats ~1 Hz."
        ),
    )
    _process_scenario_options(radio, scenario_options)
    link_options(radio)
    _clock_option(radio)
    radio.add_argument(
        "--rate", type=positive, default=100.0, metavar="HZ", help="realtime tick rate"
    )
    radio.add_argument(
        "--await-service",
        action="append",
        default=[],
        metavar="NAME",
        help="realtime: also wait for this service's token before starting (e.g. record)",
    )
    radio.add_argument(
        "--start-timeout",
        type=positive,
        default=60.0,
        metavar="S",
        help="realtime: start without missing UAVs after S seconds (default 60)",
    )
    radio.add_argument(
        "--release-at",
        choices=("receiver", "radio"),
        default="receiver",
        help=(
            "realtime: where the delay is applied. receiver (default): each tick sends what "
            "was decided with its delivery times and the UAV holds it until then; radio: the "
            "radio puts each delivery when it falls due, so the transport adds to the delay"
        ),
    )
    radio.add_argument(
        "--epoch",
        type=float,
        metavar="UNIX_S",
        help="realtime: the run's epoch is known (a restarted radio): tick on it at once",
    )
    radio.add_argument(
        "--shard",
        type=int,
        default=0,
        metavar="K",
        help="this radio is shard K of --shards (0-based; default 0)",
    )
    radio.add_argument(
        "--shards",
        type=int,
        default=1,
        metavar="N",
        help="a radio sharded by receivers into N processes (default 1; docs/scale-out.md)",
    )
    radio.add_argument(
        "--decision-log",
        type=Path,
        metavar="FILE",
        help="measurement: write every channel decision to FILE (CSV) at exit",
    )
    radio.epilog = (
        "Live control of a running radio: swarm radio ctl --connect E --run R "
        "{partition G1 G2 ... | blackout K | heal | set KEY=VALUE ...} (see swarm radio ctl -h)"
    )
    route_ctl(radio, ctl_parser(type(radio)))

    uav = sub.add_parser(
        "uav",
        help="one UAV process (dynamics + MPC + Algorithm 1)",
        description=(
            "Fly UAV K of SCENARIO: broadcast odometry to the radio, take in what the radio "
            "delivers, run Algorithm 1 and the vehicle, publish ground truth and timing stats. "
            "Exit codes: 0 done or stopped, 2 bad input, 3 dropped by the lockstep clock, "
            "4 the launcher/clock/radio went away."
        ),
    )
    _process_scenario_options(uav, scenario_options)
    uav.add_argument("--id", type=int, required=True, metavar="K", help="the UAV's id")
    link_options(uav)
    _clock_option(uav)
    uav.add_argument(
        "--probe-log",
        type=Path,
        metavar="FILE",
        help="measurement: write every odometry received (sender, seq, stamp, arrival) to FILE",
    )
    uav.add_argument(
        "--rx-window",
        type=positive,
        default=0.03,
        metavar="S",
        help="realtime: collect the radio's deliveries this long after broadcasting, then "
        "step (default 0.03; at most half the loop period)",
    )

    record = sub.add_parser(
        "record",
        help="the recorder process (truth messages -> run.mcap)",
        description=(
            "Write DIR/run.mcap (the schema of `swarm sim`) from the UAVs' truth messages; "
            "readable up to the last flushed chunk even if the process is killed."
        ),
    )
    _process_scenario_options(record, scenario_options, out_required=True)
    link_options(record)
    _clock_option(record)
    _foxglove_option(record)
    for action in record._actions:  # --out or --foxglove (or both): checked in cmd_record
        if "--out" in action.option_strings:
            action.required = False
            action.help = "write DIR/run.mcap (needed unless --foxglove is given)"

    clock = sub.add_parser(
        "clock",
        help="the lockstep clock authority as its own process (docker compose, hand-started)",
        description=(
            "Be the lockstep clock of a run whose processes nobody else supervises: wait for "
            "every UAV and the awaited services, issue tick 0, advance once every live UAV "
            "acknowledged the tick, drop UAVs silent for --lockstep-timeout, exit after the "
            "last tick. Start the radio and the UAVs with --clock lockstep. "
            "(`swarm run --clock lockstep` does this inside the launcher.)"
        ),
        epilog="Exit codes: 0 the run ended (or SIGTERM/SIGINT), 2 bad input, 4 no UAV came up.",
    )
    _process_scenario_options(clock, scenario_options)
    link_options(clock)
    clock.add_argument(
        "--lockstep-timeout",
        type=positive,
        default=2.0,
        metavar="S",
        help="a UAV silent this long on one tick is dropped (default 2)",
    )
    clock.add_argument(
        "--start-timeout",
        type=positive,
        default=60.0,
        metavar="S",
        help="start without the UAVs still missing after S seconds (default 60)",
    )
    clock.add_argument(
        "--await-service",
        action="append",
        default=None,
        metavar="NAME",
        help="wait for this service's token before tick 0 (default: radio; repeat, e.g. "
        "--await-service radio --await-service record)",
    )

    return {"run": cmd_run, "router": cmd_router, "radio": cmd_radio, "uav": cmd_uav,
            "record": cmd_record, "clock": cmd_clock}  # fmt: skip


# ----------------------------------------------------------------------------- options


def _foxglove_option(p: argparse.ArgumentParser) -> None:
    from cli.live_opts import add_foxglove_option

    add_foxglove_option(p)


def _clock_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--clock",
        choices=_CLOCKS,
        default="realtime",
        help="realtime: wall time; lockstep: ticked by a clock authority, same result as sim",
    )


def _process_scenario_options(
    p: argparse.ArgumentParser,
    scenario_options: Callable[[argparse.ArgumentParser], None],
    *,
    out_required: bool = False,
) -> None:
    """The shared scenario options; ``--out`` only where it means something (the recorder)."""
    scenario_options(p)
    for action in p._actions:
        if "--out" in action.option_strings:
            if out_required:
                action.required = True
                action.help = "write DIR/run.mcap"
            else:
                action.help = argparse.SUPPRESS


# ----------------------------------------------------------------------------- commands


def _start_process(args: argparse.Namespace, name: str) -> tuple[Inbox, Scenario]:
    """What every process command does first: log as ``name``, turn SIGTERM/SIGINT into a
    ``Stop`` in a fresh inbox, load the scenario."""
    from swarmnet.runtime.proc import Inbox, install_stop_signals

    setup_logging(name)
    inbox = Inbox()
    install_stop_signals(inbox)
    return inbox, load_scenario_args(args)


def cmd_router(args: argparse.Namespace) -> int:
    """``swarm router``: a Zenoh router until SIGTERM/SIGINT."""
    from cli.security_opts import router_config
    from swarmnet.errors import ConfigError
    from swarmnet.runtime.proc import Inbox, ParentWatch, Stop, install_stop_signals
    from swarmnet.transport.security import is_router_user
    from swarmnet.transport.zenoh import ZenohBus

    setup_logging("router")
    _host, port = parse_tcp(args.listen)
    if port is None:
        raise ConfigError(f"--listen: expected tcp/HOST:PORT or tls/HOST:PORT, got {args.listen!r}")
    for endpoint in args.connect:
        if parse_tcp(endpoint)[1] is None:
            raise ConfigError(
                f"--connect: expected tcp/HOST:PORT or tls/HOST:PORT, got {endpoint!r}"
            )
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
    from swarmnet.runtime.radio import RadioConfig, RadioProcess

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
    bus = client_bus(
        args,
        user="radio",
        congestion="block" if lockstep else "drop",
        extra={"transport/link/tx/queue/size/data": "16"},
    )
    try:
        return RadioProcess(scenario, bus, config, inbox=inbox).run()
    finally:
        bus.close()


def cmd_uav(args: argparse.Namespace) -> int:
    """``swarm uav``: one UAV process."""
    from swarmnet.runtime.uav import UavConfig, UavProcess

    inbox, scenario = _start_process(args, f"uav{args.id}")
    config = UavConfig(
        run=args.run,
        lockstep=args.clock == "lockstep",
        watch_pid=args.watch_pid,
        rx_window_s=args.rx_window,
        probe_log=args.probe_log,
    )
    # "block": a truth or ack message lost to congestion would leave a hole in the record
    # (or stall lockstep); on loopback a put only waits if the router falls behind.
    bus = client_bus(args, user=f"uav{args.id}", congestion="block")
    try:
        return UavProcess(scenario, args.id, bus, config, inbox=inbox).run()
    finally:
        bus.close()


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
    bus = client_bus(args, user="clock", congestion="block")
    try:
        return ClockService(scenario, bus, config, inbox=inbox).run()
    finally:
        bus.close()


def cmd_record(args: argparse.Namespace) -> int:
    """``swarm record``: the recorder process."""
    from swarmnet.runtime.recorder import RecordConfig, RecorderProcess

    inbox, scenario = _start_process(args, "record")
    if args.out is None and args.foxglove is None:
        from swarmnet.errors import ConfigError

        raise ConfigError("--out: required (or --foxglove for a live view without a file)")
    config = RecordConfig(
        run=args.run,
        out=None if args.out is None else Path(args.out),
        watch_pid=args.watch_pid,
        clock=args.clock,
        foxglove=args.foxglove,
    )
    bus = client_bus(args, user="recorder", congestion="block")
    try:
        return RecorderProcess(scenario, bus, config, inbox=inbox).run()
    finally:
        bus.close()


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

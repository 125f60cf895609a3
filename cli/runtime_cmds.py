"""The parsers of the distributed runtime's ``swarm`` sub-commands: run, router, radio, uav,
record, clock; their handlers are ``cli.runtime_handlers`` (importable from here too).

``swarm radio ctl ...`` (live radio control, ``cli.radio_ctl``) shares the ``radio`` command
word: the radio parser hands an argument list starting with ``ctl`` to its own parser.

``swarm run`` is what users type; it starts the other four as processes of their own (see
``swarmnet.runtime.launcher`` and ``docs/runtime.md``). The single-process commands are also
what docker compose runs, one container each.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from cli.common import endpoint, finite, link_options, new_file, positive, watch_option
from cli.radio_ctl import ctl_parser, route_ctl
from cli.runtime_handlers import cmd_clock, cmd_radio, cmd_record, cmd_router, cmd_run, cmd_uav

__all__ = [
    "DEFAULT_LISTEN", "Handler", "cmd_clock", "cmd_radio", "cmd_record", "cmd_router", "cmd_run",
    "cmd_uav", "register",
]  # fmt: skip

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
        type=endpoint,
        metavar="ENDPOINT",
        help=f"endpoint to listen on, tcp/HOST:PORT (default {DEFAULT_LISTEN})",
    )
    router.add_argument(
        "--connect",
        action="append",
        default=[],
        type=endpoint,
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
        type=finite,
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
        type=new_file,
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
        type=new_file,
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

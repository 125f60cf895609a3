"""``swarm dash``: attach the live dashboard (``swarmnet.dashboard``) to a running swarm."""

from __future__ import annotations

import argparse


def cmd_dash(args: argparse.Namespace) -> int:
    """``swarm dash --connect ENDPOINT --run RUN [--scenario FILE]``: attach until Ctrl-C
    (SIGINT) or SIGTERM, either of which ends it with 0 (``cli.leave_signals``)."""
    from cli.common import err, resolve_scenario_path
    from swarmnet.config import load_scenario
    from swarmnet.dashboard.live import run_dashboard
    from swarmnet.exit_codes import EXIT_OK
    from swarmnet.transport.zenoh import ZenohBus

    scenario = None
    if args.scenario is not None:
        scenario = load_scenario(resolve_scenario_path(args.scenario))
    from cli.leave_signals import interrupt_on_sigint_and_sigterm
    from cli.security_opts import client_config

    security = client_config(args, "monitor")  # read-only: it may put nothing
    # Ctrl-C must leave even where the dashboard inherited SIGINT ignored (a background job of
    # a script: it then drew on after Ctrl-C until killed); also while it waits for the router.
    with interrupt_on_sigint_and_sigterm():
        bus = ZenohBus(
            mode="client", connect=[args.connect], open_timeout_s=args.wait, extra=security
        )
        try:
            run_dashboard(bus, args.run, scenario, refresh_hz=args.refresh)
        except KeyboardInterrupt:
            pass  # the way to leave: a clean exit, not an error
        finally:
            bus.close()
    err.print("dashboard closed")
    return EXIT_OK


def add_dash_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``swarm dash`` sub-parser (registered by ``cli.tool_cmds``)."""
    from cli.common import endpoint, positive, run_id

    p = sub.add_parser(
        "dash",
        help="attach a live dashboard to a running swarm",
        description="Show a live dashboard of run RUN through the Zenoh router at ENDPOINT "
        "(Ctrl-C to leave; the swarm keeps running).",
    )
    p.add_argument(
        "--connect",
        required=True,
        type=endpoint,
        metavar="ENDPOINT",
        help="e.g. tcp/127.0.0.1:7447",
    )
    p.add_argument("--run", required=True, type=run_id, help="run id of the swarm (its key prefix)")
    p.add_argument(
        "--scenario", metavar="FILE", help="scenario file: obstacles, goal and expected UAVs"
    )
    p.add_argument("--refresh", type=positive, default=4.0, metavar="HZ", help="default 4")
    p.add_argument(
        "--wait",
        type=_non_negative,
        default=10.0,
        metavar="S",
        help="keep trying to reach the router this long (default 10)",
    )
    from cli import security_opts

    security_opts.add_options(p)


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value

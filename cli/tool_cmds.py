"""``swarm`` sub-commands of tools around a run: dash, replay, compose.

The handlers import their modules lazily so that ``swarm --help`` and the other commands do
not pay for rich.live or Zenoh.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cli.compose_defaults import ROUTER_PORT

Handler = Callable[[argparse.Namespace], int]


def register(
    sub: Any, scenario_options: Callable[[argparse.ArgumentParser], None]
) -> dict[str, Handler]:
    """Add this module's sub-parsers to ``sub``; return their handlers by command name."""
    from cli.dashboard import add_dash_parser
    from cli.replay_cmd import add_replay_parser

    add_dash_parser(sub)
    add_replay_parser(sub)

    compose = sub.add_parser(
        "compose",
        help="write docker-compose.yml and a Dockerfile for a scenario",
        description="Write DIR/docker-compose.yml (router, radio, recorder, one service per UAV, "
        "dashboard as the optional profile 'dashboard') and DIR/Dockerfile (image "
        "swarmnet:latest). See docs/dashboard.md.",
    )
    compose.add_argument("scenario", help="scenario file, e.g. worlds/forest9_3d.toml, or its name")
    compose.add_argument(
        "--out", type=Path, default=Path("."), metavar="DIR", help="where to write (default .)"
    )
    compose.add_argument("--seed", type=int, help="passed to the radio and every UAV")
    compose.add_argument(
        "--fidelity", choices=("kinematic", "multirotor"), help="passed to every UAV"
    )
    compose.add_argument("--run", help="run id (key prefix); default: the scenario's name")
    compose.add_argument(
        "--clock",
        choices=("realtime", "lockstep"),
        default="realtime",
        help="lockstep: radio and UAVs ticked by a `swarm clock` service, the recording "
        "equals `swarm sim`'s (default realtime)",
    )
    compose.add_argument(
        "--publish-router",
        action="store_true",
        help=f"publish the router's port {ROUTER_PORT} on the host (off by default: only the "
        "services reach it; credentials are still required)",
    )
    compose.add_argument(
        "--hosts",
        type=int,
        metavar="H",
        help="write DIR/host-<h>/ for each of H hosts: its router (a mesh across the hosts), "
        "its share of the UAVs and its radio shard; see docs/scale-out.md",
    )
    compose.add_argument(
        "--host-names",
        metavar="NAMES",
        help="with --hosts: the hosts' names or addresses, comma-separated, as the routers "
        "dial each other (default host-0,host-1,...)",
    )
    compose.add_argument(
        "--router-port",
        type=int,
        default=ROUTER_PORT,
        metavar="PORT",
        help="with --hosts: the port every host's router listens on and is published on "
        f"(default {ROUTER_PORT})",
    )
    compose.add_argument(
        "--radio-shards",
        type=int,
        metavar="K",
        help="with --hosts: K radio shards, shard k on host k mod H (default: one per host)",
    )
    return {"dash": _cmd_dash, "replay": _cmd_replay, "compose": _cmd_compose}


def _cmd_dash(args: argparse.Namespace) -> int:
    from cli.dashboard import cmd_dash

    return cmd_dash(args)


def _cmd_replay(args: argparse.Namespace) -> int:
    from cli.replay_cmd import cmd_replay

    return cmd_replay(args)


def _cmd_compose(args: argparse.Namespace) -> int:
    from cli.common import err, output_dir, resolve_scenario_path
    from cli.compose import compose_spec, write_compose
    from swarmnet.exit_codes import EXIT_BAD_INPUT, EXIT_OK

    try:
        spec = compose_spec(
            resolve_scenario_path(args.scenario),
            run=args.run,
            seed=args.seed,
            fidelity=args.fidelity,
            clock=args.clock,
            publish_router=args.publish_router,
        )
    except ValueError as e:  # a bad --run id (a ConfigError is reported by cli.main)
        err.print(f"[bold red]error:[/] --run: {e}")
        return EXIT_BAD_INPUT
    if args.hosts is not None:
        return _compose_hosts(args, spec)
    for option in ("host_names", "radio_shards"):
        if getattr(args, option):
            err.print(f"[bold red]error:[/] --{option.replace('_', '-')}: needs --hosts")
            return EXIT_BAD_INPUT
    written = write_compose(spec, output_dir(Path(args.out)))
    for path in written:
        private = "/ (the run's credentials, mode 0600: keep them private)"
        err.print(f"wrote {path}{private if path.is_dir() else ''}")
    err.print(f"up: docker compose -f {written[0]} up --build")
    return EXIT_OK


def _compose_hosts(args: argparse.Namespace, spec: Any) -> int:
    """``swarm compose --hosts H``: one folder per host (``cli.compose_hosts``)."""
    from cli.common import err, output_dir
    from cli.compose_hosts import HostsSpec, write_hosts
    from swarmnet.exit_codes import EXIT_BAD_INPUT, EXIT_OK

    if args.hosts < 1:
        err.print(f"[bold red]error:[/] --hosts: must be >= 1, got {args.hosts}")
        return EXIT_BAD_INPUT
    if args.host_names is not None:
        names = tuple(n.strip() for n in args.host_names.split(","))
        if len(names) != args.hosts:
            err.print(
                f"[bold red]error:[/] --host-names: {len(names)} name(s) for --hosts {args.hosts}"
            )
            return EXIT_BAD_INPUT
    else:
        names = tuple(f"host-{h}" for h in range(args.hosts))
    try:
        shards = args.radio_shards
        if shards is not None and shards < 1:  # HostsSpec's 0 is "one per host": not a choice
            raise ValueError(f"--radio-shards: must be >= 1, got {shards}")
        hosts = HostsSpec(spec, names, args.router_port, shards or 0)
    except ValueError as e:
        err.print(f"[bold red]error:[/] {e}")
        return EXIT_BAD_INPUT
    for path in write_hosts(hosts, output_dir(Path(args.out))):
        err.print(f"wrote {path} (and its Dockerfile, secrets/: keep them private)")
    err.print("up: on every host, docker compose up --build in its folder (docs/scale-out.md)")
    return EXIT_OK

"""What the ``swarm`` sub-commands share: consoles, scenario options and loading, argument types.

Below every command module (``cli.main``, ``cli.runtime_cmds``, ``cli.radio_ctl``,
``cli.tool_cmds``, ``cli.dashboard``); imports none of them.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from swarmnet.errors import ConfigError


class _LazyConsole:
    """A ``rich.console.Console`` made on first use.

    Every process of a run is a ``swarm`` sub-command; the UAV, radio, recorder and clock never
    print through these, and importing ``rich`` would cost each of them start-up time (and the
    UAV process must not depend on it: ``tests/unit/test_layers.py``).
    """

    def __init__(self, **options: Any) -> None:
        self._options = options
        self._console: Any = None

    def console(self) -> Any:
        """The ``rich.console.Console`` itself (for ``rich.progress`` and the like)."""
        if self._console is None:
            from rich.console import Console

            self._console = Console(**self._options)
        return self._console

    def __getattr__(self, name: str) -> Any:
        return getattr(self.console(), name)


def escape(text: str) -> str:
    """``text`` with rich markup escaped (an error may quote ``[foxglove]``)."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


err = _LazyConsole(stderr=True, highlight=False, soft_wrap=True)
"""The console for messages and errors (stderr)."""
out = _LazyConsole(highlight=False, soft_wrap=True)
"""The console for results (stdout)."""


def scenario_options(p: argparse.ArgumentParser) -> None:
    """SCENARIO and the options that change it: --seed --uavs --duration --fidelity --set --out."""
    p.add_argument("scenario", help="scenario file, e.g. worlds/forest9_3d.toml (or its name)")
    p.add_argument(
        "--seed",
        type=int,
        help="scenario seed (spawn positions, noise, radio; default: the scenario's)",
    )
    p.add_argument(
        "--uavs", type=int, help="number of UAVs (single-group scenarios; default: the scenario's)"
    )
    p.add_argument(
        "--duration", type=float, metavar="S", help="simulated seconds (default: the scenario's)"
    )
    p.add_argument(
        "--fidelity",
        choices=("kinematic", "multirotor"),
        help="kinematic: ideal tracker; multirotor: dynamics + SE(3) + MPC per UAV (default: the "
        "scenario's)",
    )
    add_set_option(p, ", e.g. --set swarm.separation.distance_m=5 (repeatable)")
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="write DIR/metrics.json and DIR/run.mcap"
    )


def add_set_option(p: argparse.ArgumentParser, detail: str) -> None:
    """Add ``--set KEY=VALUE`` (repeatable, into ``args.overrides``); ``detail`` ends its help."""
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a scenario key{detail}",
    )


def resolve_scenario_path(name: str) -> Path:
    """A path as given, or a bare name looked up in ``worlds/`` (``forest9_3d``)."""
    path = Path(name)
    if path.exists() or path.suffix:
        return path
    candidate = Path(__file__).resolve().parent.parent / "worlds" / f"{name}.toml"
    return candidate if candidate.exists() else path


def load_scenario_args(args: argparse.Namespace) -> Any:
    """The ``Scenario`` named by a command's scenario options (``scenario_options``)."""
    from swarmnet.config import load_scenario

    if args.uavs is not None and args.uavs < 1:
        raise ConfigError(f"--uavs: must be at least 1, got {args.uavs}")
    return load_scenario(
        resolve_scenario_path(args.scenario),
        seed=args.seed,
        uavs=args.uavs,
        duration_s=args.duration,
        fidelity=args.fidelity,
        overrides=args.overrides,
    )


def summary_table(metrics: dict[str, Any]) -> Any:
    """The end-of-run table of the main ``metrics.json`` values."""
    from rich.table import Table

    def fmt(v: Any) -> str:
        if v is None:
            return "–"
        if isinstance(v, float):
            return f"{v:.3f}"
        return str(v)

    table = Table(title=f"{metrics['scenario']} · seed {metrics['seed']} · {metrics['uavs']} UAVs")
    table.add_column("metric")
    table.add_column("value", justify="right")
    rows = [
        ("min pair distance (m)", metrics["min_pair_distance_m"]),
        ("collisions", metrics["collisions"]),
        ("min obstacle distance (m)", metrics["min_obstacle_distance_m"]),
        ("obstacle penetrations", metrics["obstacle_penetrations"]),
        ("lattice edge mean (m)", metrics["lattice"]["edge_mean_m"]),
        ("lattice edge std (m)", metrics["lattice"]["edge_std_m"]),
        ("order", metrics["order"]),
        ("components", metrics["components"]),
        ("side split", metrics["side_split"]),
    ]
    if metrics.get("goal"):
        rows += [
            ("goal reached", f"{metrics['goal']['reached']}/{metrics['uavs']}"),
            ("goal distance spread (m)", metrics["goal"]["distance_spread_m"]),
            ("all at goal at (s)", metrics["goal"].get("all_reached_at_s")),
            ("longest stall (s)", (metrics.get("progress") or {}).get("longest_stall_s")),
        ]
    for name, value in rows:
        table.add_row(name, fmt(value))
    return table


def positive(text: str) -> float:
    """An argparse type: a number > 0."""
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def run_id(text: str) -> str:
    """An argparse type: a run id, one key chunk (``swarmnet.transport.keys.check_run``),
    checked while parsing so a bad id is bad input (exit 2), not a key that fails to build
    once the process has connected (a traceback, exit 1)."""
    from swarmnet.transport.keys import check_run

    try:
        return check_run(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def process_id(text: str) -> int:
    """An argparse type: a pid, >= 1. ``kill(0, 0)`` signals the caller's own process group
    and ``kill(-n, 0)`` another group, so 0 or less would be watched as "alive" or "gone"
    whatever the launcher does."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a process id, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a process id >= 1, got {text}")
    return value


def finite(text: str) -> float:
    """An argparse type: a finite number (``float`` also reads nan and inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def new_file(text: str) -> Path:
    """An argparse type: a file a process may create at its end (a measurement log): its
    folder must exist and be writable now, so a typo is bad input at the start, not a
    traceback after the run."""
    path = Path(text)
    folder = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, expected a file")
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"no folder {str(folder)!r} for {text!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"folder {str(folder)!r} is not writable")
    return path


def watch_option(p: argparse.ArgumentParser) -> None:
    """--watch-pid: a child of ``swarm run`` stops when its launcher is gone."""
    p.add_argument(
        "--watch-pid",
        type=process_id,
        metavar="PID",
        help="exit when process PID is gone (swarm run passes its own pid)",
    )


def link_options(p: argparse.ArgumentParser) -> None:
    """--connect, --run, --watch-pid and the identity options: how a process joins its run."""
    from cli import security_opts

    p.add_argument(
        "--connect",
        required=True,
        type=endpoint,
        metavar="ENDPOINT",
        help="router endpoint, tcp/HOST:PORT",
    )
    p.add_argument(
        "--run",
        required=True,
        type=run_id,
        metavar="RUN",
        help="run id (key space swarm/RUN/**)",
    )
    watch_option(p)
    security_opts.add_options(p)


def parse_tcp(endpoint: str) -> tuple[str, int | None]:
    """``tcp/HOST:PORT`` (or ``tls/``) as (host, port); port ``None`` if not that form (or
    not a port, 1..65535)."""
    if not endpoint.startswith(("tcp/", "tls/")):
        return "", None
    host, _, port = endpoint[4:].rpartition(":")
    ok = bool(host) and port.isdigit() and 1 <= int(port) <= 65535
    return (host, int(port)) if ok else (host, None)


def endpoint(text: str) -> str:
    """An argparse type: a Zenoh endpoint ``tcp/HOST:PORT`` or ``tls/HOST:PORT`` (checked here,
    so a typo is bad input, exit 2, not a failure to connect)."""
    if parse_tcp(text)[1] is None:
        raise argparse.ArgumentTypeError(
            f"expected tcp/HOST:PORT or tls/HOST:PORT (port 1..65535), got {text!r}"
        )
    return text


def output_dir(path: Path, option: str = "--out") -> Path:
    """``path`` made (with its parents) as a command's output folder; a folder that cannot be
    made is bad input naming ``option`` and the path."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{option}: cannot create {str(path)!r}: {exc.strerror}") from exc
    return path


def client_bus(
    args: argparse.Namespace,
    *,
    user: str,
    congestion: str,
    express: bool = False,
    extra: dict[str, str] | None = None,
    open_timeout_s: float = 30.0,  # a router on a loaded machine may take a while
) -> Any:
    """A client session of ``args.connect`` presenting ``user``'s identity (see security_opts),
    retrying the connection for ``open_timeout_s`` seconds."""
    from cli.security_opts import client_config
    from swarmnet.transport.zenoh import ZenohBus

    return ZenohBus(
        mode="client",
        connect=[args.connect],
        congestion=congestion,  # type: ignore[arg-type]
        express=express,
        open_timeout_s=open_timeout_s,
        extra={**(extra or {}), **client_config(args, user)},
    )


def setup_logging(name: str) -> None:
    """Warnings and errors to stderr, each line naming the process and its pid."""
    import logging  # here: `swarm sim` and `swarm check` log nothing (~10 ms of their start)

    logging.basicConfig(
        level=logging.WARNING,
        format=f"%(asctime)s {name}[{os.getpid()}] %(levelname)s %(name)s: %(message)s",
    )

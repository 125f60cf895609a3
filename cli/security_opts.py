"""The ``--credentials`` / ``--insecure`` options every networked command shares.

Security is the default: a command presents its identity (``swarmnet.runtime.credentials``),
found by run id when ``swarm run`` started the run on this machine, or given with
``--credentials``. ``--insecure`` connects (or, for the router, listens) with no
authentication and no access control, and says so on stderr every time.
"""

from __future__ import annotations

import argparse
from pathlib import Path

INSECURE_WARNING = (
    "[bold red]WARNING: --insecure:[/] no authentication and no access control; anyone who "
    "can reach the router can join this run, pose as any UAV and command the radio"
)


def add_options(p: argparse.ArgumentParser, *, router: bool = False) -> None:
    """Add ``--credentials PATH`` and ``--insecure`` to ``p`` (``router``: a directory)."""
    what = (
        "credentials directory written by swarm run or swarm compose (users.txt, acl.json)"
        if router
        else "this process's identity file (<user>.json) or a credentials directory "
        "(default: the one swarm run wrote for --run)"
    )
    p.add_argument("--credentials", type=Path, metavar="PATH", help=what)
    p.add_argument(
        "--insecure",
        action="store_true",
        help="no authentication, no access control (debugging only; printed as a warning)",
    )


def warn_insecure() -> None:
    """Print the ``--insecure`` warning on stderr."""
    from cli.common import err

    err.print(INSECURE_WARNING)


def client_config(args: argparse.Namespace, user: str) -> dict[str, str]:
    """Zenoh config entries presenting ``user``'s identity (none with ``--insecure``)."""
    from swarmnet.runtime.credentials import find_identity

    if getattr(args, "insecure", False):
        warn_insecure()
        return {}
    return find_identity(args.run, user, getattr(args, "credentials", None)).client_config()


def router_config(args: argparse.Namespace) -> dict[str, str]:
    """Zenoh config entries of an authenticating, access-controlling router."""
    from swarmnet.errors import ConfigError
    from swarmnet.runtime.credentials import router_files
    from swarmnet.transport.security import router_config as config

    if args.insecure:
        warn_insecure()
        return {}
    if args.credentials is None:
        raise ConfigError(
            "--credentials: the router needs the run's credentials directory (swarm run and "
            "swarm compose write one); pass --insecure for a router without security"
        )
    users, policy, tls = router_files(args.credentials)
    out = config(str(users.resolve()), policy, tls)
    name = getattr(args, "name", None)
    if name is not None:
        # A router of a mesh: its Zenoh id (the other routers' policy names it) and the
        # password (and client certificate) it presents when it connects to them.
        from swarmnet.runtime.credentials import identity_file, load_identity

        out.update(load_identity(args.credentials / identity_file(name)).client_config())
    return out

"""The Zenoh sessions' configuration: endpoints, free loopback ports, ``make_config``.

What ``ZenohBus`` (``swarmnet.transport.zenoh``) opens a session with, and the config entries a
process adds for its own job (``NO_SHARED_MEMORY``, the credentials of
``swarmnet.transport.security``). ``swarmnet.transport.zenoh`` re-exports the names callers
use with the bus (``free_tcp_port``, ``loopback_endpoint``, ``NO_SHARED_MEMORY``).
"""

from __future__ import annotations

import re
import socket
from collections.abc import Sequence
from typing import Any, Literal

import zenoh

from swarmnet.errors import TransportError

Mode = Literal["peer", "client", "router"]

NO_SHARED_MEMORY: dict[str, str] = {"transport/shared_memory/enabled": "false"}
"""``ZenohBus(extra=...)`` of a session that takes no payload through shared memory. A UAV
process's radio batch is over 3 kB from ~45 UAVs on (72 bytes an entry), and with shared memory
its two extra threads woke ~4 times a loop: at 64 realtime UAV processes on 2 cores, 1.63-1.84
ms of CPU a UAV-loop without it (5 runs) against 1.84-1.87 ms with it (2), loop overrun
0.37-0.55 % in 4 of the 5 against 0.58-1.16 % (docs/benchmarks.md, issue 13)."""


def loopback_endpoint(port: int) -> str:
    """``tcp/127.0.0.1:<port>``: the only kind of endpoint tests and the embedded launcher use."""
    return f"tcp/127.0.0.1:{port}"


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (the OS picks it).

    There is a window between closing the probe socket and the router binding the port; the
    caller that binds it (``open_router``) fails with ``TransportError`` if it lost the race.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def make_config(
    *,
    mode: Mode = "client",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    lease_ms: int | None = None,
    extra: dict[str, str] | None = None,
) -> Any:
    """A ``zenoh.Config`` with our defaults; ``extra`` maps config paths to JSON5 values."""
    if mode not in ("peer", "client", "router"):
        raise ValueError(f"mode must be peer, client or router, got {mode!r}")
    if lease_ms is not None and lease_ms <= 0:
        raise ValueError(f"lease_ms must be > 0, got {lease_ms}")
    try:
        conf = zenoh.Config()
        conf.insert_json5("mode", f'"{mode}"')
        # Explicit endpoints only: multicast scouting would find other runs on the machine and
        # the scouting delay makes every open wait ~500 ms.
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/delay", "0")
        if connect:
            conf.insert_json5("connect/endpoints", _json_list(connect))
        if listen:
            conf.insert_json5("listen/endpoints", _json_list(listen))
        if lease_ms is not None:
            conf.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
        for path, value in (extra or {}).items():
            conf.insert_json5(path, value)
    except zenoh.ZError as e:
        raise TransportError(f"invalid zenoh config: {zenoh_error_text(e)}") from e
    return conf


# zenoh-python's errors end with the Rust source line that raised them ("... at
# /root/.cargo/git/checkouts/zenoh-.../orchestrator.rs:447."): noise in a one-line CLI error.
_RUST_SOURCE = re.compile(r"\s+at \S+\.rs:\d+\.?\s*$")


def zenoh_error_text(error: BaseException) -> str:
    """A Zenoh error's message without the Rust source location it ends with."""
    return _RUST_SOURCE.sub("", str(error))


def _json_list(items: Sequence[str]) -> str:
    for item in items:
        if '"' in item or "\\" in item:
            raise ValueError(f"endpoint contains a quote or backslash: {item!r}")
    return "[" + ",".join(f'"{item}"' for item in items) + "]"

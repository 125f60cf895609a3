"""``--foxglove [HOST:PORT]`` (and ``swarm sim --speed X``): the live Foxglove view's options.

``swarm sim`` and ``swarm run`` stream the channels of ``run.mcap`` to Foxglove while they fly
(``swarmnet.live.foxglove``). The option is opt-in and needs the ``foxglove`` extra; without
it, giving the option is a one-line error (exit 2).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

from swarmnet.errors import ConfigError

DEFAULT_ADDRESS = "127.0.0.1:8765"  # = swarmnet.live.foxglove.DEFAULT_ADDRESS (not imported here)


def add_foxglove_option(p: argparse.ArgumentParser, *, sim: bool = False) -> None:
    """Add ``--foxglove [HOST:PORT]`` to ``p`` (and ``--speed X`` for ``swarm sim``)."""
    p.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_ADDRESS,
        metavar="HOST:PORT",
        help=f"live view: serve the run.mcap channels to Foxglove over WebSocket (default "
        f"{DEFAULT_ADDRESS}; port 0: any free port; needs the foxglove extra)",
    )
    if sim:
        p.add_argument(
            "--speed",
            type=float,
            metavar="X",
            help="with --foxglove: fly at X times real time (default 1; without --foxglove the "
            "simulation runs as fast as it can)",
        )


def open_foxglove(args: argparse.Namespace, say: Callable[[str], None]) -> Any:
    """The ``FoxgloveSink`` of ``--foxglove`` (its address said through ``say``), or None."""
    if getattr(args, "speed", None) is not None:
        if args.foxglove is None:
            raise ConfigError("--speed: paces the live view, give it with --foxglove")
        if not args.speed > 0:
            raise ConfigError(f"--speed: must be > 0, got {args.speed}")
    if args.foxglove is None:
        return None
    from swarmnet.live.foxglove import FoxgloveSink, parse_address

    host, port = parse_address(args.foxglove)
    sink = FoxgloveSink(host, port)
    say(f"foxglove: live view on {sink.url} (in Foxglove: Open connection -> Foxglove WebSocket)")
    return sink


def foxglove_for_children(args: argparse.Namespace, say: Callable[[str], None]) -> str | None:
    """``--foxglove`` of ``swarm run``, checked here (extra installed, address free; port 0
    made a real port) and handed to the recorder process, which serves it."""
    if args.foxglove is None:
        return None
    from swarmnet.live.foxglove import require_foxglove, reserve_address

    require_foxglove()
    host, port = reserve_address(args.foxglove)
    url = f"ws://{host}:{port}"
    say(f"foxglove: live view on {url} (in Foxglove: Open connection -> Foxglove WebSocket)")
    return f"{host}:{port}"


class Pacer:
    """Holds loop k back until ``k * period_s / speed`` wall seconds after the first call."""

    def __init__(self, period_s: float, speed: float = 1.0) -> None:
        self.step_s = period_s / speed
        self._start: float | None = None

    def wait(self, loops_done: int) -> None:
        """Sleep until loop ``loops_done`` is due (the first call sets the start)."""
        now = time.monotonic()
        if self._start is None:
            self._start = now - loops_done * self.step_s
        ahead = self._start + loops_done * self.step_s - now
        if ahead > 0:
            time.sleep(ahead)

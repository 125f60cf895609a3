"""``swarm replay DIR [--speed X]``: the terminal dashboard, driven by a recording.

The frame is ``swarmnet.dashboard.view.render`` of ``swarmnet.replay.Recording.snapshot`` (the
loop at the player's time) with the player's status line under it. Keys (``swarmnet.replay.KEYS``)
are read from the terminal in cbreak mode, without echo, and the terminal is restored on
every way out; without a terminal on stdin the replay just plays. It ends at the last loop
(``--hold`` keeps the last frame until ``q``).
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import time
import tty
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING, Final

from swarmnet.replay import KEYS, Player, Recording

if TYPE_CHECKING:  # rich is loaded by the command, not by `swarm` itself (the UAV process)
    from rich.console import Console, RenderableType

_ESCAPES: Final = {
    "\x1b[C": "right",
    "\x1b[D": "left",
    "\x1b[H": "home",
    "\x1b[F": "end",
    "\x1b[1~": "home",
    "\x1b[4~": "end",
    "\x1bOC": "right",
    "\x1bOD": "left",
    "\x1bOH": "home",
    "\x1bOF": "end",
}


def parse_keys(data: str) -> list[str]:
    """Key names in ``data`` as read from a terminal: arrows and Home/End by name, the rest as
    typed (a lone Esc is ``"\\x1b"``; an unknown escape sequence is dropped)."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        if data[i] == "\x1b" and i + 1 < len(data):
            for seq, name in _ESCAPES.items():
                if data.startswith(seq, i):
                    keys.append(name)
                    i += len(seq)
                    break
            else:
                # Skip an unknown CSI sequence up to its final byte.
                j = i + 2 if data[i + 1] in "[O" else i + 1
                while j < len(data) and not ("@" <= data[j] <= "~"):
                    j += 1
                i = j + 1
            continue
        keys.append(data[i])
        i += 1
    return keys


def frame(recording: Recording, player: Player) -> RenderableType:
    """The dashboard of the loop at the player's time, with the player's status line."""
    from rich.console import Group
    from rich.text import Text

    from swarmnet.dashboard.view import render

    snapshot = recording.snapshot(recording.index_at(player.t))
    style = "bold yellow" if player.paused else "bold cyan"
    status = Text(player.status(), style=style, no_wrap=True, overflow="ellipsis")
    return Group(render(snapshot), status)


@contextmanager
def _keyboard(fd: int | None) -> Iterator[None]:
    """cbreak mode (keys without Enter, no echo) on ``fd`` for the block; restored after."""
    if fd is None:
        yield
        return
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def _read_keys(fd: int | None, timeout: float) -> list[str]:
    if fd is None:
        time.sleep(timeout)
        return []
    ready, _, _ = select.select([fd], [], [], timeout)
    if not ready:
        return []
    data = os.read(fd, 1024).decode("utf-8", errors="ignore")
    if data == "\x1b":  # maybe the start of an arrow key: give the rest a moment to come
        more, _, _ = select.select([fd], [], [], 0.02)
        if more:
            data += os.read(fd, 1024).decode("utf-8", errors="ignore")
    return parse_keys(data)


def play(
    recording: Recording,
    player: Player,
    *,
    console: Console,
    fd: int | None,
    fps: float = 10.0,
    hold: bool = False,
) -> Player:
    """Show the replay until the end (or ``q``); returns the player as it stopped."""
    from rich.live import Live

    period = 1.0 / fps
    with (
        _keyboard(fd),
        Live(
            frame(recording, player),
            console=console,
            auto_refresh=False,
            redirect_stdout=False,
            redirect_stderr=False,
        ) as live,
    ):
        last = time.monotonic()
        while True:
            quit_ = False
            for key in _read_keys(fd, period):
                pressed = player.press(key)
                if pressed is None:
                    quit_ = True
                    break
                player = pressed
            now = time.monotonic()
            player, last = player.advance(now - last), now
            live.update(frame(recording, player), refresh=True)
            if quit_ or (player.at_end and not player.paused and not hold):
                return player


def cmd_replay(args: argparse.Namespace) -> int:
    """``swarm replay``: show a recorded run until its end or ``q`` (exit 0)."""
    from rich.console import Console

    from cli.common import err
    from cli.leave_signals import interrupt_on_sigint_and_sigterm
    from swarmnet.exit_codes import EXIT_OK

    recording = Recording.load(args.dir)
    player = Player.of(recording, args.speed)
    fd = sys.stdin.fileno() if sys.stdin.isatty() else None
    console = Console(highlight=False)
    # Ctrl-C leaves even where the replay inherited SIGINT ignored (a script's background job),
    # and SIGTERM the same clean way (cursor shown again, terminal mode restored).
    with interrupt_on_sigint_and_sigterm(), suppress(KeyboardInterrupt):  # a way to leave, like q
        player = play(recording, player, console=console, fd=fd, hold=args.hold)
    err.print(f"replay stopped at t {player.t:.1f} s of {recording.end_s:.1f} s")
    return EXIT_OK


def add_replay_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``swarm replay`` sub-parser (registered by ``cli.tool_cmds``)."""
    keys = "; ".join(f"{k}: {v}" for k, v in KEYS.items())
    p = sub.add_parser(
        "replay",
        help="watch a recorded run again in the terminal dashboard",
        description="Play DIR/run.mcap (a folder written by --out, or the file) in the "
        "terminal dashboard of `swarm run`, at --speed times real time.",
        epilog=f"Keys: {keys}.",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="a run folder (or its run.mcap)")
    p.add_argument(
        "--speed", type=_positive, default=1.0, metavar="X", help="x real time (default 1)"
    )
    p.add_argument(
        "--hold", action="store_true", help="keep the last frame on screen until q (default: end)"
    )


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value

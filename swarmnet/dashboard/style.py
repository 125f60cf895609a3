"""The dashboard's colours: what each health and event looks like, and which comes first."""

from __future__ import annotations

from typing import Final

from swarmnet.dashboard import snapshot as shown

HEALTH_STYLE: Final = {
    shown.ALIVE: "green",
    shown.STALE: "bold yellow",
    shown.LOST: "bold red",
    shown.WAITING: "dim",
    shown.DONE: "cyan",
}
EVENT_STYLE: Final = {
    shown.JOINED: "green",
    shown.BACK: "cyan",
    shown.LEFT: "bold red",
    shown.REJECTED: "yellow",
    shown.FINISHED: "cyan",
}
SEVERITY: Final = {shown.LOST: 0, shown.STALE: 1, shown.WAITING: 2, shown.ALIVE: 3, shown.DONE: 4}

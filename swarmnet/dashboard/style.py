"""The dashboard's colours: what each health and event looks like, and which comes first."""

from __future__ import annotations

from typing import Final

from swarmnet.dashboard.snapshot import (
    ALIVE,
    BACK,
    DONE,
    FINISHED,
    JOINED,
    LEFT,
    LOST,
    REJECTED,
    STALE,
    WAITING,
)

HEALTH_STYLE: Final = {
    ALIVE: "green",
    STALE: "bold yellow",
    LOST: "bold red",
    WAITING: "dim",
    DONE: "cyan",
}
EVENT_STYLE: Final = {
    JOINED: "green",
    BACK: "cyan",
    LEFT: "bold red",
    REJECTED: "yellow",
    FINISHED: "cyan",
}
SEVERITY: Final = {LOST: 0, STALE: 1, WAITING: 2, ALIVE: 3, DONE: 4}

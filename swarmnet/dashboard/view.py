"""The dashboard's picture of a ``Snapshot``: a pure ``render(snapshot)``.

``render(snapshot) -> rich renderable`` draws a ``swarmnet.dashboard.snapshot.Snapshot``: a title
line, a table per UAV, a top-down map (``swarmnet.dashboard.map``), the radio counters and the
event log. It reads nothing but its argument (no clock, no terminal size), so the same snapshot
always gives the same text; it fits a 100x30 terminal for up to ``max_rows`` UAVs (more are
summarised in one line, unhealthy ones shown first).

Colours carry meaning: green alive, yellow stale (or a warning value: isolated UAV, old
neighbour data), red lost (or a collision-range distance), dim waiting / not known.
"""

from __future__ import annotations

import math
from typing import Final

from rich import box
from rich.console import Group, RenderableType
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from swarmnet.dashboard.map import MAP_HEIGHT, MAP_WIDTH, map_panel
from swarmnet.dashboard.snapshot import (
    ALIVE,
    DONE,
    LOST,
    STALE,
    WAITING,
    Event,
    Snapshot,
    UavRow,
)
from swarmnet.dashboard.style import EVENT_STYLE, HEALTH_STYLE, SEVERITY
from swarmnet.radio.channel import COUNTER_KEYS

MAX_ROWS: Final = 10
"""UAV table rows before the rest is summarised."""
NEIGHBOUR_AGE_WARN_S: Final = 1.0
OBSTACLE_WARN_M: Final = 1.0
STALL_WARN_S: Final = 10.0
"""A swarm that has gone this long without 1 m of progress to its goal is shown as stalled."""

_DASH = "–"
_COUNTER_ORDER: Final = (*COUNTER_KEYS, "rejected")
_RADIO_LABELS: Final = {
    "delivered": "deliv",
    "duplicated": "dup",
    "dropped_range": "range",
    "dropped_loss": "loss",
    "dropped_burst": "burst",
    "dropped_queue": "queue",
    "dropped_partition": "partition",
    "dropped_blackout": "blackout",
    "rejected": "rejected",
}
"""Short names of the radio's counters (``swarmnet.radio.channel.COUNTER_KEYS``); the dropped ones
are the drop reasons. Unknown names are shown as sent."""


def render(snapshot: Snapshot, *, max_rows: int = MAX_ROWS) -> RenderableType:
    """The whole dashboard for ``snapshot`` (pure: no clock, no I/O)."""
    # The side column is as tall as the map: the event log gets what the counters leave.
    radio_lines = math.ceil(max(1, len(snapshot.radio)) / 3) + 1
    side = Group(radio_panel(snapshot), events_panel(snapshot, MAP_HEIGHT - radio_lines - 4))
    bottom = Table.grid(expand=True)
    bottom.add_column(width=MAP_WIDTH)
    bottom.add_column(ratio=1)
    bottom.add_row(map_panel(snapshot), side)
    head = [title_line(snapshot)]
    if snapshot.arrived is not None:
        head.append(goal_line(snapshot))
    return Group(*head, uav_table(snapshot, max_rows=max_rows), bottom)


def title_line(s: Snapshot) -> Text:
    """``swarmnet · run · scenario (mode) · t · counts by health``."""
    t = Text(no_wrap=True, overflow="ellipsis")
    t.append("swarmnet", "bold")
    t.append(f" · run {s.run}")
    if s.scenario:
        t.append(f" · {s.scenario}" + (f" ({s.mode})" if s.mode else ""))
    t.append(" · t ")
    t.append(_DASH if s.sim_time_s is None else f"{s.sim_time_s:.1f} s", "bold")
    t.append(f" · {len(s.uavs)} UAVs:")
    for health in (ALIVE, STALE, LOST, WAITING, DONE):
        n = s.count(health)
        if n or health == ALIVE:
            t.append(f" {n} {health}", HEALTH_STYLE[health] if n else "dim")
    return t


def goal_line(s: Snapshot) -> Text:
    """``goal 7/9 arrived · stall 25 s (longest 31 s)``, or ``goal 9/9 at 45.1 s`` once there.

    The stall is shown once it passes ``STALL_WARN_S``; it is the live form of the run's
    ``progress.longest_stall_s`` (time without 1 m of progress toward the goal).
    """
    t = Text(no_wrap=True, overflow="ellipsis")
    t.append("goal ")
    if s.all_arrived_at_s is not None:
        t.append(f"{s.arrived}/{len(s.uavs)} at {s.all_arrived_at_s:.1f} s", "bold green")
    else:
        t.append(f"{s.arrived}/{len(s.uavs)}", "bold")
        t.append(" arrived")
    stall, longest = s.stall_s or 0.0, s.longest_stall_s or 0.0
    if stall >= STALL_WARN_S or longest >= STALL_WARN_S:
        t.append(" · stall ")
        t.append(f"{stall:.0f} s", "bold yellow" if stall >= STALL_WARN_S else "")
        t.append(f" (longest {longest:.0f} s)", "dim")
    return t


def uav_table(s: Snapshot, *, max_rows: int = MAX_ROWS) -> Table:
    """One row per UAV (sorted by id); beyond ``max_rows`` the healthiest are summarised."""
    table = Table(box=box.SIMPLE_HEAD, expand=True, pad_edge=False, padding=(0, 1), show_edge=False)
    table.add_column("uav", justify="right", style="bold", no_wrap=True)
    for name in ("x m", "y m", "z m"):
        table.add_column(name, justify="right", no_wrap=True)
    table.add_column("m/s", justify="right", no_wrap=True)
    table.add_column("nbrs", justify="right", no_wrap=True)
    table.add_column("near uav m", justify="right", no_wrap=True)
    table.add_column("near obst m", justify="right", no_wrap=True)
    table.add_column("nbr age s", justify="right", no_wrap=True)
    table.add_column("seen s", justify="right", no_wrap=True)
    table.add_column("health", no_wrap=True, min_width=13)
    shown, hidden = _rows_to_show(s.uavs, max_rows)
    for row in shown:
        table.add_row(*_cells(row, s))
    if hidden:
        counts = ", ".join(
            f"{n} {h}"
            for h in (LOST, STALE, WAITING, ALIVE, DONE)
            if (n := sum(1 for r in hidden if r.health == h))
        )
        # A caption, not a row: a long first cell would widen the id column for every row.
        table.caption = f"… {len(hidden)} more ({counts})"
    if not s.uavs:
        table.caption = "no UAV heard yet"
    return table


def _rows_to_show(rows: tuple[UavRow, ...], limit: int) -> tuple[list[UavRow], list[UavRow]]:
    """(rows to show in id order, rows left out): the least healthy are always shown."""
    if len(rows) <= limit:
        return list(rows), []
    # The summary line takes one row of the budget.
    ranked = sorted(rows, key=lambda r: (SEVERITY.get(r.health, 9), r.uav_id))
    keep = {r.uav_id for r in ranked[: max(0, limit - 1)]}
    return [r for r in rows if r.uav_id in keep], [r for r in rows if r.uav_id not in keep]


def _num(value: float | None, fmt: str = ".1f", style: str = "") -> Text:
    if value is None:
        return Text(_DASH, "dim")
    return Text(format(value, fmt), style)


def _cells(row: UavRow, s: Snapshot) -> list[Text]:
    style = HEALTH_STYLE.get(row.health, "")
    ident = Text(str(row.uav_id), style)
    pos: list[Text] = [_num(c) for c in row.position] if row.position else [Text(_DASH, "dim")] * 3
    radius = s.uav_radius_m
    nn_style = ""
    if row.nearest_neighbour_m is not None and radius is not None:
        nn_style = "bold red" if row.nearest_neighbour_m < 2 * radius else ""
    ob_style = ""
    if row.nearest_obstacle_m is not None:
        if radius is not None and row.nearest_obstacle_m < radius:
            ob_style = "bold red"
        elif row.nearest_obstacle_m < OBSTACLE_WARN_M:
            ob_style = "yellow"
    nbrs = Text(_DASH, "dim") if row.neighbours is None else Text(str(row.neighbours))
    if row.neighbours == 0:
        nbrs.stylize("yellow")  # isolated: no neighbour in radio range
    age_style = (
        "yellow"
        if row.neighbour_age_s is not None and row.neighbour_age_s > NEIGHBOUR_AGE_WARN_S
        else ""
    )
    health = Text(row.health, style)
    if row.status and row.status != "ok":
        health.append(f" {row.status}", "yellow")
    return [
        ident,
        *pos,
        _num(row.speed_mps),
        nbrs,
        _num(row.nearest_neighbour_m, ".2f", nn_style),
        _num(row.nearest_obstacle_m, ".2f", ob_style),
        _num(row.neighbour_age_s, ".2f", age_style),
        _num(row.message_age_s, ".1f", style if row.health in (STALE, LOST) else ""),
        health,
    ]


def radio_panel(s: Snapshot) -> Panel:
    """The radio's counters (as it sends them) and what this dashboard itself rejected."""
    grid = Table.grid(padding=(0, 1), expand=True)
    for _ in range(3):
        grid.add_column(style="dim", no_wrap=True)
        grid.add_column(justify="right", no_wrap=True)
    cells: list[Text] = []
    for name, value in sorted(s.radio, key=_counter_rank):
        shown = f"{value:g}" if isinstance(value, float) else str(value)
        warn = value and (name.startswith("dropped_") or name == "rejected")
        style = "yellow" if warn else ("bold" if value else "dim")
        cells += [Text(_RADIO_LABELS.get(name, name)), Text(shown, style)]
    if not cells:
        cells = [Text("no radio stats yet"), Text("")]
    cells += [Text(""), Text("")] * (-len(cells) // 2 % 3)
    for i in range(0, len(cells), 6):
        grid.add_row(*cells[i : i + 6])
    rejected = Text("dashboard rejected ", "dim")
    if s.rejected_total:
        rejected.append(str(s.rejected_total), "bold red")
        rejected.append(" (" + ", ".join(f"{r} {n}" for r, n in s.rejected) + ")", "red")
    else:
        rejected.append("0")
    age = "" if s.radio_age_s is None else f"{s.radio_age_s:.1f} s ago"
    return Panel(
        Group(grid, rejected),
        title="radio",
        subtitle=age or None,
        title_align="left",
        subtitle_align="right",
        box=box.ROUNDED,
    )


def _counter_rank(item: tuple[str, float]) -> tuple[int, int]:
    """The radio's own counter order (sent, delivered, ..., drop reasons), then the rest."""
    name = item[0]
    return (0, _COUNTER_ORDER.index(name)) if name in _COUNTER_ORDER else (1, 0)


def events_panel(s: Snapshot, lines: int) -> Panel:
    """The newest ``lines`` events, oldest at the top."""
    body = Text(no_wrap=True, overflow="ellipsis")
    shown = s.events[-lines:] if lines > 0 else ()
    for i, event in enumerate(shown):
        if i:
            body.append("\n")
        body.append_text(_event_line(event))
    if not shown:
        body.append("no events yet", "dim")
    # Pad so the panel keeps its height as the log fills (a steady layout is easier to read).
    body.append("\n" * (lines - max(1, len(shown))))
    return Panel(body, title="events", title_align="left", box=box.ROUNDED)


def _event_line(e: Event) -> Text:
    line = Text(f"{e.t:7.1f}s ", "dim")
    if e.uav_id is not None:
        line.append(f"uav{e.uav_id} ", "bold")
    line.append(e.kind, EVENT_STYLE.get(e.kind, ""))
    if e.count > 1:
        line.append(f" ×{e.count}", "bold yellow")
    line.append(f" {e.detail}", "dim")
    return line


# ----------------------------------------------------------------------------- map

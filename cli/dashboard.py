"""The live swarm dashboard: a pure ``render(snapshot)`` and the ``rich.live`` plumbing around it.

``render(snapshot) -> rich renderable`` draws a ``swarmnet.runtime.monitor.Snapshot``: a title
line, a table per UAV, a top-down map (UAV ids, obstacles in braille, the goal), the radio
counters and the event log. It reads nothing but its argument (no clock, no terminal size),
so the same snapshot always gives the same text; it fits a 100x30 terminal for up to
``max_rows`` UAVs (more are summarised in one line, unhealthy ones shown first).

Colours carry meaning: green alive, yellow stale (or a warning value: isolated UAV, old
neighbour data), red lost (or a collision-range distance), dim waiting / not known.

For launchers (``swarm run`` without ``--headless``)::

    from cli.dashboard import DashboardLive, run_dashboard

    # Either: a context that refreshes on its own thread (~4 Hz) while the caller supervises.
    with DashboardLive(bus, run, scenario) as dash:
        while supervising():
            ...                      # dash.monitor.snapshot() is there if needed
    # Or: block until ``stop`` (a threading.Event or a callable returning True) is set.
    run_dashboard(bus, run, scenario, stop)

Both take any ``Bus`` (the caller's ZenohBus client session; the dashboard never closes it),
subscribe through a ``SwarmMonitor`` and release their subscriptions on exit. Ctrl-C
(``KeyboardInterrupt``) propagates to the caller after the display is restored.
``swarm dash --connect ENDPOINT --run RUN`` is the stand-alone form (``cmd_dash``).
"""

from __future__ import annotations

import argparse
import math
import threading
import time
from collections.abc import Callable
from typing import Final

from rich import box
from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from swarmnet.core.types import Box, Cylinder, Obstacle
from swarmnet.radio.channel import COUNTER_KEYS
from swarmnet.runtime.monitor import (
    ALIVE,
    BACK,
    JOINED,
    LEFT,
    LOST,
    REJECTED,
    STALE,
    WAITING,
    Event,
    Snapshot,
    SwarmMonitor,
    UavRow,
)
from swarmnet.scenario import Scenario
from swarmnet.transport.base import Bus

HEALTH_STYLE: Final = {ALIVE: "green", STALE: "bold yellow", LOST: "bold red", WAITING: "dim"}
EVENT_STYLE: Final = {JOINED: "green", BACK: "cyan", LEFT: "bold red", REJECTED: "yellow"}
_SEVERITY: Final = {LOST: 0, STALE: 1, WAITING: 2, ALIVE: 3}

MAP_WIDTH: Final = 50
"""Map panel width in characters (border included)."""
MAP_HEIGHT: Final = 14
"""Map panel height in lines (border included)."""
MAX_ROWS: Final = 10
"""UAV table rows before the rest is summarised."""
NEIGHBOUR_AGE_WARN_S: Final = 1.0
OBSTACLE_WARN_M: Final = 1.0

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
_UAV_GLYPHS = "0123456789abcdefghijklmnopqrstuvwxyz"


# ----------------------------------------------------------------------------- render


def render(snapshot: Snapshot, *, max_rows: int = MAX_ROWS) -> RenderableType:
    """The whole dashboard for ``snapshot`` (pure: no clock, no I/O)."""
    # The side column is as tall as the map: the event log gets what the counters leave.
    radio_lines = math.ceil(max(1, len(snapshot.radio)) / 3) + 1
    side = Group(radio_panel(snapshot), events_panel(snapshot, MAP_HEIGHT - radio_lines - 4))
    bottom = Table.grid(expand=True)
    bottom.add_column(width=MAP_WIDTH)
    bottom.add_column(ratio=1)
    bottom.add_row(map_panel(snapshot), side)
    return Group(title_line(snapshot), uav_table(snapshot, max_rows=max_rows), bottom)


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
    for health in (ALIVE, STALE, LOST, WAITING):
        n = s.count(health)
        if n or health == ALIVE:
            t.append(f" {n} {health}", HEALTH_STYLE[health] if n else "dim")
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
            for h in (LOST, STALE, WAITING, ALIVE)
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
    ranked = sorted(rows, key=lambda r: (_SEVERITY.get(r.health, 9), r.uav_id))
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


def map_panel(s: Snapshot, width: int = MAP_WIDTH, height: int = MAP_HEIGHT) -> Panel:
    """Top view (x right, y up) in a fixed-size panel, scaled to the UAVs and the goal."""
    cols, rows = width - 4, height - 2  # border and one column of padding each side
    view = _view(s, cols, rows)
    body = draw_map(s, cols, rows, view)
    x0, y0, scale = view
    sub = (
        f"x {x0:.0f}…{x0 + 2 * cols * scale:.0f} y {y0:.0f}…{y0 + 4 * rows * scale:.0f} m"
        f" · 1 char {2 * scale:.1f} m"
    )
    return Panel(
        body,
        title="top view · [bold]0-9[/] uav · [magenta]G[/] goal · [green]⣿[/] obstacle",
        subtitle=sub,
        title_align="left",
        subtitle_align="right",
        width=width,
        height=height,
        box=box.ROUNDED,
        padding=(0, 1),
    )


View = tuple[float, float, float]
"""(x of the left edge, y of the bottom edge, metres per braille dot)."""


def _view(s: Snapshot, cols: int, rows: int) -> View:
    """Square-dot view framing every known UAV position and the goal (or else the obstacles).

    A braille cell is 2x4 dots and a terminal cell about twice as tall as wide, so dots are
    about square: one scale for both axes keeps circles round.
    """
    points: list[tuple[float, float]] = [r.position[:2] for r in s.uavs if r.position]
    if s.goal is not None:
        points.append(s.goal[:2])
    if not points:
        for o in s.obstacles:
            points.append((o.x, o.y) if isinstance(o, Cylinder) else o.center[:2])
    if not points:
        points = [(0.0, 0.0)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    ext_x, ext_y = max(xs) - min(xs), max(ys) - min(ys)
    margin = max(3.0, 0.08 * max(ext_x, ext_y))
    dots_w, dots_h = 2 * cols, 4 * rows
    # A moving swarm must not make the map breathe and slide on every frame: the scale is
    # rounded up to a "nice" step and the centre snapped to a grid of _SNAP_CELLS cells, so
    # the picture only jumps when the swarm leaves the frame. The snap moves the centre by
    # up to half a grid step, which the scale leaves room for.
    slack = _SNAP_CELLS * 2  # dots: half a grid step on each side
    need = max(
        (ext_x + 2 * margin) / max(1, dots_w - 2 * slack),
        (ext_y + 2 * margin) / max(1, dots_h - 4 * slack),
        20.0 / dots_w,
    )
    scale = _nice(need)
    step_x, step_y = 2 * _SNAP_CELLS * scale, 4 * _SNAP_CELLS * scale
    cx, cy = round(cx / step_x) * step_x, round(cy / step_y) * step_y
    return cx - scale * dots_w / 2, cy - scale * dots_h / 2, scale


_SNAP_CELLS: Final = 2


def _nice(x: float) -> float:
    """The smallest of 1, 1.25, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is >= x."""
    exp = math.floor(math.log10(x))
    for m in (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        if m * 10.0**exp >= x * (1 - 1e-12):
            return m * 10.0**exp
    return 10.0 ** (exp + 1)  # pragma: no cover - 10 * 10**exp always qualifies


# Braille dot bits by (column, row) inside a cell (Unicode 2800 block).
_BRAILLE_BITS: Final = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))
_LAYER_STYLE: Final = {1: "green", 2: "white", 3: "magenta"}  # tree, wall, goal zone


def draw_map(s: Snapshot, cols: int, rows: int, view: View | None = None) -> Text:
    """The map body: ``rows`` lines of ``cols`` characters."""
    x0, y0, scale = view or _view(s, cols, rows)
    dots_w, dots_h = 2 * cols, 4 * rows
    bits = [[0] * cols for _ in range(rows)]
    layer = [[0] * cols for _ in range(rows)]

    def plot(i: int, j: int, code: int) -> None:
        if 0 <= i < dots_w and 0 <= j < dots_h:
            c, r = i // 2, j // 4
            bits[r][c] |= _BRAILLE_BITS[i % 2][j % 4]
            layer[r][c] = max(layer[r][c], code)

    def dot_of(x: float, y: float) -> tuple[int, int]:
        return math.floor((x - x0) / scale), math.floor((y0 + dots_h * scale - y) / scale)

    def centre(i: int, j: int) -> tuple[float, float]:
        return x0 + (i + 0.5) * scale, y0 + dots_h * scale - (j + 0.5) * scale

    def fill(lo: tuple[float, float], hi: tuple[float, float], inside: _Inside, code: int) -> None:
        (i0, j1), (i1, j0) = dot_of(*lo), dot_of(*hi)
        for j in range(max(0, j0), min(dots_h, j1 + 1)):
            for i in range(max(0, i0), min(dots_w, i1 + 1)):
                if inside(*centre(i, j)):
                    plot(i, j, code)

    # Obstacles are drawn at least one dot wider than they are, so a 0.3 m tree seen at
    # 1 m per dot is still a visible blob rather than a lone dot.
    pad = scale
    if s.goal is not None and s.goal_tolerance_m:
        gx, gy = s.goal[0], s.goal[1]
        r_in, r_out = s.goal_tolerance_m - scale / 2, s.goal_tolerance_m + scale / 2
        fill(
            (gx - r_out, gy - r_out),
            (gx + r_out, gy + r_out),
            lambda x, y: r_in <= math.hypot(x - gx, y - gy) <= r_out,
            3,
        )
    for o in s.obstacles:
        _draw_obstacle(o, pad, fill)
        if isinstance(o, Cylinder):  # the centre dot, whatever the scale
            plot(*dot_of(o.x, o.y), 1)

    text = [[chr(0x2800 + b) if b else " " for b in line] for line in bits]
    styles = [[_LAYER_STYLE.get(code, "") for code in line] for line in layer]

    def put(x: float, y: float, glyph: str, style: str, *, nudge: bool) -> None:
        i, j = dot_of(x, y)
        c, r = i // 2, j // 4
        if not (0 <= c < cols and 0 <= r < rows):
            return
        # Several UAVs in one cell: the next one goes to the nearest free cell around it,
        # sideways first (a cell is half as wide as tall), else the cell shows "*".
        for dc, dr in _NUDGES if nudge else ((0, 0),):
            cc, rr = c + dc, r + dr
            if 0 <= cc < cols and 0 <= rr < rows and not taken[rr][cc]:
                text[rr][cc], styles[rr][cc], taken[rr][cc] = glyph, style, True
                return
        text[r][c], styles[r][c] = "*", "bold"

    taken = [[False] * cols for _ in range(rows)]
    if s.goal is not None:
        put(s.goal[0], s.goal[1], "G", "bold magenta", nudge=False)
    # Worst health last, so a lost UAV is never hidden under a healthy one.
    for row in sorted(s.uavs, key=lambda r: (-_SEVERITY.get(r.health, 9), r.uav_id)):
        if row.position is not None:
            glyph = _UAV_GLYPHS[row.uav_id] if row.uav_id < len(_UAV_GLYPHS) else "•"
            style = "bold " + HEALTH_STYLE.get(row.health, "").replace("bold ", "")
            put(row.position[0], row.position[1], glyph, style.strip(), nudge=True)

    out = Text(no_wrap=True, overflow="crop")
    for r in range(rows):
        if r:
            out.append("\n")
        for c in range(cols):
            out.append(text[r][c], styles[r][c] or None)
    return out


_Inside = Callable[[float, float], bool]
_NUDGES: Final = (
    (0, 0), (1, 0), (-1, 0), (0, -1), (0, 1), (2, 0), (-2, 0),
    (1, -1), (-1, -1), (1, 1), (-1, 1), (2, -1), (-2, 1), (2, 1), (-2, -1),
)  # fmt: skip
"""(column, row) offsets tried in turn for a UAV whose cell is taken."""


def _draw_obstacle(
    o: Obstacle,
    pad: float,
    fill: Callable[[tuple[float, float], tuple[float, float], _Inside, int], None],
) -> None:
    if isinstance(o, Cylinder):
        r = max(o.radius + pad / 2, pad)  # at least the centre dot and its four neighbours
        fill(
            (o.x - r, o.y - r),
            (o.x + r, o.y + r),
            lambda x, y: math.hypot(x - o.x, y - o.y) <= r,
            1,
        )
    elif isinstance(o, Box):
        hx, hy = o.size[0] / 2 + pad / 2, o.size[1] / 2 + pad / 2
        cx, cy = o.center[0], o.center[1]
        fill((cx - hx, cy - hy), (cx + hx, cy + hy), lambda x, y: True, 2)


# ----------------------------------------------------------------------------- live


class DashboardLive:
    """A ``rich.live.Live`` dashboard of run ``run`` on ``bus``, refreshed on its own thread.

    ``with DashboardLive(bus, run, scenario): ...`` shows it for the duration of the block
    (see the module docstring). The bus stays open; the monitor's subscriptions close on exit.
    """

    def __init__(
        self,
        bus: Bus,
        run: str,
        scenario: Scenario | None = None,
        *,
        refresh_hz: float = 4.0,
        console: Console | None = None,
        screen: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not refresh_hz > 0:
            raise ValueError(f"refresh_hz: must be > 0, got {refresh_hz}")
        self.monitor = SwarmMonitor(bus, run, scenario, clock=clock)
        self._clock = clock
        self._live = Live(
            console=console,
            refresh_per_second=refresh_hz,
            get_renderable=self._frame,
            screen=screen,
            redirect_stdout=False,
            redirect_stderr=False,
        )

    def _frame(self) -> RenderableType:
        # Called on rich's refresh thread: a bug here must show up, not kill the refresh.
        try:
            return render(self.monitor.snapshot(self._clock()))
        except Exception as e:  # pragma: no cover - shown on screen instead of hidden
            return Text(f"dashboard error: {type(e).__name__}: {e}", "bold red")

    def __enter__(self) -> DashboardLive:
        try:
            self._live.start(refresh=True)
        except BaseException:
            self.monitor.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self._live.stop()
        finally:
            self.monitor.close()


def run_dashboard(
    bus: Bus,
    run: str,
    scenario: Scenario | None = None,
    stop: threading.Event | Callable[[], bool] | None = None,
    *,
    refresh_hz: float = 4.0,
    console: Console | None = None,
) -> None:
    """Show the dashboard until ``stop`` is set / returns True (or forever if ``None``).

    ``KeyboardInterrupt`` propagates after the terminal is restored; the caller owns ``bus``.
    """
    period = 1.0 / refresh_hz
    with DashboardLive(bus, run, scenario, refresh_hz=refresh_hz, console=console):
        while not _stopped(stop):
            if isinstance(stop, threading.Event):
                stop.wait(period)
            else:
                time.sleep(period)


def _stopped(stop: threading.Event | Callable[[], bool] | None) -> bool:
    if stop is None:
        return False
    if isinstance(stop, threading.Event):
        return stop.is_set()
    return bool(stop())


# ----------------------------------------------------------------------------- swarm dash


def cmd_dash(args: argparse.Namespace) -> int:
    """``swarm dash --connect ENDPOINT --run RUN [--scenario FILE]``: attach until Ctrl-C."""
    from cli.main import err, resolve_scenario_path
    from swarmnet.config import load_scenario
    from swarmnet.exit_codes import EXIT_OK
    from swarmnet.transport.zenoh import ZenohBus

    scenario = None
    if args.scenario is not None:
        scenario = load_scenario(resolve_scenario_path(args.scenario))
    from cli.security_opts import client_config

    security = client_config(args, "monitor")  # read-only: it may put nothing
    bus = ZenohBus(mode="client", connect=[args.connect], open_timeout_s=args.wait, extra=security)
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
    p = sub.add_parser(
        "dash",
        help="attach a live dashboard to a running swarm",
        description="Show a live dashboard of run RUN through the Zenoh router at ENDPOINT "
        "(Ctrl-C to leave; the swarm keeps running).",
    )
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447")
    p.add_argument("--run", required=True, help="run id of the swarm (its key prefix)")
    p.add_argument(
        "--scenario", metavar="FILE", help="scenario file: obstacles, goal and expected UAVs"
    )
    p.add_argument("--refresh", type=_positive, default=4.0, metavar="HZ", help="default 4")
    p.add_argument(
        "--wait",
        type=_non_negative,
        default=10.0,
        metavar="S",
        help="keep trying to reach the router this long (default 10)",
    )
    from cli import security_opts

    security_opts.add_options(p)


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value

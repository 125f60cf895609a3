"""The dashboard's top-down map: UAV ids, obstacles in braille dots, the goal (pure)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Final

from rich import box
from rich.panel import Panel
from rich.text import Text

from swarmnet.core.types import Box, Cylinder, Obstacle
from swarmnet.dashboard.snapshot import (
    Snapshot,
)
from swarmnet.dashboard.style import HEALTH_STYLE, SEVERITY

MAP_WIDTH: Final = 50
"""Map panel width in characters (border included)."""
MAP_HEIGHT: Final = 14
"""Map panel height in lines (border included)."""
_UAV_GLYPHS = "0123456789abcdefghijklmnopqrstuvwxyz"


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
    for row in sorted(s.uavs, key=lambda r: (-SEVERITY.get(r.health, 9), r.uav_id)):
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

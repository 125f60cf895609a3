"""The figures of a recorded run, drawn on ``Figure`` objects with the Agg canvas.

One function a figure (``draw_*``), each given a ``FigureContext`` and the PNG path to write;
``swarmnet.plot.run.plot_run`` decides which to draw. matplotlib is imported inside the
functions only, and never through pyplot: no global backend state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmnet.core.types import Box, Cylinder, Obstacle
from swarmnet.plot.geometry import closest_obstacle_distance, pair_distances
from swarmnet.record import RunData

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

LATTICE_EDGE_M = 2.80
"""Thesis Section 4: the alpha-lattice edge in free 3D space is xi = 2.80 +- 0.15 m."""
LATTICE_TOLERANCE_M = 0.15
_DPI = 120


@dataclass(frozen=True)
class FigureContext:
    """What every figure needs besides the run itself."""

    run: RunData
    title: str
    summary: str
    colors: list[Any]
    obstacles: list[Obstacle]
    goal: np.ndarray | None
    show_legend: bool


# --- drawing helpers ----------------------------------------------------------------------------


def _new_figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=_DPI)
    return path


def uav_colors(n: int) -> list[Any]:
    """One colour per UAV: tab10 up to ten, else spread over turbo."""
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def _obstacle_bounds(ob: Obstacle) -> tuple[float, float, float, float]:
    """x_min, x_max, y_min, y_max of an obstacle's footprint."""
    if isinstance(ob, Cylinder):
        return ob.x - ob.radius, ob.x + ob.radius, ob.y - ob.radius, ob.y + ob.radius
    (cx, cy, _), (sx, sy, _) = ob.center, ob.size
    return cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2


def _map_limits(ctx: FigureContext) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits around the trajectories, the goal and the obstacles they touch.

    Obstacles far from the flight (the rest of a large forest) are left out, so the swarm does
    not shrink to a speck; those overlapping the flown area are shown whole.
    """
    xy = ctx.run.positions[..., :2].reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if ctx.goal is not None:
        xy = np.vstack([xy, ctx.goal[:2]])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    margin = max(0.08 * float((hi - lo).max()), 2.0)
    lo, hi = lo - margin, hi + margin
    for ob in ctx.obstacles:
        x0, x1, y0, y1 = _obstacle_bounds(ob)
        if x1 >= lo[0] and x0 <= hi[0] and y1 >= lo[1] and y0 <= hi[1]:
            lo = np.minimum(lo, (x0 - 0.5, y0 - 0.5))
            hi = np.maximum(hi, (x1 + 0.5, y1 + 0.5))
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def _panel_grid(n: int, aspect: float) -> tuple[int, int]:
    """(rows, cols) of ``n`` map panels of height/width ``aspect`` closest to a 16:10 figure."""

    def badness(cols: int) -> float:
        rows = math.ceil(n / cols)
        shape = cols / (rows * aspect)
        return abs(math.log(shape / 1.6)) + 0.3 * (rows * cols - n)

    cols = min(range(1, n + 1), key=badness)
    return math.ceil(n / cols), cols


def _draw_world_2d(ax: Axes, ctx: FigureContext) -> None:
    from matplotlib.patches import Circle, Rectangle

    style: dict[str, Any] = {"facecolor": "0.6", "edgecolor": "0.3", "alpha": 0.6, "zorder": 1}
    for ob in ctx.obstacles:
        if isinstance(ob, Cylinder):
            ax.add_patch(Circle((ob.x, ob.y), ob.radius, **style))
        else:
            (cx, cy, _), (sx, sy, _) = ob.center, ob.size
            ax.add_patch(Rectangle((cx - sx / 2, cy - sy / 2), sx, sy, **style))
    if ctx.goal is not None:
        ax.plot(*ctx.goal[:2], marker="*", ms=14, color="tab:green", mec="k", ls="", zorder=4)
        tolerance = ctx.run.meta.get("goal_tolerance")
        if tolerance:
            ax.add_patch(
                Circle(tuple(ctx.goal[:2]), float(tolerance), fill=False, ls="--", ec="tab:green")
            )


def _arrow_scale(ctx: FigureContext, span: float) -> float:
    """Seconds of flight an arrow shows: the fastest UAV of the run gets ~10 % of the map."""
    speed = np.linalg.norm(ctx.run.velocities[..., :2], axis=-1)
    speed = speed[np.isfinite(speed)]
    top = float(speed.max()) if speed.size else 0.0
    return 0.10 * span / top if top > 1e-9 else 1.0


def _legend_handles(ctx: FigureContext) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = []
    if ctx.show_legend:
        handles += [
            Line2D([], [], color=c, marker="o", label=f"UAV {uav}")
            for uav, c in zip(ctx.run.uav_ids, ctx.colors, strict=True)
        ]
    if ctx.obstacles:
        handles.append(Patch(facecolor="0.6", edgecolor="0.3", label="obstacle"))
    if ctx.goal is not None:
        handles.append(
            Line2D([], [], marker="*", ms=12, color="tab:green", mec="k", ls="", label="goal")
        )
    return handles


def _time_axis(ax: Axes, ctx: FigureContext) -> None:
    """x axis in seconds, with the thesis's loop count t on top."""
    t, loops = ctx.run.t, ctx.run.loops.astype(float)
    ax.set_xlabel("simulated time (s)")
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.grid(True, alpha=0.3)
    if len(t) > 1 and np.all(np.diff(t) > 0):

        def to_loop(x: Any) -> Any:
            return np.interp(x, t, loops)

        def to_time(k: Any) -> Any:
            return np.interp(k, loops, t)

        top = ax.secondary_xaxis("top", functions=(to_loop, to_time))
        top.set_xlabel("loop t")


# --- figures ------------------------------------------------------------------------------------


def draw_trajectories_top(ctx: FigureContext, rows: list[int], path: Path) -> Path:
    """Top view, one panel per row of ``rows``: tracks so far, obstacles, goal, UAVs with
    velocity arrows; written to ``path`` (returned)."""
    run = ctx.run
    n = len(rows)
    (x0, x1), (y0, y1) = _map_limits(ctx)
    aspect = (y1 - y0) / (x1 - x0)
    nrows, ncols = _panel_grid(n, aspect)
    # Panel width so that the whole figure stays within ~13 x 11 inches.
    panel = min(13.0 / ncols, 9.5 / max(nrows * aspect, 1e-3), 6.5)
    fig = _new_figure(panel * ncols + 1.6, panel * nrows * aspect + 1.3)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    k = _arrow_scale(ctx, max(x1 - x0, y1 - y0))
    for ax, row in zip(axes.flat, rows, strict=False):
        _draw_world_2d(ax, ctx)
        for col, color in enumerate(ctx.colors):
            track = run.positions[: row + 1, col]
            ax.plot(track[:, 0], track[:, 1], color=color, lw=1.2, alpha=0.85, zorder=2)
        now, vel = run.positions[row], run.velocities[row]
        alive = np.isfinite(now).all(axis=1) & np.isfinite(vel).all(axis=1)
        ax.scatter(now[alive, 0], now[alive, 1], c=[ctx.colors[i] for i in np.flatnonzero(alive)],
                   s=22, edgecolors="k", linewidths=0.5, zorder=5)  # fmt: skip
        ax.quiver(now[alive, 0], now[alive, 1], k * vel[alive, 0], k * vel[alive, 1],
                  angles="xy", scale_units="xy", scale=1.0, width=0.0035, headwidth=4,
                  zorder=6)  # fmt: skip
        # A UAV that stopped reporting (died, left) gets an x where it was last seen.
        for gone in np.flatnonzero(~np.isfinite(now).all(axis=1)):
            seen = np.flatnonzero(np.isfinite(run.positions[: row + 1, gone]).all(axis=1))
            if seen.size:
                last = run.positions[seen[-1], gone]
                ax.plot(last[0], last[1], marker="x", ms=8, mew=2, color=ctx.colors[gone], zorder=5)
        ax.set_title(f"loop t = {int(run.loops[row])}   ({run.t[row]:.1f} s)", fontsize=10)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.25)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel("x (m)")
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)")
    handles = _legend_handles(ctx)
    if handles:
        fig.legend(handles=handles, loc="outside right upper", fontsize=8)
    fig.suptitle(f"{ctx.title} — top view\n{ctx.summary}", fontsize=11)
    fig.text(0.01, 0.005, f"arrows: velocity × {k:.2g} s", fontsize=8, color="0.3")
    return _save(fig, path)


def _cylinder_surface(ax: Axes3D, ob: Cylinder, z_lo: float, z_hi: float) -> None:
    lo, hi = max(ob.z_min, z_lo), min(ob.z_max, z_hi)
    if hi <= lo:
        return
    theta, z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.array([lo, hi]))
    x = ob.x + ob.radius * np.cos(theta)
    y = ob.y + ob.radius * np.sin(theta)
    ax.plot_surface(x, y, z, color="0.55", alpha=0.35, linewidth=0, shade=False)


def _box_faces(ob: Box) -> list[list[tuple[float, float, float]]]:
    (cx, cy, cz), (sx, sy, sz) = ob.center, ob.size
    xs, ys, zs = (cx - sx / 2, cx + sx / 2), (cy - sy / 2, cy + sy / 2), (cz - sz / 2, cz + sz / 2)
    corner = [(x, y, z) for x in xs for y in ys for z in zs]  # index = 4*ix + 2*iy + iz
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [[corner[i] for i in quad] for quad in quads]


def draw_trajectories_3d(ctx: FigureContext, rows: list[int], path: Path) -> Path:
    """The whole run in 3D, with positions and velocity arrows at ``rows``; written to ``path``."""
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the "3d" projection)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    run = ctx.run
    fig = _new_figure(10.0, 7.0)
    ax = fig.add_subplot(projection="3d")
    ax.view_init(elev=28, azim=-58)
    (x0, x1), (y0, y1) = _map_limits(ctx)
    z = run.positions[..., 2][np.isfinite(run.positions[..., 2])]
    z_lo, z_hi = float(z.min()) - 1.0, float(z.max()) + 1.0
    for ob in ctx.obstacles:
        if isinstance(ob, Cylinder):
            _cylinder_surface(ax, ob, z_lo, z_hi)
        else:
            ax.add_collection3d(
                Poly3DCollection(_box_faces(ob), facecolor="0.6", edgecolor="0.35", alpha=0.3)
            )
    for col, color in enumerate(ctx.colors):
        track = run.positions[:, col]
        ax.plot(track[:, 0], track[:, 1], track[:, 2], color=color, lw=1.2)
    k = _arrow_scale(ctx, max(x1 - x0, y1 - y0))
    for row in rows:
        now, vel = run.positions[row], run.velocities[row]
        alive = np.isfinite(now).all(axis=1) & np.isfinite(vel).all(axis=1)
        colors = [ctx.colors[i] for i in np.flatnonzero(alive)]
        ax.scatter(*now[alive].T, c=colors, s=18, edgecolors="k", linewidths=0.4, depthshade=False)
        ax.quiver(
            *now[alive].T, *(k * vel[alive]).T, color="k", linewidth=0.8, arrow_length_ratio=0.3
        )
    if ctx.goal is not None:
        gz = ctx.goal[2] if ctx.goal.size == 3 else float(np.nanmean(z))
        ax.scatter([ctx.goal[0]], [ctx.goal[1]], [gz], marker="*", s=160, c="tab:green",
                   edgecolors="k", depthshade=False)  # fmt: skip
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z_lo, z_hi)
    dx, dy, dz = x1 - x0, y1 - y0, z_hi - z_lo
    # True proportions would flatten a swarm flying a few metres up over a 100 m map.
    shown_dz = max(dz, 0.25 * max(dx, dy))
    ax.set_box_aspect((dx, dy, shown_dz))
    ax.set_xlabel("x (m)", labelpad=8)
    ax.set_ylabel("y (m)", labelpad=8)
    stretch = shown_dz / dz
    ax.set_zlabel("z (m)" if stretch < 1.05 else f"z (m, stretched ×{stretch:.1f})")
    handles = _legend_handles(ctx)
    if handles:
        ax.legend(handles=handles, loc="upper left", fontsize=8)
    marks = ", ".join(str(int(run.loops[r])) for r in rows)
    fig.suptitle(
        f"{ctx.title} — 3D view\n{ctx.summary}\nvelocity arrows (× {k:.2g} s) at loops t = {marks}",
        fontsize=10,
    )
    return _save(fig, path)


def draw_pair_distances(ctx: FigureContext, path: Path) -> Path:
    """Every pairwise distance (m) over time with the closest pair, the lattice band, the
    separation distance and the collision distance; written to ``path``."""
    run, meta = ctx.run, ctx.run.meta
    dist, pairs = pair_distances(run.positions)
    fig = _new_figure(10.0, 5.2)
    ax = fig.subplots()
    label_pairs = len(pairs) <= 10
    for p, (i, j) in enumerate(pairs):
        label = f"UAV {run.uav_ids[i]}–{run.uav_ids[j]}" if label_pairs else None
        ax.plot(run.t, dist[:, p], lw=0.9, alpha=0.8, label=label)
    if pairs:
        # fmin.reduce: NaN only where every pair is NaN, and no all-NaN warning like nanmin.
        ax.plot(run.t, np.fmin.reduce(dist, axis=1), color="k", lw=2.0, label="closest pair")
    band = (LATTICE_EDGE_M - LATTICE_TOLERANCE_M, LATTICE_EDGE_M + LATTICE_TOLERANCE_M)
    ax.axhspan(*band, color="tab:green", alpha=0.18, label="lattice ξ = 2.80 ± 0.15 m")
    if meta.get("separation_distance") is not None:
        d = float(meta["separation_distance"])
        ax.axhline(d, color="tab:blue", ls="--", lw=1.2, label=f"separation d = {d:g} m")
    if meta.get("uav_radius") is not None:
        contact = 2 * float(meta["uav_radius"])
        ax.axhline(contact, color="tab:red", ls=":", lw=1.5, label=f"collision {contact:g} m")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("distance between UAVs (m)")
    _time_axis(ax, ctx)
    ax.legend(loc="upper right", fontsize=8, ncols=2)
    fig.suptitle(f"{ctx.title} — pairwise distances ({len(pairs)} pairs)\n{ctx.summary}")
    return _save(fig, path)


def _per_uav_over_time(
    ctx: FigureContext, values: np.ndarray, ylabel: str, what: str
) -> tuple[Figure, Axes]:
    fig = _new_figure(10.0, 5.2)
    ax = fig.subplots()
    for col, (uav, color) in enumerate(zip(ctx.run.uav_ids, ctx.colors, strict=True)):
        ax.plot(ctx.run.t, values[:, col], color=color, lw=1.2, label=f"UAV {uav}")
    ax.set_ylabel(ylabel)
    _time_axis(ax, ctx)
    fig.suptitle(f"{ctx.title} — {what}\n{ctx.summary}")
    return fig, ax


def draw_goal_distance(ctx: FigureContext, path: Path) -> Path:
    """Each UAV's distance to the goal (m) over time, with its tolerance; written to ``path``."""
    assert ctx.goal is not None
    dims = ctx.goal.size  # a 2-coordinate goal is a point in the plane: horizontal distance
    dist = np.linalg.norm(ctx.run.positions[..., :dims] - ctx.goal, axis=-1)
    fig, ax = _per_uav_over_time(ctx, dist, "distance to goal (m)", "distance to the goal")
    tolerance = ctx.run.meta.get("goal_tolerance")
    if tolerance:
        ax.axhline(float(tolerance), color="tab:green", ls="--", label=f"tolerance {tolerance} m")
    ax.set_ylim(bottom=0.0)
    if ctx.show_legend or tolerance:
        ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def draw_obstacle_distance(ctx: FigureContext, path: Path) -> Path:
    """Each UAV's distance to the closest obstacle surface (m) over time; written to ``path``."""
    dist = closest_obstacle_distance(ctx.run.positions, ctx.obstacles)
    fig, ax = _per_uav_over_time(
        ctx, dist, "distance to closest obstacle surface (m)", "distance to the closest obstacle"
    )
    radius = ctx.run.meta.get("uav_radius")
    if radius is not None:
        ax.axhline(float(radius), color="tab:red", ls=":", lw=1.5, label=f"UAV radius {radius} m")
    ax.axhline(0.0, color="k", lw=0.8)
    finite = dist[np.isfinite(dist)]
    ax.set_ylim(bottom=min(0.0, float(finite.min()) if finite.size else 0.0))
    if ctx.show_legend or radius is not None:
        ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)

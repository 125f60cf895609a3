"""``plot_run``: the figures of a run folder (``swarm plot DIR``), and what they are given.

Reads every segment of ``DIR`` and ``DIR/metrics.json`` (for the summary line), picks the loops
the trajectory figures show and writes the PNGs ``swarmnet.plot.figures`` draws.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmnet.errors import ConfigError
from swarmnet.plot.figures import (
    FigureContext,
    draw_goal_distance,
    draw_obstacle_distance,
    draw_pair_distances,
    draw_trajectories_3d,
    draw_trajectories_top,
    uav_colors,
)
from swarmnet.record import RunData
from swarmnet.scenario import obstacles_from_meta
from swarmnet.segments import read_run_folder

DEFAULT_PANELS = 4
_MISSING_MATPLOTLIB = (
    'swarm plot needs matplotlib: install it with  .venv/bin/pip install "swarmnet[plot]"'
)


def _read_metrics(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        metrics = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(metrics, dict):
        raise ConfigError(f"{path}: must hold a JSON object, got {type(metrics).__name__}")
    return metrics


def _choose_rows(run: RunData, at_loops: Sequence[int] | None) -> list[int]:
    """Row indices of the loops to draw as panels: the requested ones, or spread over the run."""
    if at_loops is None:
        count = min(DEFAULT_PANELS, len(run.loops))
        return sorted({round(x) for x in np.linspace(0, len(run.loops) - 1, count)})
    if not at_loops:
        raise ConfigError("at_loops: must name at least one loop")
    row_of = {int(loop): row for row, loop in enumerate(run.loops)}
    rows = []
    for loop in at_loops:
        if int(loop) not in row_of:
            raise ConfigError(
                f"at_loops: loop {loop} is not in the recording "
                f"(loops {int(run.loops[0])}..{int(run.loops[-1])})"
            )
        rows.append(row_of[int(loop)])
    return rows


def _fmt(value: Any, unit: str = "") -> str:
    if isinstance(value, float):
        return f"{value:.2f}{unit}"
    return f"{value}{unit}"


def _summary(run: RunData, metrics: dict[str, Any]) -> str:
    parts = [f"t = {run.t[0]:.1f}–{run.t[-1]:.1f} s ({len(run.loops)} loops)"]
    for key, label, unit in (
        ("min_pair_distance_m", "min pair", " m"),
        ("collisions", "collisions", ""),
        ("min_obstacle_distance_m", "min obstacle", " m"),
        ("obstacle_penetrations", "penetrations", ""),
    ):
        if metrics.get(key) is not None:
            parts.append(f"{label} {_fmt(metrics[key], unit)}")
    goal = metrics.get("goal")
    if isinstance(goal, dict) and goal.get("reached") is not None:
        parts.append(f"goal reached {_fmt(goal['reached'])}")
    return " · ".join(parts)


def _goal(meta: dict[str, Any]) -> np.ndarray | None:
    goal = meta.get("goal")
    if goal is None:
        return None
    try:
        arr = np.asarray(goal, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"scenario.goal: must be a list of numbers, got {goal!r}") from exc
    if arr.shape not in ((2,), (3,)):
        raise ConfigError(f"scenario.goal: must have 2 or 3 coordinates, got {goal!r}")
    return arr


def plot_run(
    run_dir: Path, out_dir: Path | None = None, at_loops: Sequence[int] | None = None
) -> list[Path]:
    """Draw the figures of the run in ``run_dir``; returns the PNG paths written.

    ``at_loops`` are the loops t whose positions and velocity arrows the trajectory figures show
    (default: four spread over the run). Raises ``ConfigError`` if matplotlib is missing, if
    ``run_dir/run.mcap`` is missing or empty, or if ``at_loops`` names a loop not recorded.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ConfigError(_MISSING_MATPLOTLIB) from exc
    mcap_path = run_dir / "run.mcap"
    if not mcap_path.is_file():
        raise ConfigError(f"{mcap_path}: no run recording here (write one with --out {run_dir})")
    run = read_run_folder(run_dir)  # every segment, if a restarted recorder wrote more
    if len(run.loops) == 0:
        raise ConfigError(f"{mcap_path}: the recording holds no loops")
    metrics = _read_metrics(run_dir / "metrics.json")
    rows = _choose_rows(run, at_loops)
    meta = run.meta
    name = meta.get("name", metrics.get("scenario", run_dir.name))
    seed = meta.get("seed", metrics.get("seed", "?"))
    mode = meta.get("mode", "?")
    ctx = FigureContext(
        run=run,
        title=f"{name} · seed {seed} · {len(run.uav_ids)} UAVs · {mode}",
        summary=_summary(run, metrics),
        colors=uav_colors(len(run.uav_ids)),
        obstacles=obstacles_from_meta(meta),
        goal=_goal(meta),
        show_legend=len(run.uav_ids) <= 10,
    )
    out = out_dir if out_dir is not None else run_dir
    out.mkdir(parents=True, exist_ok=True)
    written = [draw_trajectories_top(ctx, rows, out / "trajectories_top.png")]
    if mode == "3d":
        written.append(draw_trajectories_3d(ctx, rows, out / "trajectories_3d.png"))
    written.append(draw_pair_distances(ctx, out / "pair_distances.png"))
    if ctx.goal is not None:
        written.append(draw_goal_distance(ctx, out / "goal_distance.png"))
    if ctx.obstacles:
        written.append(draw_obstacle_distance(ctx, out / "obstacle_distance.png"))
    if any(any(ids) for ids in (n.values() for n in run.neighbours)):
        from swarmnet.radio_figure import plot_radio_graph

        written.append(plot_radio_graph(run, out / "radio_graph.png"))
    return written
